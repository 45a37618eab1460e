site_name: ccdmpc
site_description: >-
  Control co-design with model predictive control of graph-based power and energy systems
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true

nav:
  - Home: index.md
  - Using it:
      - One closed-loop evaluation: evaluation.md
      - Long runs: long-runs.md
      - Drive cycles: drive-cycles.md
      - Exploring a Pareto front: pareto.md
      - Roughness: robustness.md
      - Results and what is checked: results.md
  - How it works:
      - Architecture: architecture.md
      - Decisions where the paper is silent: decisions.md
      - Performance: performance.md
  - Extending it:
      - Adding a problem: adding-a-problem.md
      - Adding an objective: adding-an-objective.md
      - QP paths and plant integrators: backends-and-integrators.md
  - API reference:
      - ccdmpc.graph: api/graph.md
      - ccdmpc.model: api/model.md
      - ccdmpc.integrate: api/integrate.md
      - ccdmpc.linearization: api/linearization.md
      - ccdmpc.mpc: api/mpc.md
      - ccdmpc.closedloop: api/closedloop.md
      - ccdmpc.objectives: api/objectives.md
      - ccdmpc.design: api/design.md
      - ccdmpc.problem: api/problem.md
      - ccdmpc.study: api/study.md
      - ccdmpc.results: api/results.md
      - ccdmpc.cli: api/cli.md
