"""The command line end to end: exit codes, run folders, reports, no tracebacks."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from trms_id.cli import main
from trms_id.data import read_dataset, write_dataset
from trms_id.models.registry import build_model, load_system_file
from trms_id.data.synthetic import make_synthetic

ROOT = Path(__file__).resolve().parents[1]
EMPS_FILE = ROOT / "configs" / "models" / "emps.py"
TRUTH = {"M": 95.0, "Fv": 200.0, "Fc": 20.0, "offset": -3.0}


@pytest.fixture(scope="module")
def emps_data(tmp_path_factory):
    """Two open-loop EMPS experiments (sine voltages) from declared truth, seeded noise."""
    folder = tmp_path_factory.mktemp("data")
    model = build_model(load_system_file(EMPS_FILE))
    paths = []
    for k, (amp, freq) in enumerate([(1.0, 0.5), (0.7, 1.1), (1.2, 0.8)]):
        ds = make_synthetic(model, inputs={"u": {"type": "sine", "amplitude": amp, "frequency": freq}},
                            true_params=TRUTH, duration=4.0, dt=0.01, noise={"q": {"sigma": 1e-4}}, seed=k,
                            name=f"emps_{k}")
        paths.append(write_dataset(ds, folder))
    return paths


def _config(tmp_path: Path, files, **changes) -> Path:
    cfg = {
        "name": "emps_test",
        "model": {"file": str(EMPS_FILE)},
        "parameters": {"M": {"value": 60.0}, "Fv": {"value": 100.0}, "Fc": {"value": 5.0},
                       "offset": {"value": 0.0}},
        "data": {"train": [str(files[0]), str(files[1])], "validation": [str(files[2])]},
        "estimation": {"shooting_interval": 10, "noise_sigma": {"q": 1e-4}},
        "report": {"folder": str(tmp_path / "run"), "plots": True},
    }
    for key, value in changes.items():
        cfg[key] = {**cfg.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / "fit.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_models_lists_registry(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in ("trms.newton", "trms.lagrange", "trms.vertical", "trms.horizontal", "trms.chalupa", "trms.tf",
                 "gyro.linear", "gyro.anisoelastic", "gyro.nonlinear", "gyro.output"):
        assert f"{name}:" in out
    assert main(["models", "trms.nope"]) == 2
    assert "unknown model 'trms.nope'" in capsys.readouterr().err


def test_fit_writes_complete_run_folder_and_recovers_truth(tmp_path, emps_data, capsys):
    cfg = _config(tmp_path, emps_data)
    assert main(["fit", str(cfg), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "Mean square error of" in out
    run = tmp_path / "run"
    for f in ("config.resolved.yaml", "result.json", "parameters.csv", "report.md", "status.json"):
        assert (run / f).is_file(), f
    assert list((run / "figures").glob("*.png"))
    res = json.loads((run / "result.json").read_text())
    assert res["success"] is True
    fitted = {p["name"]: p for p in res["parameters"]}
    for name, truth in TRUTH.items():
        p = fitted[name]
        assert p["ci95_low"] - 3 * p["stderr"] < truth < p["ci95_high"] + 3 * p["stderr"], name
        assert abs(p["value"] - truth) < 0.05 * abs(truth) + 0.5, name
    assert set(res["evaluation"]) >= {"train", "validation"}
    assert json.loads((run / "status.json").read_text())["status"] == "converged"
    report = (run / "report.md").read_text()
    assert "| Mean square error of" in report and "95 % interval" in report

    # a second run never overwrites the first
    assert main(["fit", str(cfg), "--quiet"]) == 0
    assert (tmp_path / "run-2" / "result.json").is_file()

    # the resolved config runs again as it is
    again = tmp_path / "again"
    assert main(["fit", str(run / "config.resolved.yaml"), "--quiet", "--out", str(again)]) == 0

    # compare two runs: Table-4 style in three formats
    cmp_dir = tmp_path / "cmp"
    assert main(["compare", str(run), str(again), "--labels", "first", "second", "--out", str(cmp_dir)]) == 0
    md = (cmp_dir / "comparison.md").read_text()
    assert "| | first | second |" in md and "Mean square error of" in md
    assert (cmp_dir / "comparison.csv").read_text().startswith("output,first,second")
    assert r"\begin{tabular}" in (cmp_dir / "comparison.tex").read_text()


def test_solver_failure_exits_1_and_keeps_folder(tmp_path, emps_data, capsys):
    cfg = _config(tmp_path, emps_data, estimation={"max_iter": 1})
    assert main(["fit", str(cfg), "--quiet"]) == 1
    run = tmp_path / "run"
    assert json.loads((run / "status.json").read_text())["status"] == "failed"
    res = json.loads((run / "result.json").read_text())
    assert res["success"] is False
    # max_iter bounds every phase of the solve strategy (the configured method, then its fallback)
    phases = res["multistart"][0]["phases"]
    assert phases and all(ph["iterations"] <= 1 for ph in phases)
    assert res["solver"]["iterations"] == sum(ph["iterations"] for ph in phases)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"estimation": {"shooting_interval": 0}}, "estimation.shooting_interval"),
        ({"parameters": {"M": {"value": 5000.0}}}, "parameters.M: value 5000 outside its bounds"),
        ({"parameters": {"mass": {"value": 1.0}}}, "parameters.mass: model user.emps has no parameter"),
        ({"parameters": {"M": {"lower": 10.0, "upper": 1.0}}}, "parameters.M: lower (10) must be < upper (1)"),
        ({"data": {"outputs": ["v"]}}, "data.outputs: model user.emps has no output 'v'"),
        ({"bogus": 1}, "config.bogus: unknown key"),
    ],
)
def test_config_errors_exit_2_naming_the_path(tmp_path, emps_data, capsys, changes, message):
    cfg = _config(tmp_path, emps_data, **changes)
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_data_errors_exit_2_naming_file_and_column(tmp_path, emps_data, capsys):
    bad = tmp_path / "bad"
    bad.mkdir()
    text = emps_data[0].read_text().splitlines()
    text[5] = text[5].rsplit(",", 1)[0] + ",nan"
    (bad / emps_data[0].name).write_text("\n".join(text) + "\n")
    (bad / emps_data[0].with_suffix(".yaml").name).write_text(emps_data[0].with_suffix(".yaml").read_text())
    cfg = _config(tmp_path, [bad / emps_data[0].name, emps_data[1], emps_data[2]])
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "emps_0" in err and "'q'" in err and "Traceback" not in err


def test_simulate_writes_a_canonical_dataset(tmp_path, capsys):
    sim = {"name": "mode1", "model": "trms.newton", "experiment": "rahideh_mode_1", "duration": 2.0,
           "dt": 0.01, "noise": {"alpha_v": {"sigma": 1e-3}}, "seed": 3}
    path = tmp_path / "sim.yaml"
    path.write_text(yaml.safe_dump(sim))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out")]) == 0
    ds = read_dataset(tmp_path / "out" / "mode1.csv")
    assert ds.n == 201 and {"u_v", "u_h", "alpha_v", "alpha_h"} <= set(ds.names)
    assert ds.meta["seed"] == 3
    sim["noise"] = {"alpha_x": {"sigma": 1.0}}
    path.write_text(yaml.safe_dump(sim))
    assert main(["simulate", str(path), "--out", str(tmp_path / "out2")]) == 2
    assert "noise.alpha_x" in capsys.readouterr().err


def test_console_script_reports_errors_without_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "trms_id.cli", "fit", str(tmp_path / "missing.yaml")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "does not exist" in proc.stderr and "Traceback" not in proc.stderr


def test_an_error_in_a_user_models_equations_exits_2_naming_file_and_line(tmp_path, emps_data, capsys):
    """A bug in the user's equations() (here a misspelt name on line 8) is the user's model error: exit 2 with
    the file and line, like an import error of that file — not the tool's traceback and exit 1."""
    model = tmp_path / "arm.py"
    model.write_text("from trms_id.models.base import System\n\n\n"
                     "class Arm(System):\n    name = 'user.arm'\n\n    def equations(self, b, options):\n"
                     "        b.derivative(b.state('ang', 'rad', 'angle'), angvel)\n\n\nSYSTEM = Arm()\n")
    assert main(["models", str(model)]) == 2
    err = capsys.readouterr().err
    assert f"{model}, line 8" in err and "NameError" in err and "angvel" in err
    cfg = _config(tmp_path, emps_data, model={"file": str(model)})
    assert main(["fit", str(cfg), "--quiet"]) == 2
    assert "equations() failed" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()  # refused before any run folder
