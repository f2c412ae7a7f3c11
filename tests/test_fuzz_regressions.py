"""Regression tests of the defects the issue-15 fuzzing pass found: each mutation, its exit code and message.

Every case starts from one small valid workspace (a 2 s ``trms.horizontal`` record made by
``make_synthetic`` from the model defaults as declared truth, and a fit config) and changes one thing, as
the fuzzing pass did on ``configs/quickstart.yaml``. The item numbers are those of issue 15. The same
mutation classes feed the property tests in ``tests/test_property.py``.
"""

from __future__ import annotations

import copy
import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml

import trms_id.pipeline as pipeline
from trms_id.cli import main
from trms_id.config import MAX_YAML_NODES, load_config, parse_config
from trms_id.data import write_dataset
from trms_id.data.synthetic import make_synthetic
from trms_id.errors import ConfigError, DataError, ModelError, Terminated
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment, free_run
from trms_id.estimation.options import linear_solver_available
from trms_id.models.registry import build_model
from trms_id.reporting.run_folder import run_status

ROOT = Path(__file__).resolve().parents[1]
FINAL = ("converged", "unreliable", "failed", "error", "interrupted")


@pytest.fixture(scope="module")
def ws(tmp_path_factory) -> Path:
    """``data/h.csv`` (2 s at 50 ms, trms.horizontal, σ = 1 mrad) and ``data/h2.csv`` (another input)."""
    root = tmp_path_factory.mktemp("fuzz")
    model = build_model("trms.horizontal")
    for name, amp, seed in (("h", 3.0, 1), ("h2", 2.0, 2)):
        ds = make_synthetic(model, inputs={"u_h": {"type": "sine", "amplitude": amp, "frequency": 0.5}},
                            duration=2.0, dt=0.05, noise={"alpha_h": {"sigma": 1e-3}}, seed=seed, name=name)
        write_dataset(ds, root / "data")
    return root


BASE: dict[str, Any] = {
    "name": "fuzz",
    "description": "issue-15 regression base",
    "model": {"name": "trms.horizontal", "options": {"alpha_v": 0.0}},
    "parameters": {"b_h": {"value": 0.006}, "fc_h": {"value": 0.001}, "k_cable": {"value": 0.002},
                   "J_tr": {"vary": False}, "B_tr": {"vary": False}, "k_th": {"vary": False},
                   "k_fhp": {"vary": False}, "k_fhn": {"vary": False}},
    "data": {"outputs": ["alpha_h"], "train": ["data/h.csv"], "validation": ["data/h2.csv"]},
    "estimation": {"shooting_interval": 5, "initial_states": {"default": "fixed", "alpha_h": "estimate"},
                   "noise_sigma": {"alpha_h": 0.001}, "max_iter": 30},
    "report": {"plots": False},
}


def _set(path: str, value: Any) -> Callable[[dict], None]:
    def apply(cfg: dict) -> None:
        keys = [int(k) if k.isdigit() else k for k in path.split("/")]
        node = cfg
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return apply


def _write(ws: Path, change: Callable[[dict], None] | None = None, text: str | None = None,
           name: str = "fit.yaml") -> Path:
    cfg = copy.deepcopy(BASE)
    if change is not None:
        change(cfg)
    path = ws / name
    path.write_text(text if text is not None else yaml.safe_dump(cfg, allow_unicode=True), encoding="utf-8")
    return path


