"""Studies: experiment manifests, problems, stores and optimization runs."""
