"""Optimization runs of the toy problem: determinism, backends, cache, failures, references."""

import io

import pytest
from study_helpers import snapshot

from ccdmpc.study import versions
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.optimize import run_study
from ccdmpc.study.store import Store


def quiet(path, **kwargs):
    return run_study(path, progress=False, **kwargs)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The toy study run serially once: (manifest path, store path, snapshot)."""
    from study_helpers import BASE, to_toml

    folder = tmp_path_factory.mktemp("reference")
    path = folder / "m.toml"
    path.write_text(to_toml(BASE))
    store = folder / "reference.sqlite"
    summary = run_study(path, store_path=store, workers=1, progress=False)
    assert summary.n_simulated == summary.n_evaluations == 12
    return path, store, snapshot(store, "toy")


def test_same_manifest_and_seed_give_identical_results_serial_and_two_workers(reference,
                                                                               tmp_path):
    path, _, expected = reference
    again = tmp_path / "again.sqlite"
    quiet(path, store_path=again, workers=1)
    assert snapshot(again, "toy") == expected
    parallel = tmp_path / "parallel.sqlite"
    summary = quiet(path, store_path=parallel, workers=2)
    assert summary.n_simulated == 12
    assert snapshot(parallel, "toy") == expected
    store = Store.open_readonly(parallel)
    assert {s["backend"] for s in store.sessions("toy")} == {"processes"}
    workers = {r["worker"] for r in store.members("toy")}
    store.close()
    assert len(workers) == 2  # really ran on two processes


def test_dask_local_cluster_gives_the_same_results(reference, tmp_path):
    path, _, expected = reference
    store = tmp_path / "dask.sqlite"
    quiet(path, store_path=store, workers=2, backend="dask")
    assert snapshot(store, "toy") == expected


def test_progress_is_reported_per_generation(reference, tmp_path):
    path, _, _ = reference
    out = io.StringIO()
    run_study(path, store_path=tmp_path / "p.sqlite", workers=1, out=out)
    lines = [line for line in out.getvalue().splitlines() if line.startswith("[toy] gen")]
    assert len(lines) == 3
    assert "gen   3/3" in lines[-1] and "evals 12/12" in lines[-1]
    assert "best J_tot_m4" in lines[-1] and "elapsed" in lines[-1] and "remaining" in lines[-1]


def test_cache_hit_does_not_resimulate_and_changed_settings_invalidate(manifest, tmp_path,
                                                                       count_runs,
                                                                       monkeypatch):
    one_gen = {"algorithm": {"n_gen": 1}}
    first = quiet(manifest(one_gen | {"study": {"name": "a"}}))
    assert len(count_runs) == first.n_simulated == 4
    # another study, same settings and designs: everything from the store
    second = quiet(manifest(one_gen | {"study": {"name": "b"}}))
    assert len(count_runs) == 4 and second.n_simulated == 0 and second.n_from_store == 4
    assert second.best_key == first.best_key
    # each setting an evaluation depends on gives new keys and new simulations
    changes = [
        ("c", {"run": {"until_s": 3.0}}),
        ("d", {"controller": {"horizon": 3}}),
        ("e", {"objectives": {"w_st": 0.25}}),
        ("f", {"plant": {"rtol": 1e-6}}),
        ("g", {"execution": {"max_mpc_failures": 5}}),
    ]
    for name, change in changes:
        before = len(count_runs)
        summary = quiet(manifest({**one_gen, "study": {"name": name}, **change}))
        assert summary.n_simulated == 4 and len(count_runs) == before + 4, name
    # a new model version or code version invalidates too
    before = len(count_runs)
    real_model = versions.model_version
    monkeypatch.setattr(versions, "model_version", lambda p: real_model(p)[::-1])
    assert quiet(manifest(one_gen | {"study": {"name": "h"}})).n_simulated == 4
    monkeypatch.setattr(versions, "model_version", real_model)
    real_code = versions.evaluation_version()
    monkeypatch.setattr(versions, "evaluation_version", lambda: real_code + ".changed")
    assert quiet(manifest(one_gen | {"study": {"name": "i"}})).n_simulated == 4
    assert len(count_runs) == before + 8


def test_failed_evaluations_are_stored_with_reason_and_are_infeasible(manifest):
    path = manifest({"execution": {"wall_time_limit_s": 1e-6}, "algorithm": {"n_gen": 2}})
    summary = quiet(path)
    assert summary.n_failed == summary.n_simulated == 8
    assert summary.best_key is None
    store = Store.open_readonly(path.parent / "store.sqlite")
    rows = store.members("toy")
    study = store.study("toy")
    store.close()
    assert all(r["status"] == "failed" and "wall-time limit" in r["reason"] for r in rows)
    assert all(r["J_tot_m4"] is None for r in rows)
    assert study["status"] == "finished" and study["result"]["best_key"] is None


def test_a_design_that_breaks_the_evaluation_is_stored_and_never_the_best(manifest,
                                                                         monkeypatch):
    import ccdmpc.study.worker as worker

    real = worker.evaluate_design

    def fragile(problem, design, cycle, controller, *args, **kwargs):
        if controller.dt_s == 0.5:  # the best dt_s of the toy: make it break
            raise RuntimeError("integrator blew up")
        return real(problem, design, cycle, controller, *args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", fragile)
    path = manifest({"algorithm": {"pop_size": 8, "n_gen": 2}})
    summary = quiet(path)
    store = Store.open_readonly(path.parent / "store.sqlite")
    rows = store.members("toy")
    store.close()
    broken = [r for r in rows if r["design"]["controller"]["dt_s"] == 0.5]
    assert broken and all(r["status"] == "failed" for r in broken)
    assert all(r["reason"] == "RuntimeError: integrator blew up" for r in broken)
    assert summary.best_design["controller"]["dt_s"] != 0.5
    assert summary.n_failed == len({r["key"] for r in broken})


def test_sequential_study_takes_the_plant_of_the_referenced_study(manifest):
    phi = {"dt_s": 1.0, "epsilon": 0.25, "tracking_weight": 100.0}
    plant = manifest({"study": {"name": "plant"}, "variables": {
        "free": ["parallel_strings"], "fixed": phi}, "algorithm": {"n_gen": 2}},
        name="plant.toml")
    sequential = manifest({"study": {"name": "seq"}, "variables": {
        "free": ["dt_s", "epsilon", "tracking_weight"],
        "from_study": {"study": "plant"}}, "algorithm": {"n_gen": 2}}, name="seq.toml")
    with pytest.raises(ManifestError, match="store .* does not exist"):
        quiet(sequential)
    best = quiet(plant).best_design["plant"]["parallel_strings"]
    summary = quiet(sequential)
    store = Store.open_readonly(plant.parent / "store.sqlite")
    rows = store.members("seq")
    definition = store.study("seq")["definition"]
    store.close()
    assert definition["fixed"]["parallel_strings"] == best
    assert {r["design"]["plant"]["parallel_strings"] for r in rows} == {best}
    assert summary.best_metrics["J_tot_m4"] <= min(
        r["metrics"]["J_tot_m4"] for r in rows if r["status"] == "ok")
    ok = [r for r in rows if r["status"] == "ok"]
    for r in ok:  # every stored evaluation carries its energy audit and prediction check
        audit = r["metrics"]["energy_audit"]
        assert audit["dissipated_MJ"] > 0 and audit["unclassified_boundary_edges"] == []
        assert "calls_checked" in r["metrics"]["prediction_check"]
    # a 4 s loop checks the calls whose two steps fit: every one at dt = 1 s
    assert any(r["metrics"]["prediction_check"]["calls_checked"] > 0 for r in ok)
    other = manifest({"study": {"name": "seq2"}, "variables": {
        "free": ["dt_s", "epsilon", "tracking_weight"],
        "from_study": {"study": "nope"}}}, name="seq2.toml")
    with pytest.raises(ManifestError, match="'nope' not found"):
        quiet(other)


@pytest.mark.slow
def test_smoke_manifest_runs_the_hev_and_resumes_from_the_store(tmp_path):
    from study_helpers import ROOT

    path = ROOT / "experiments" / "smoke.toml"
    store = tmp_path / "smoke.sqlite"
    first = quiet(path, store_path=store)
    assert first.n_evaluations == 8 and first.n_simulated == 8
    again = quiet(path, store_path=store, resume=True)
    assert again.n_simulated == 0 and again.n_from_store == 8
    assert again.best_key == first.best_key and again.optimum_keys == first.optimum_keys