def _fit(ws: Path, tmp_path: Path, capsys, change=None, text=None, args=()) -> tuple[int, str, Path]:
    path = _write(ws, change, text, name=f"fit_{tmp_path.name}.yaml")
    out = tmp_path / "run"
    code = main(["fit", str(path), "--quiet", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return code, err, out


def _status(folder: Path) -> dict:
    return json.loads((folder / "status.json").read_text(encoding="utf-8"))


def test_base_config_fits(ws, tmp_path, capsys):
    code, err, out = _fit(ws, tmp_path, capsys)
    assert code == 0, err
    status = _status(out)
    assert status["status"] == "converged"
    # the only warnings are the fit's own judgement (a friction coefficient driven to its bound on 2 s of data):
    # nothing else was logged as a warning on the way
    judged = json.loads((out / "result.json").read_text(encoding="utf-8"))["judgement"]["warnings"]
    assert set(status["warnings"]) <= set(judged)


# --- item 1: bounds widened in the config survive the solve ------------------------------------------------

@pytest.mark.parametrize("change, name, upper", [
    # a fixed parameter outside the model's default bounds [0, 10]
    (_set("parameters/b_h", {"value": 12.0, "upper": 50.0, "vary": False}), "b_h", 50.0),
    # a free parameter started outside them (and fitted inside the widened bounds)
    (_set("parameters/fc_h", {"value": 11.0, "lower": 0.0, "upper": 40.0}), "fc_h", 40.0),
], ids=["fixed-outside-default-bounds", "free-start-outside-default-bounds"])
def test_widened_bounds_reach_the_evaluation(ws, tmp_path, capsys, change, name, upper):
    code, err, out = _fit(ws, tmp_path, capsys, change)
    assert code in (0, 1), err  # a finished fit (converged or not), never a ConfigError after the solve
    # (unreliable where the fit follows the 50 ms RK4 step that also generated these records: step_dependent)
    assert _status(out)["status"] in ("converged", "unreliable", "failed")
    res = json.loads((out / "result.json").read_text())
    assert "h" in res["evaluation"]["train"] and "h2" in res["evaluation"]["validation"]
    row = next(r for r in res["parameters"] if r["name"] == name)
    assert row["upper"] == upper  # the widened bound, carried through the solve and the evaluation
    if name == "b_h":
        assert row["value"] == 12.0


def test_free_run_uses_the_parameter_sets_own_bounds():
    model = build_model("trms.horizontal", options={"alpha_v": 0.0})
    wide = model.parameters.updated("b_h", upper=50.0).with_values({"b_h": 12.0})
    t = np.arange(0, 1.0, 0.05)
    exp = Experiment("e", t, np.ones((t.size, 1)), np.zeros((t.size, 1)), ("alpha_h",))
    sim = free_run(model, exp, wide, None)  # used to fail: "b_h: value 12 outside its bounds [0, 10]"
    assert np.all(np.isfinite(sim["alpha_h"]))


# --- item 2: every way out of a run leaves a final status ------------------------------------------------------

def _raise_in(monkeypatch, target: str, exc: BaseException) -> None:
    def boom(*a, **k):
        raise exc
    monkeypatch.setattr(target, boom)


def _wrapped_interrupt() -> SystemError:
    """What a SIGINT inside CasADi's ``DM.__array__`` raises: a SystemError whose context is the interrupt."""
    try:
        try:
            raise KeyboardInterrupt()
        except KeyboardInterrupt:
            raise SystemError("<method '__array__' of 'DM' objects> returned a result with an exception set")
    except SystemError as exc:
        return exc


@pytest.mark.parametrize("where, exc, code, status, text", [
    ("trms_id.estimation.EstimationProblem.solve", KeyboardInterrupt(), 130, "interrupted", "SIGINT"),
    ("trms_id.estimation.EstimationProblem.solve", Terminated(), 143, "interrupted", "SIGTERM"),
    ("trms_id.estimation.EstimationProblem.solve", _wrapped_interrupt(), 130, "interrupted", "SIGINT"),
    ("trms_id.pipeline.fitting.evaluate", DataError("held-out data broke"), 2, "error", "held-out data broke"),
    ("trms_id.reporting.fit_report.write_fit_outputs", OSError(28, "No space left on device"), None, "error",
     "No space left"),
], ids=["sigint", "sigterm", "sigint-inside-casadi", "trms-id-error-after-solve", "os-error-writing-outputs"])
def test_every_way_out_of_a_fit_leaves_a_final_status(ws, tmp_path, capsys, monkeypatch, where, exc, code,
                                                        status, text):
    _raise_in(monkeypatch, where, exc)
    path = _write(ws, name=f"fit_{tmp_path.name}.yaml")
    out = tmp_path / "run"
    if code is None:  # an unexpected exception is a bug: it propagates (traceback), the status says so
        with pytest.raises(OSError):
            main(["fit", str(path), "--quiet", "--out", str(out)])
    else:
        assert main(["fit", str(path), "--quiet", "--out", str(out)]) == code
    st = _status(out)
    assert st["status"] == status and text in st["message"], st


@pytest.mark.parametrize("exc, code, text", [(KeyboardInterrupt(), 130, "SIGINT"), (Terminated(), 143, "SIGTERM")],
                         ids=["sigint", "sigterm"])
def test_an_interrupted_discover_leaves_status_interrupted(tmp_path, monkeypatch, exc, code, text):
    """discover goes through the same run_status as fit: an interrupt is 'interrupted', not 'error'."""
    _raise_in(monkeypatch, "trms_id.discovery.loop.run_discovery", exc)  # the loop, after its checks
    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    out = tmp_path / "d"
    assert main(["discover", str(cfg), "--out", str(out), "--workers", "1"]) == code
    st = _status(out)
    assert st["status"] == "interrupted" and text in st["message"], st


def test_run_status_without_finish_is_an_error_and_collects_warnings(tmp_path):
    import logging

    with run_status(tmp_path) as st:
        logging.getLogger("trms_id.test").warning("held-out fit of x failed")
    doc = _status(tmp_path)
    assert doc["status"] == "error" and "without a final status" in doc["message"]
    assert doc["warnings"] == ["held-out fit of x failed"]
    with run_status(tmp_path) as st:
        st.finish("converged", "ok")
    assert _status(tmp_path)["status"] == "converged"
    with pytest.raises(ValueError):
        st.finish("running")


@pytest.mark.slow  # two fresh interpreters (CasADi import) and a few seconds of fitting each
@pytest.mark.parametrize("sig, code, message", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_signals_end_a_fit_with_status_interrupted(ws, tmp_path, sig, code, message):
    # many starts keep the solver busy long enough to be signalled while status.json says "running"
    path = _write(ws, _set("estimation/multistart", 400), name=f"fit_sig{int(sig)}.yaml")
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "trms_id.cli", "fit", str(path), "--quiet", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "status.json").is_file() and _status(out)["status"] == "running":
            break
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    st = _status(out)
    assert st["status"] == "interrupted" and message in st["message"]
    assert "Traceback" not in err


# --- item 3: --out that is a file or cannot be written ---------------------------------------------------------

def test_out_that_is_a_file_or_unwritable_exits_2(ws, tmp_path, capsys, monkeypatch):
    afile = tmp_path / "afile"
    afile.write_text("x")
    path = _write(ws, name="fit_out.yaml")
    assert main(["fit", str(path), "--quiet", "--out", str(afile)]) == 2
    assert "--out: " in capsys.readouterr().err and afile.read_text() == "x"
    assert main(["fit", str(path), "--quiet", "--out", str(afile / "sub")]) == 2
    err = capsys.readouterr().err
    assert "--out: cannot create or write the folder" in err and "Traceback" not in err
    # permission errors (the tests may run as root, so the refusal is simulated at mkdir)
    real_mkdir = Path.mkdir

    def refuse(self, *a, **k):
        if "locked" in str(self):
            raise PermissionError(13, "Permission denied")
        return real_mkdir(self, *a, **k)

    monkeypatch.setattr(Path, "mkdir", refuse)
    assert main(["fit", str(path), "--quiet", "--out", str(tmp_path / "locked" / "run")]) == 2
    assert "Permission denied" in capsys.readouterr().err
    # compare: the same checks for its output folder
    good = tmp_path / "good"
    assert main(["fit", str(path), "--quiet", "--out", str(good)]) == 0
    assert main(["compare", str(good), "--out", str(afile)]) == 2
    assert "--out: " in capsys.readouterr().err


# --- items 4, 6, 8, 9: values outside what the solver and the array code accept --------------------------------

@pytest.mark.parametrize("change, message", [
    (_set("estimation/shooting_interval", 10 ** 20), "estimation.shooting_interval: must be <= 2147483647"),
    (_set("data/train/0", {"file": "data/h.csv", "resample": 1.0e300}), "data.train[0].resample: a step of 1e+300 s"),
    (_set("estimation/noise_sigma/alpha_h", 1.0e200), "estimation.noise_sigma.alpha_h: 1e+200 is too large"),
    (_set("estimation/max_iter", 2 ** 31), "estimation.max_iter: must be <= 2147483647"),
    (_set("estimation/max_iter", 2 ** 32), "estimation.max_iter: must be <= 2147483647"),
    (_set("estimation/shooting_interval", 41), "estimation.shooting_interval: 41 samples is not shorter than "
                                                "data.train[0] (h, 41 samples)"),
    (_set("estimation/shooting_interval", 100), "Use fewer samples per interval, or estimation.method: single_shooting"),
    (_set("model/terms", {"friction_yaw": {"kind": "coulomb", "width": 0}}),
     "model.terms.friction_yaw: term friction.coulomb: option width"),
    (_set("model/terms", {"friction_yaw": {"kind": "stribeck", "width": -1.0}}), "must be positive, got -1.0"),
    (_set("data/columns", {"alpha_h": {"scale": 0}}), "data.columns.alpha_h.scale: 0 turns the measured output "
                                                      "'alpha_h' into zeros"),
    (_set("data/validation/0", {"file": "data/h2.csv", "columns": {"alpha_h": {"scale": 0.0}}}),
     "data.validation[0].columns.alpha_h.scale: 0"),
    (_set("description", ["a", "list"]), "description: expected text, got list"),
    (_set("description", {"a": 1}), "description: expected text, got dict"),
], ids=["interval-1e20", "resample-1e300", "sigma-1e200", "max-iter-2^31", "max-iter-2^32", "interval-=-record",
        "interval->-record", "width-0", "width-negative", "output-scale-0-defaults", "output-scale-0-source", "description-list",
        "description-mapping"])
def test_values_the_solver_cannot_take_exit_2_naming_the_field(ws, tmp_path, capsys, change, message):
    code, err, out = _fit(ws, tmp_path, capsys, change)
    assert code == 2 and message in err, err
    assert not out.exists()  # refused before the run folder is made


def test_an_input_scaled_by_zero_is_a_zero_input(ws, tmp_path, capsys):
    # configs/mpu6050.yaml states the zero true rate about the axes that do not turn this way
    code, err, _ = _fit(ws, tmp_path, capsys, _set("data/columns", {"u_h": {"scale": 0.0}}))
    assert code in (0, 1), err


def test_shooting_interval_as_long_as_the_record_is_fine_for_single_shooting(ws, tmp_path, capsys):
    def change(cfg):
        cfg["estimation"].update(shooting_interval=100, method="single_shooting")
    code, err, _ = _fit(ws, tmp_path, capsys, change)
    assert code == 0, err


@pytest.mark.skipif(linear_solver_available("ma57"), reason="HSL ma57 is installed here")
def test_linear_solver_not_installed_exits_2_and_never_writes_a_garbage_iteration_count(ws, tmp_path, capsys):
    code, err, out = _fit(ws, tmp_path, capsys, _set("estimation/linear_solver", "ma57"))
    assert code == 2 and "estimation.linear_solver: 'ma57' is not available" in err, err
    # the library path (no config) still runs IPOPT, which stops before its first iteration: 0, not garbage
    model = build_model("trms.horizontal", options={"alpha_v": 0.0})
    t = np.arange(0, 1.0, 0.05)
    exp = Experiment("e", t, np.ones((t.size, 1)), np.zeros((t.size, 1)), ("alpha_h",), x0={"alpha_h": 0.0})
    res = EstimationProblem(model, exp, model.parameters, EstimationOptions(linear_solver="ma57")).solve()
    assert not res.success and res.status == "Invalid_Option"
    assert 0 <= res.iterations <= 1 and "after 1628035692" not in res.message


def test_library_options_refuse_counts_and_sigmas_out_of_range():
    from trms_id.errors import EstimationError

    with pytest.raises(EstimationError, match=r"options.max_iter: must be an integer in \[0, 2147483647\]"):
        EstimationOptions(max_iter=2 ** 31)
    with pytest.raises(EstimationError, match="options.noise_sigma.y: 1e\\+200 is out of range"):
        EstimationOptions(noise_sigma={"y": 1e200})


# --- items 5 and 11: names become file and folder names ---------------------------------------------------------

@pytest.mark.parametrize("change, message", [
    (_set("data/train/0", {"file": "data/h.csv", "name": "a/b"}), "data.train[0].name: 'a/b' is used as a file"),
    (_set("data/validation/0", {"file": "data/h2.csv", "name": "../up"}), "data.validation[0].name: '../up'"),
    (_set("name", "../../X"), "name: '../../X' is used as a file or folder name"),
    (_set("name", "/tmp/absolute"), "name: '/tmp/absolute'"),
    (_set("name", "C:\\x"), "name: 'C:\\\\x'"),
    (_set("name", ".hidden"), "not starting with . or -"),
], ids=["source-slash", "source-dotdot", "name-dotdot", "name-absolute", "name-backslash", "name-leading-dot"])
def test_names_that_would_leave_their_folder_exit_2(ws, tmp_path, capsys, change, message):
    code, err, _ = _fit(ws, tmp_path, capsys, change, args=("--quiet",))
    assert code == 2 and message in err, err


def test_default_run_folder_stays_under_runs(ws, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    cfg = copy.deepcopy(BASE)
    del cfg["name"]
    path = ws / "my fit (v2).yaml"  # the default name is the file's stem, made a safe folder name
    path.write_text(yaml.safe_dump(cfg))
    assert load_config(path).name == "my_fit__v2_"
    assert main(["fit", str(path), "--quiet"]) == 0
    assert (tmp_path / "runs" / "my_fit__v2_" / "result.json").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["runs"]


def test_simulate_shares_the_name_rule(tmp_path, capsys):
    sim = tmp_path / "sim.yaml"
    sim.write_text(yaml.safe_dump({"name": "../evil", "model": "trms.newton", "experiment": "rahideh_mode_1",
                                   "duration": 1.0}))
    assert main(["simulate", str(sim), "--out", str(tmp_path / "out")]) == 2
    assert "name: '../evil' is used as a file or folder name" in capsys.readouterr().err


def test_figures_with_plots_on_and_a_failing_figure_leave_a_final_status(ws, tmp_path, capsys, monkeypatch):
    code, err, out = _fit(ws, tmp_path, capsys, lambda c: c["report"].update(plots=True))
    assert code == 0 and sorted(p.name for p in (out / "figures").iterdir()) == ["train_h.png", "validation_h2.png"]
    from matplotlib.figure import Figure

    _raise_in(monkeypatch, "matplotlib.figure.Figure.savefig", FileNotFoundError(2, "No such file or directory"))
    path = _write(ws, lambda c: c["report"].update(plots=True), name="fit_fig.yaml")
    with pytest.raises(FileNotFoundError):
        main(["fit", str(path), "--quiet", "--out", str(tmp_path / "fig")])
    assert (tmp_path / "fig" / "result.json").is_file()
    assert _status(tmp_path / "fig")["status"] == "error"
    assert Figure  # imported for the patch target above


# --- items 7 and 10: the YAML itself --------------------------------------------------------------------------------

def test_duplicate_keys_are_refused_naming_key_and_lines(ws, tmp_path, capsys):
    text = yaml.safe_dump(BASE, sort_keys=False).replace("parameters:\n", "parameters:\n  b_h: {value: 0.5}\n", 1)
    code, err, _ = _fit(ws, tmp_path, capsys, text=text)
    assert code == 2 and "parameters.b_h: key given twice in one mapping (lines" in err, err
    dup_top = yaml.safe_dump(BASE, sort_keys=False) + "name: other\n"
    code, err, _ = _fit(ws, tmp_path, capsys, text=dup_top)
    assert code == 2 and ": name: key given twice" in err, err


def test_merge_keys_may_override_without_being_duplicates(ws):
    text = (yaml.safe_dump({k: v for k, v in BASE.items() if k != "parameters"}, sort_keys=False)
            + "parameters:\n  k_cable: &p {value: 0.002, vary: true}\n  b_h: {<<: *p, value: 0.006}\n")
    path = ws / "merged.yaml"
    path.write_text(text)
    cfg = load_config(path)
    assert cfg.parameters["b_h"].value == 0.006 and cfg.parameters["b_h"].vary is True


def _alias_bomb(levels: int = 9) -> str:
    lines = ['    a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        prev, cur = chr(96 + i), chr(97 + i)
        lines.append(f"    {cur}: &{cur} [" + ", ".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_is_refused_quickly_in_fit_and_fit_many(ws, tmp_path, capsys):
    rest = yaml.safe_dump({k: v for k, v in BASE.items() if k != "description"}, sort_keys=False)
    path = ws / "bomb.yaml"
    path.write_text("description:\n  expanded:\n" + _alias_bomb() + rest)  # 9**9 strings once expanded
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"description.expanded.[a-i]: expands to more than {MAX_YAML_NODES}"):
        load_config(path)
    from trms_id.fleet import plan_fleet

    with pytest.raises(ConfigError, match="expands to more than"):
        plan_fleet(path, [str(ws / "data" / "h.csv")])  # used to hang in plan_fleet -> _hash
    assert main(["fit-many", str(path), "--datasets", str(ws / "data" / "h.csv"), "--out", str(tmp_path / "f")]) == 2
    assert "expands to more than" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30  # generous: the refusal visits each shared node once
    # a config reusing an anchor a few times is fine
    path.write_text("description: ok\n" + rest.replace("  fc_h:\n    value: 0.001\n", "  fc_h: &k {value: 0.001}\n")
                    .replace("  k_cable:\n    value: 0.002\n", "  k_cable: *k\n"))
    assert load_config(path).parameters["k_cable"].value == 0.001


def test_deeply_nested_flow_collections_are_refused_before_parsing(ws):
    # found by the YAML-text property test: PyYAML scans 2000 nested [ in ~30 s before failing
    path = ws / "deep.yaml"
    path.write_text(yaml.safe_dump(BASE) .replace("description: issue-15 regression base\n", "") +
                    "description: " + "[" * 2000 + "]" * 2000 + "\n")
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match="nested 2000 levels deep"):
        load_config(path)
    assert time.perf_counter() - t0 < 5


def test_recursive_alias_is_refused(ws):
    path = ws / "recursive.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in BASE.items() if k != "description"}) +
                    "description: &d [*d]\n")
    with pytest.raises(ConfigError, match=r"description\[0\]: a YAML alias refers to a mapping or list that contains it"):
        load_config(path)


# --- item 13: each message blames the right key ----------------------------------------------------------------

@pytest.mark.parametrize("change, message", [
    (_set("data/outputs", ["alpha_h", "alpha_h"]), "data.outputs[1]: 'alpha_h' is listed twice"),
    (_set("data/train", ["data/h.csv", "data/h.csv"]), "data.train[1]: experiment name 'h' is already used by "
                                                        "data.train[0]"),
    (_set("model", {"name": "trms.nope"}), "model.name: unknown model 'trms.nope'"),
    (_set("model", "trms.nope"), "model.name: unknown model 'trms.nope'"),
    (_set("data/train/0", {"file": "data/h.csv", "x0": {"bogus": 1.0}}),
     "data.train[0].x0.bogus: model trms.horizontal has no state 'bogus'"),
    (_set("data/validation/0", {"measured": "no_such_recording"}),
     "data.validation[0].measured: unknown measured dataset 'no_such_recording'"),
    (_set("parameters/k_t", {"value": 1e-4}), "parameters.k_t: model trms.horizontal has no parameter 'k_t'"),
], ids=["outputs-twice", "train-file-twice", "unknown-model", "unknown-model-string", "x0-unknown-state",
        "unknown-measured", "unknown-parameter"])
def test_messages_blame_the_right_key(ws, tmp_path, capsys, change, message):
    code, err, _ = _fit(ws, tmp_path, capsys, change)
    assert code == 2 and message in err, err


def test_the_same_file_twice_with_its_own_name_is_fine(ws, tmp_path, capsys):
    code, err, _ = _fit(ws, tmp_path, capsys, _set("data/train", ["data/h.csv", {"file": "data/h.csv", "name": "h_again"}]))
    assert code == 0, err


def test_renamed_coupling_gain_is_suggested(tmp_path):
    from trms_id.pipeline import apply_parameter_config
    from trms_id.config import ParameterConfig

    model = build_model("trms.lagrange")
    with pytest.raises(ConfigError, match=r"parameters.k_t: model trms.lagrange has no parameter 'k_t'; did you "
                                          r"mean k_t_lin \(N·m·s/rad"):
        apply_parameter_config(model.parameters, {"k_t": ParameterConfig(value=1e-4)}, model.name)


# --- item 15: regress checks its golden files first; discover takes --quiet ----------------------------------

def test_regress_without_golden_file_says_so_before_fitting(ws, tmp_path, capsys, monkeypatch):
    def no_fit(*a, **k):
        raise AssertionError("regress fitted before checking its golden files")

    monkeypatch.setattr(pipeline.regressing, "run_fit", no_fit)
    path = _write(ws, name="regress.yaml")
    assert main(["regress", str(path), "--golden", str(tmp_path / "none"), "--quiet"]) == 2
    assert "create it with --update" in capsys.readouterr().err


def test_discover_accepts_quiet():
    from trms_id.cli.main import _parser

    assert _parser().parse_args(["discover", "c.yaml", "--quiet"]).quiet is True


def test_parse_config_still_accepts_the_base(ws):
    cfg = parse_config(copy.deepcopy(BASE), ws / "fit.yaml")
    assert cfg.name == "fuzz" and cfg.data.outputs == ("alpha_h",)


# --- the model terms the issue names: cubic cable physics, term labels, coupling-gain names -------------------

def _yaw_torque_term(model, alpha_h: float, values: dict) -> float:
    """J_h·dΩ_h/dt of trms.horizontal at rest except α_h, with the parameter values given."""
    import casadi as ca

    xdot, _ = model.reduced_ode()
    f = ca.Function("f", [model.x, model.u, model.p], [xdot])
    x = np.zeros(model.nx)
    x[model.state_names.index("alpha_h")] = alpha_h
    p = model.parameters.with_values(values).values
    return float(f(x, [0.0], p)[model.state_names.index("omega_h")])


def test_cubic_cable_computes_the_documented_k3_times_offset_angle_cubed():
    model = build_model("trms.horizontal", terms={"friction_yaw": "viscous"},
                        add=[{"kind": "cable.cubic", "at": "cable"}])
    a0 = model.parameters["alpha0_cable"]
    assert a0.vary is False and a0.value == 0.0 and a0.unit == "rad"  # fixed at 0 unless a config frees it
    k3, alpha, offset = 0.05, 0.4, 0.1
    base = _yaw_torque_term(model, alpha, {"k3_cable": 0.0, "alpha0_cable": offset})
    with_cubic = _yaw_torque_term(model, alpha, {"k3_cable": k3, "alpha0_cable": offset})
    at_zero = _yaw_torque_term(model, alpha, {"k3_cable": k3, "alpha0_cable": 0.0})
    ratio = (with_cubic - base) / (at_zero - _yaw_torque_term(model, alpha, {"k3_cable": 0.0}))
    assert ratio == pytest.approx(((alpha - offset) / alpha) ** 3, rel=1e-9)  # (α_h − α₀)³, not α_h³
    # with an estimated neutral angle of the linear cable (offset: true), the cubic shares it: one cable, one α₀
    shared = build_model("trms.horizontal", terms={"cable": {"kind": "linear", "offset": True}},
                         add=[{"kind": "cable.cubic", "at": "cable"}])
    assert [n for n in shared.parameters.names if n.startswith("alpha0")] == ["alpha0_cable"]
    assert shared.parameters["alpha0_cable"].vary is True


def test_added_term_labels_name_their_family():
    model = build_model("trms.horizontal", add=[{"kind": "cable.cubic", "at": "cable"},
                                                {"kind": "friction.viscous", "at": "yaw"}])
    terms = model.describe()["terms"]
    assert terms["extra[0]@cable"] == "cable.cubic" and terms["extra[1]@yaw"] == "friction.viscous"
    assert terms["cable"] == "linear"  # a slot's term: the slot names the family


def test_each_coupling_kind_has_its_own_gain_name_and_unit():
    units = {}
    for kind in ("momentum", "linear"):
        m = build_model("trms.newton", terms={"coupling_tail_pitch": kind, "coupling_main_yaw": kind})
        units[kind] = {n: m.parameters[n].unit for n in m.parameters.names if n.startswith(("k_t", "k_m"))
                       and n not in ("k_tv", "k_th")}
    assert units["momentum"] == {"k_t": "N·m·s²/rad", "k_m": "N·m·s²/rad"}
    assert units["linear"] == {"k_t_lin": "N·m·s/rad", "k_m_lin": "N·m·s/rad"}
    gains = {s: build_model("trms.chalupa", terms={"coupling_main_yaw": {"kind": "filter", "source": s}})
             .parameters for s in ("moment", "speed")}
    assert gains["moment"]["K_c_m"].unit == "-" and "K_c_m" not in gains["speed"]
    assert gains["speed"]["K_c_m_speed"].unit == "N·m·s/rad"


def test_synthetic_data_is_never_labelled_measured():
    from trms_id.reporting.plots import data_label

    ds = make_synthetic(build_model("trms.horizontal"), inputs={"u_h": 1.0}, duration=0.5, dt=0.05, name="s")
    assert data_label(ds.meta) == "synthetic data"
    assert data_label({"kind": "measured", "dataset": "emps_training"}) == "measured"
    assert data_label({}) == "data"


@pytest.mark.parametrize("kind", ["linear", "polynomial"])
def test_cable_offset_option_must_be_a_boolean(kind):
    # checked by Term against the default's type (the cable terms no longer repeat the check)
    with pytest.raises(ModelError, match="offset must be true or false"):
        build_model("trms.horizontal", terms={"cable": {"kind": kind, "offset": "yes"}})
