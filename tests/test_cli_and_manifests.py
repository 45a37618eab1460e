"""The command line and manifests: a toy simulation end to end, and bad input -> exit 2."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ccdmpc.cli import main

ROOT = Path(__file__).resolve().parents[1]
TOY = ROOT / "experiments" / "toy_battery.toml"


def test_simulate_toy_manifest_writes_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", str(TOY), "--out", str(out), "--quiet", "--until", "6"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("mean_abs_speed_error_mph", "max_violation", "J_st", "J_sc", "J_en", "J_size",
                "J_tot_m1", "J_tot_m4", "mpc_calls", "mpc_failures", "mpc_compiles", "wall_s",
                "linearize_s", "mpc_solve_s", "plant_s"):
        assert key in metrics
    assert metrics["status"] == "ok"
    assert metrics["mpc_compiles"] == 1
    assert metrics["simulated_s"] == pytest.approx(6.0)
    assert metrics["J_tot_m1"] == pytest.approx(0.5 * (metrics["J_st"] + metrics["J_sc"]
                                                       + metrics["J_en"] + metrics["J_size"]))
    header = (out / "trajectories.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,reference,battery.state_of_charge")
    assert (out / "trajectories.png").stat().st_size > 1000
    assert "mpc_calls" in capsys.readouterr().out


def test_model_command_describes_the_toy(capsys):
    assert main(["model", "toys.battery_bus"]) == 0
    text = capsys.readouterr().out
    assert "6 internal (4 dynamic, 2 algebraic)" in text
    assert "fan.speed" in text and "[rad/s]" in text


def _write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_MANIFESTS = [
    ("[run\nproblem = 1", "malformed TOML"),
    ("[run]\ncycle = 'udds'\n", "missing key 'problem'"),
    ("[run]\nproblem = 'toys.battery_bus'\nspeed = 3\n", "unknown key 'speed'"),
    ("[run]\nproblem = 'toys.battery_bus'\n[controler]\n", "unknown section [controler]"),
    ("[run]\nproblem = 'toys.battery_bus'\n[controller]\ndt_s = 'fast'\n",
     "dt_s must be a number"),
    ("[run]\nproblem = 'toys.battery_bus'\n[controller]\nepsilon = 3.0\n", "epsilon must be"),
    ("[run]\nproblem = 'toys.battery_bus'\n[controller]\nsolver = 'NOPE'\n", "not installed"),
    ("[run]\nproblem = 'toys.battery_bus'\n[design]\nparallel_strings = 50.0\n",
     "outside its bounds"),
    ("[run]\nproblem = 'toys.battery_bus'\n[design]\nwings = 2.0\n",
     "unknown design variable 'wings'"),
    ("[run]\nproblem = 'nowhere'\n", "unknown problem 'nowhere'"),
    ("[run]\nproblem = 'toys.battery_bus'\ncycle = 'missing.csv'\n", "not found"),
]


@pytest.mark.parametrize("text, message", BAD_MANIFESTS)
def test_bad_manifest_gives_one_line_error_and_exit_2(tmp_path, capsys, text, message):
    path = _write(tmp_path, text)
    assert main(["simulate", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ccdmpc: error:") and message in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "o" / "metrics.json").exists()


BAD_CYCLES = [
    ("time,speed\n0,0\n1,1\n", "columns must be 'time_s,speed_mps'"),
    ("time_s,speed_mps\n0,0\n0,1\n", "strictly increasing"),
    ("time_s,speed_mps\n0,0\n1,-1\n", "must be >= 0"),
    ("time_s,speed_mps\n0,0\n1,nan\n", "non-finite"),
    ("time_s,speed_mps\n0,0\n1,abc\n", "non-numeric"),
    ("time_s,speed_mps\n0,0\n", "at least two samples"),
]


@pytest.mark.parametrize("text, message", BAD_CYCLES)
def test_bad_cycle_csv_is_rejected(tmp_path, capsys, text, message):
    cycle = _write(tmp_path, text, "cycle.csv")
    path = _write(tmp_path, "[run]\nproblem = 'toys.battery_bus'\ncycle = 'cycle.csv'\n")
    assert main(["simulate", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and str(cycle.name) in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_output_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    assert main(["simulate", str(TOY), "--quiet", "--out", str(locked / "x")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_output_path_that_is_a_file(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["simulate", str(TOY), "--quiet", "--out", str(blocker / "x")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_cli_subprocess_has_no_traceback(tmp_path):
    path = _write(tmp_path, "[run]\nproblem = 'toys.battery_bus'\n[controller]\nhorizon = 0\n")
    proc = subprocess.run([sys.executable, "-m", "ccdmpc.cli", "simulate", str(path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "horizon" in proc.stderr


def test_model_command_on_the_hev_folder_with_picture(tmp_path, capsys):
    picture = tmp_path / "hev.png"
    assert main(["model", str(ROOT / "problems" / "hev"), "--picture", str(picture)]) == 0
    text = capsys.readouterr().out
    assert "42 component instances, 60 connections" in text
    assert "120 internal (89 dynamic, 31 algebraic), 33 external" in text
    assert "edges: 212" in text and "inputs: 16" in text
    assert "battery.surface_temperature" in text and "[degC]" in text
    assert picture.stat().st_size > 10_000


def test_validation_report_shows_paper_beside_ours(tmp_path):
    from ccdmpc.results.validation_report import write_validation_report

    metrics = {"status": "ok", "simulated_s": 1369.0, "wall_s": 200.0,
               "mean_abs_speed_error_mph": 1.5,
               "max_violation": {"SOC": 0.2, "planetary gear temperature": 0.0},
               "J_st": 10.0, "mpc_compiles": 1, "mpc_failures": 0}
    path = write_validation_report(tmp_path, metrics, Path("experiments/validate_base.toml"))
    text = path.read_text()
    assert "| mean abs. speed error (mph) | 1.20 | 1.5 |" in text
    assert "| max violation: SOC | 0.0084 | 0.2 |" in text
    assert "| max violation: planetary gear temperature | 0.14 | 0 |" in text
    assert "| mpc_compiles | - | 1 |" in text
