"""Property tests: malformed configs and datasets never produce a traceback, only TrmsIdError / exit code 2.

Hypothesis feeds random YAML structures, mutated copies of a valid fit config (wrong types, unknown
keys, reversed bounds, NaN, missing files, deleted entries) and structurally damaged datasets to
``trms_id.config.parse_config`` / ``load_config``, to the pipeline loaders (model, parameters, data,
problem set-up), to ``trms-id fit`` in-process (``trms_id.cli.main``) and to
``trms_id.data.read_dataset``. Anything but a TrmsIdError (or, for a config that is in fact valid,
reaching the solver) fails the test — except the *known* leaks listed in ``KNOWN_LEAKS``, each of
which has its own strict-xfail regression test below so that it is documented, not hidden; when
one is fixed its xfail turns into a failure and the entry must be removed.
"""

from __future__ import annotations

import contextlib
import copy
import io
import itertools
import math
import re
import shutil
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from trms_id.cli import main
from trms_id.config import FitConfig, load_config, parse_config
from trms_id.data import read_dataset, validate_dataset, write_dataset
from trms_id.errors import TrmsIdError
from trms_id.estimation import EstimationProblem
from trms_id.models.registry import build_model
from trms_id.pipeline import (apply_parameter_config, estimation_options, load_data, model_from_config,
                              resolved_config)
from trms_id.data.synthetic import make_synthetic

_SETTINGS = settings(max_examples=120, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
_CLI_SETTINGS = settings(_SETTINGS, max_examples=80)


# --- a small valid workspace: one dataset, one config -------------------------------------------------
_WS: dict[str, Path] = {}


def _workspace() -> Path:
    """Folder with ``data/h.csv`` (+ sidecar), a 2 s trms.horizontal record at 50 ms, and ``fit.yaml``."""
    if not _WS:
        root = Path(tempfile.mkdtemp(prefix="trms_prop_"))
        model = build_model("trms.horizontal")
        ds = make_synthetic(model, inputs={"u_h": {"type": "sine", "amplitude": 3.0, "frequency": 0.5}},
                            duration=2.0, dt=0.05, noise={"alpha_h": {"sigma": 1e-3}}, seed=1, name="h")
        write_dataset(ds, root / "data")
        (root / "fit.yaml").write_text(yaml.safe_dump(BASE))
        _WS["root"] = root
    return _WS["root"]


@pytest.fixture(scope="module", autouse=True)
def _remove_workspace():
    yield
    if _WS:
        shutil.rmtree(_WS.pop("root"), ignore_errors=True)


BASE: dict[str, Any] = {
    "name": "prop",
    "description": "property-test base config",
    "model": {"name": "trms.horizontal",
              "terms": {"friction_yaw": {"kind": "coulomb", "width": 0.01}, "cable": "linear"},
              "options": {"alpha_v": 0.0}},
    "parameters": {
        "b_h": {"value": 0.006, "lower": 0.0, "upper": 1.0, "vary": True},
        "fc_h": {"value": 0.001, "vary": True},
        "k_cable": 0.002,
        "J_tr": {"fixed": True}, "B_tr": {"vary": False}, "k_th": {"vary": False},
        "k_fhp": {"vary": False, "unit": "N·s²/rad²"}, "k_fhn": {"vary": False, "scale": 1e-7},
    },
    "data": {
        "outputs": ["alpha_h"],
        "columns": {"alpha_h": {"column": "alpha_h", "unit": "rad"}},
        "train": ["data/h.csv", {"file": "data/h.csv", "name": "h2", "window": [0.0, 1.5], "x0": {"omega_h": 0.0}}],
        "validation": [{"file": "data/h.csv", "name": "hv", "resample": 0.1}],
    },
    "estimation": {"method": "multiple_shooting", "shooting_interval": 5,
                   "integrator": {"method": "rk4", "substeps": 1},
                   "initial_states": {"default": "fixed", "alpha_h": "estimate"},
                   "noise_sigma": {"alpha_h": 0.001}, "hessian": "gauss-newton", "tol": 1e-6, "max_iter": 5,
                   "linear_solver": "mumps", "multistart": 1, "seed": 0},
    "report": {"plots": False, "title": "property"},
}


# --- known leaks (each has a strict-xfail test below) --------------------------------------------------
@dataclass(frozen=True)
class Leak:
    """A non-TrmsIdError exception already found and reported: its type, where it is raised, its text."""

    name: str
    types: tuple[type, ...]
    where: str  # substring of the file of the innermost trms_id frame
    pattern: str  # regex on the message

    def matches(self, exc: BaseException) -> bool:
        if not isinstance(exc, self.types) or not re.search(self.pattern, str(exc)):
            return False
        frames = [f.filename for f in traceback.extract_tb(exc.__traceback__) if "trms_id" in f.filename]
        return bool(frames) and self.where in frames[-1]


# Every leak found so far has been fixed; each keeps its regression case in _LEAK_CASES below. A new
# leak found by the properties is catalogued here (with a case below) until it is fixed.
KNOWN_LEAKS: tuple[Leak, ...] = ()


class _ReachedSolver(Exception):
    """Raised by the patched solver: the config was valid all the way to the solve."""


def _classify(call: Callable[[], Any]) -> str:
    """'ok' (returned), 'rejected' (TrmsIdError), 'solver' (valid config) or 'known:<leak>'; else re-raise."""
    try:
        call()
    except TrmsIdError as exc:
        assert str(exc).strip(), "an error without a message"
        return "rejected"
    except _ReachedSolver:
        return "solver"
    except Exception as exc:  # noqa: BLE001 — the property under test
        for leak in KNOWN_LEAKS:
            if leak.matches(exc):
                return f"known:{leak.name}"
        raise
    return "ok"


# --- strategies ----------------------------------------------------------------------------------------
_WORDS = ["", "abc", "inf", "-inf", ".nan", "nan", "nope.csv", "missing/h.csv", "estimate", "fixed", "data",
          "rk4", "cvodes", "idas", "collocation", "off", "on", "viscous", "stribeck", "table", "trms.tf",
          "deg", "m", "rad", "alpha_h", "u_h", "omega_h", "friction.coulomb", "yaw", "exact", "single_shooting"]
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 12), st.sampled_from([2 ** 70, -(2 ** 70), 10 ** 9]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e-300, 1e300, -0.0, 1e-12]),
    st.sampled_from(_WORDS), st.text(max_size=6),
)
KEYS = st.one_of(st.sampled_from(["kind", "value", "lower", "upper", "file", "method", "default", "column",
                                  "unit", "at", "vary", "foo"]), st.text(max_size=5), st.integers(0, 3))
JUNK = st.recursive(SCALARS, lambda c: st.lists(c, max_size=3) | st.dictionaries(KEYS, c, max_size=3),
                    max_leaves=6)


_LEAF_JUNK = {
    "float": st.sampled_from([float("nan"), float("inf"), -float("inf"), -1.0, 0.0, 1e300, 1e-300, 2.0 ** 70,
                              1e200, -1e200, 1e155, "1.0", True, None]) | st.floats(),
    # C-int limits and values beyond them (issue 15: IPOPT max_iter, interval lengths, huge records)
    "int": st.sampled_from([0, -1, 2, 3, 7, 1.5, "3", True, None, 2 ** 31 - 1, 2 ** 31, 2 ** 32, 10 ** 20, 41, 500]),
    # names that are paths (run folders, figures), solvers that may not be installed
    "str": st.sampled_from(["", "x", "nope", "inf", 5, None, True, "viscous", "stribeck", "polynomial", "table",
                            "cvodes", "idas", "collocation", "exact", "single_shooting", "estimate", "data",
                            "deg", "m", "trms.vertical", "gyro.output", "a/b", "../x", "/abs/x", ".hidden",
                            "ma57", "ma27", "spral"]),
    "bool": st.sampled_from(["yes", 1, 0, None, "true"]),
}


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / list indices) inside a nested config."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _parent(cfg: Any, path: tuple) -> Any:
    node = cfg
    for k in path[:-1]:
        node = node[k]
    return node


@st.composite
def mutated_configs(draw) -> tuple[dict, list[str]]:
    """A copy of BASE with 1–3 random mutations; returns it and a readable list of what was done."""
    cfg = copy.deepcopy(BASE)
    done = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(cfg)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(cfg, path)
        op = draw(st.sampled_from(["leaf", "leaf", "replace", "delete", "add_key", "bounds", "missing_file"]))
        try:
            current = parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            continue
        if op == "leaf":
            # a same-kind but bad value for a leaf: deeper code paths than a wholesale replacement
            if isinstance(current, (dict, list)):
                continue
            parent[path[-1]] = draw(_LEAF_JUNK[type(current).__name__] if type(current).__name__ in _LEAF_JUNK
                                    else SCALARS)
        elif op == "replace":
            parent[path[-1]] = draw(JUNK)
        elif op == "delete":
            del parent[path[-1]]
        elif op == "add_key":
            if isinstance(current, dict):
                current[draw(KEYS)] = draw(JUNK)
            else:
                parent[path[-1]] = {draw(KEYS): draw(JUNK)}
        elif op == "bounds":
            # reversed bounds / value outside / equal bounds on a parameter mapping
            pars = cfg.get("parameters")
            if isinstance(pars, dict) and pars:
                name = draw(st.sampled_from(sorted(map(str, pars))))
                lo, hi = draw(st.sampled_from([(1.0, 0.1), (0.5, 0.5), (-1.0, -2.0), (0.0, 1e-9)]))
                pars[name] = {"value": draw(st.sampled_from([lo, hi, 5.0, -5.0, float("nan")])), "lower": lo,
                              "upper": hi}
                path = ("parameters", name)
        else:
            parent[path[-1]] = draw(st.sampled_from(["nope.csv", "data/nope.csv", "data/h.yaml", "data",
                                                     "/nonexistent/x.csv", "fit.yaml"]))
        done.append(f"{op} {'.'.join(map(str, path))}")
    return cfg, done


# --- 1. parse_config on any structure ----------------------------------------------------------------
@_SETTINGS
@given(JUNK | st.dictionaries(st.sampled_from(["name", "description", "model", "parameters", "data",
                                              "estimation", "report", "extra"]), JUNK, max_size=7))
def test_parse_config_of_any_structure_raises_only_config_errors(raw):
    root = _workspace()
    outcome = _classify(lambda: parse_config(raw, root / "fit.yaml"))
    event(outcome)
    assert outcome in ("ok", "rejected"), outcome


@_SETTINGS
@given(st.text(max_size=300) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_load_config_of_any_text_raises_only_config_errors(text):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.yaml"
        p.write_bytes(text.encode("utf-8", "surrogatepass"))
        assert _classify(lambda: load_config(p)) in ("ok", "rejected")


def test_base_config_is_valid():
    """The mutation base passes every loader, so rejections of mutants come from the mutations."""
    cfg = parse_config(copy.deepcopy(BASE), _workspace() / "fit.yaml")
    assert _classify(lambda: _load_everything(cfg)) == "ok"


# --- 2. the pipeline loaders on mutated configs ------------------------------------------------------------
def _load_everything(cfg: FitConfig) -> None:
    """What ``run_fit`` does before the solver: model, parameters, data, options, problem, resolved config."""
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    loaded = load_data(cfg, model)
    options = estimation_options(cfg)
    EstimationProblem(model, loaded.experiments["train"], params, options)
    yaml.safe_dump(resolved_config(cfg, model, params))


@_SETTINGS
@given(mutated_configs())
def test_mutated_configs_raise_only_trms_id_errors_in_the_loaders(mutant):
    cfg, done = mutant
    root = _workspace()
    outcome = _classify(lambda: _load_everything(parse_config(cfg, root / "fit.yaml")))
    event(outcome)
    assert outcome == "ok" or outcome == "rejected" or outcome.startswith("known:"), (outcome, done)


# --- 3. trms-id fit in-process on mutated configs -------------------------------------------------------------
_RUNS = itertools.count()


def _patched_solve(self, progress=None):
    # Build the NLP (this is where integrator options reach CasADi) unless the integrator would
    # unroll an absurd number of RK4 substeps or collocation points: those exhaust the memory
    # (see the report: estimation.integrator.substeps/degree have no upper bound), then stop
    # before IPOPT — the property is about configs, not about solving.
    integ = self.options.integrator
    if integ.substeps <= 8 and (not isinstance(integ.degree, int) or integ.degree <= 8):
        self.build()
    raise _ReachedSolver


def _fit_cli(path: Path, monkeypatch) -> tuple[int | str, str]:
    monkeypatch.setattr(EstimationProblem, "solve", _patched_solve)
    out, err = io.StringIO(), io.StringIO()
    out_dir = path.parent / "runs" / f"run{next(_RUNS)}"
    result: list = []

    def call():
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            result.append(main(["fit", str(path), "--quiet", "--out", str(out_dir)]))

    outcome = _classify(call)
    _assert_final_status(out_dir)
    return (result[0] if result else outcome), err.getvalue()


def _assert_final_status(out_dir: Path) -> None:
    """Whatever happened, a run folder that exists says how the run ended (issue 15 item 2)."""
    status = out_dir / "status.json"
    if out_dir.exists():
        assert status.is_file(), f"{out_dir} has no status.json"
        doc = yaml.safe_load(status.read_text(encoding="utf-8"))
        assert doc["status"] in ("converged", "unreliable", "failed", "error", "interrupted"), doc


@_CLI_SETTINGS
@given(mutant=mutated_configs())
def test_trms_id_fit_on_mutated_configs_exits_2_without_traceback(mutant, monkeypatch):
    cfg, done = mutant
    root = _workspace()
    with tempfile.TemporaryDirectory(dir=root) as d:
        path = Path(d) / "fit.yaml"
        # the mutant keeps the base's relative paths working from the sub-folder
        (Path(d) / "data").symlink_to(root / "data")
        path.write_text(yaml.safe_dump(cfg, allow_unicode=True))
        code, err = _fit_cli(path, monkeypatch)
    event(str(code))
    if code == "solver" or (isinstance(code, str) and code.startswith("known:")):
        return
    assert code == 2, (code, done, err)
    assert err.startswith("error: ") and "Traceback" not in err, err


# --- 4. the error categories of the issue, each naming its YAML path -------------------------------------------
def _with(changes: Callable[[dict], None]) -> dict:
    cfg = copy.deepcopy(BASE)
    changes(cfg)
    return cfg


def _set(path: str, value: Any) -> Callable[[dict], None]:
    def apply(cfg: dict) -> None:
        keys = [int(k) if k.isdigit() else k for k in path.split("/")]
        node = cfg
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return apply


@pytest.mark.parametrize("change, message", [
    # unknown keys, at every level
    (_set("bogus", 1), "config.bogus: unknown key"),
    (_set("model/colour", "red"), "model.colour: unknown key"),
    (_set("parameters/b_h/min", 0.0), "parameters.b_h.min: unknown key"),
    (_set("data/train/1/windows", [0, 1]), "data.train[1].windows: unknown key"),
    (_set("data/columns/alpha_h/units", "rad"), "data.columns.alpha_h.units: unknown key"),
    (_set("estimation/integrator/step", 2), "estimation.integrator.step: unknown key"),
    (_set("estimation/shooting", 5), "estimation.shooting: unknown key"),
    (_set("report/plot", True), "report.plot: unknown key"),
    (_set("model/terms/friction_pitch", "viscous"), "model.terms.friction_pitch: model trms.horizontal has no term slot"),
    (_set("model/options/pitch", 0.1), "model.options.pitch: model trms.horizontal has no option"),
    (_set("parameters/b_x", 1.0), "parameters.b_x: model trms.horizontal has no parameter"),
    # wrong types
    (_set("parameters/b_h/value", "big"), "parameters.b_h.value: expected a number, got 'big'"),
    (_set("parameters/b_h/vary", "yes"), "parameters.b_h.vary: expected true or false"),
    (_set("estimation/tol", "small"), "estimation.tol: expected a number"),
    (_set("estimation/shooting_interval", 2.5), "estimation.shooting_interval: expected an integer"),
    (_set("data/train", 5), "data.train: expected a list of datasets"),
    (_set("data/outputs", {"alpha_h": 1}), "data.outputs: expected a list of names"),
    (_set("report/plots", "yes"), "report.plots: expected true or false"),
    (_set("model/terms/cable", {"kind": "polynomial", "degree": "three"}), "model.terms.cable: term cable.polynomial"),
    # reversed / impossible bounds, values outside them
    (_set("parameters/b_h", {"lower": 1.0, "upper": 0.1}), "parameters.b_h: lower (1) must be < upper (0.1)"),
    (_set("parameters/b_h", {"value": 2.0, "upper": 1.0}), "parameters.b_h: value 2 outside its bounds [0, 1]"),
    (_set("parameters/fc_h", {"value": -0.1}), "parameters.fc_h: value -0.1 outside its bounds"),
    (_set("data/train/1/window", [1.5, 0.0]), "data.train[1].window: start (1.5) must be < stop (0)"),
    # NaN and infinity
    (_set("parameters/b_h/value", float("nan")), "parameters.b_h.value: expected a finite number, got nan"),
    (_set("parameters/k_cable", float("inf")), "parameters.k_cable: expected a finite number, got inf"),
    (_set("estimation/noise_sigma/alpha_h", float("nan")), "estimation.noise_sigma.alpha_h: expected a finite"),
    (_set("estimation/initial_states/alpha_h", float("nan")), "estimation.initial_states.alpha_h: expected a finite"),
    (_set("data/train/1/window", [float("nan"), 1.0]), "data.train[1].window[0]: expected a finite number"),
    (_set("data/train/1/x0/omega_h", float("nan")), "data.train[1].x0.omega_h: expected a finite number"),
    # missing files
    (_set("data/train/0", "data/nope.csv"), "data.train[0].file:"),
    (_set("data/validation/0/file", "../elsewhere/h.csv"), "data.validation[0].file:"),
    (_set("model", {"file": "models/mine.py"}), "model.file:"),
])
def test_config_errors_exit_2_naming_the_yaml_path(change, message, tmp_path, monkeypatch):
    root = _workspace()
    path = root / f"case{next(_RUNS)}.yaml"
    path.write_text(yaml.safe_dump(_with(change), allow_unicode=True))
    code, err = _fit_cli(path, monkeypatch)
    assert code == 2, (code, err)
    assert message in err and "Traceback" not in err, err


def test_missing_config_and_missing_sidecar_exit_2(tmp_path, monkeypatch):
    code, err = _fit_cli(tmp_path / "absent.yaml", monkeypatch)
    assert code == 2 and "absent.yaml does not exist" in err
    root = _workspace()
    lonely = tmp_path / "lonely.csv"
    lonely.write_bytes((root / "data" / "h.csv").read_bytes())  # a CSV without its .yaml sidecar
    path = tmp_path / "fit.yaml"
    cfg = _with(lambda c: c["data"].update(train=[str(lonely)], validation=[]))
    path.write_text(yaml.safe_dump(cfg))
    code, err = _fit_cli(path, monkeypatch)
    assert code == 2 and "lonely.yaml: dataset sidecar does not exist" in err, err


# --- 5. damaged datasets -------------------------------------------------------------------------------------
def _valid_frame() -> tuple[list[str], list[list[str]], dict]:
    root = _workspace()
    lines = (root / "data" / "h.csv").read_text().splitlines()
    side = yaml.safe_load((root / "data" / "h.yaml").read_text())
    return lines[0].split(","), [ln.split(",") for ln in lines[1:]], side


@st.composite
def damaged_datasets(draw) -> tuple[str, str, list[str]]:
    """CSV and sidecar text of the valid dataset after 1–3 structural damages."""
    header, rows, side = _valid_frame()
    done = []
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["cell", "swap_rows", "drop_row", "jitter_time", "drop_field", "header",
                                   "dup_column", "side_value", "side_delete", "side_add", "unit", "rows_count",
                                   "no_rows"]))
        ncol = len(header)
        if op == "cell" and rows:
            i, j = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, ncol - 1))
            if j < len(rows[i]):
                rows[i][j] = draw(st.sampled_from(["nan", "inf", "-inf", "", "x", "1e400", "1,2", "0x10", " 1"]))
        elif op == "swap_rows" and len(rows) > 2:
            i = draw(st.integers(0, len(rows) - 2))
            rows[i], rows[i + 1] = rows[i + 1], rows[i]
        elif op == "drop_row" and rows:
            del rows[draw(st.integers(0, len(rows) - 1))]
        elif op == "jitter_time" and rows:
            i = draw(st.integers(0, len(rows) - 1))
            rows[i][0] = repr(float(rows[i][0]) + draw(st.sampled_from([1e-3, -1e-3, 0.05, -0.05, 1.0])))
        elif op == "drop_field" and rows:
            i = draw(st.integers(0, len(rows) - 1))
            if rows[i]:
                rows[i].pop()
        elif op == "header":
            header[draw(st.integers(0, ncol - 1))] = draw(st.sampled_from(["", "t", "1x", "alpha h", "u_h", "zz"]))
        elif op == "dup_column":
            j = draw(st.integers(0, ncol - 1))
            header.append(header[j])
            for r in rows:
                if j < len(r):
                    r.append(r[j])
        elif op == "side_value":
            side[draw(st.sampled_from(["format", "sample_time", "rows", "units", "meta"]))] = draw(JUNK)
        elif op == "side_delete":
            side.pop(draw(st.sampled_from(["format", "sample_time", "rows", "units", "meta"])), None)
        elif op == "side_add":
            side[draw(st.sampled_from(["unit", "comment", "rows2"]))] = draw(JUNK)
        elif op == "unit" and isinstance(side.get("units"), dict):
            col = draw(st.sampled_from(header + ["extra"]))
            side["units"][col] = draw(st.sampled_from(["deg", "furlong", "", None, 3, "s", "rad", "m"]))
        elif op == "rows_count" and isinstance(side.get("rows"), int):
            side["rows"] += draw(st.sampled_from([-1, 1, -len(rows)]))
        elif op == "no_rows":
            rows = []
        done.append(op)
    csv = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    return csv, yaml.safe_dump(side, allow_unicode=True), done


def _write_frame(folder: Path, csv: str, side: str) -> Path:
    p = folder / "h.csv"
    p.write_text(csv)
    p.with_suffix(".yaml").write_text(side)
    return p


@_SETTINGS
@given(damaged_datasets())
def test_damaged_datasets_raise_only_data_errors(damaged):
    csv, side, done = damaged
    with tempfile.TemporaryDirectory() as d:
        path = _write_frame(Path(d), csv, side)
        box: list = []
        outcome = _classify(lambda: box.append(read_dataset(path, required=("u_h", "alpha_h"))))
        assert outcome in ("ok", "rejected"), (outcome, done)
        event(outcome)
        if outcome == "ok":  # whatever is accepted is a valid dataset with the sidecar's row count
            ds = box[0]
            validate_dataset(ds)
            assert ds.n == yaml.safe_load(side)["rows"]
            assert np.all(np.isfinite(ds.t)) and np.all(np.diff(ds.t) > 0)


@_CLI_SETTINGS
@given(damaged=damaged_datasets())
def test_trms_id_fit_on_damaged_datasets_exits_2_naming_the_file(damaged, monkeypatch):
    csv, side, done = damaged
    root = _workspace()
    with tempfile.TemporaryDirectory(dir=root) as d:
        folder = Path(d)
        (folder / "data").mkdir()
        _write_frame(folder / "data", csv, side)
        path = folder / "fit.yaml"
        path.write_text(yaml.safe_dump(BASE))
        code, err = _fit_cli(path, monkeypatch)
    event(str(code))
    if code == "solver":  # the damage left a valid dataset (e.g. a renamed column nobody reads)
        return
    assert code == 2, (code, done, err)
    assert "Traceback" not in err, err
    assert "h.csv" in err or "h.yaml" in err or "dataset h" in err, (done, err)


# --- 5b. mutations of the YAML text (what a dict cannot hold: duplicate keys, anchors, aliases) --------------
@st.composite
def mutated_yaml_texts(draw) -> tuple[str, list[str]]:
    """The base config's YAML text after 1–3 text-level mutations (issue 15 items 7 and 10)."""
    lines = yaml.safe_dump(BASE, sort_keys=False).splitlines()
    done = []
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["dup_line", "dup_block", "anchor_alias", "bomb", "recursive", "merge", "deep"]))
        i = draw(st.integers(0, len(lines) - 1))
        indent = len(lines[i]) - len(lines[i].lstrip())
        if op == "dup_line":  # the same key twice in one mapping (or a repeated list item, which is fine)
            lines.insert(i + 1, lines[i])
        elif op == "dup_block":  # a top-level section given twice
            top = [k for k, ln in enumerate(lines) if ln and not ln.startswith(" ")]
            start = draw(st.sampled_from(top))
            end = next((k for k in top if k > start), len(lines))
            lines += lines[start:end]
        elif op == "anchor_alias" and ":" in lines[i] and not lines[i].rstrip().endswith(":"):
            key, _, value = lines[i].partition(":")
            lines[i] = f"{key}: &v{i}{value}"
            lines.append(f"description: *v{i}")
        elif op == "bomb":
            depth = draw(st.integers(3, 9))
            bomb = ["x_bomb:", '  a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
            bomb += [f"  {chr(97 + k)}: &{chr(97 + k)} [" + ", ".join([f"*{chr(96 + k)}"] * 9) + "]"
                     for k in range(1, depth)]
            lines = bomb + lines
        elif op == "recursive":
            lines.append("description: &r [1, *r]")
        elif op == "merge" and indent == 2 and lines[i].strip().endswith(":"):
            lines.insert(i + 1, " " * (indent + 2) + "<<: {value: 0.5}")
        elif op == "deep":
            lines.append("description: " + "[" * draw(st.sampled_from([50, 2000])) + "]" * 1)
        done.append(op)
    return "\n".join(lines) + "\n", done


@settings(_SETTINGS, max_examples=80)
@given(mutated_yaml_texts())
def test_mutated_yaml_texts_raise_only_config_errors_quickly(mutant):
    import time

    text, done = mutant
    with tempfile.TemporaryDirectory(dir=_workspace()) as d:
        path = Path(d) / "fit.yaml"
        (Path(d) / "data").symlink_to(_workspace() / "data")
        path.write_text(text, encoding="utf-8")
        t0 = time.perf_counter()
        # reading and validating is where duplicate keys and aliases act; hashing the raw config is what
        # fit-many does with it next (an unexpanded alias bomb hung there)
        from trms_id.fleet import _hash

        outcome = _classify(lambda: _hash(load_config(path).raw))
        elapsed = time.perf_counter() - t0
    event(outcome)
    assert outcome in ("ok", "rejected"), (outcome, done)
    assert elapsed < 20, (elapsed, done)  # an alias bomb is refused, not expanded


# --- 5c. real (short) fits on mutated configs: the paths after the solve -------------------------------------
_MODEL_PARAMS = None


@st.composite
def post_solve_configs(draw) -> tuple[dict, list[str]]:
    """Valid-looking configs that reach the solver and the evaluation: widened bounds (values beyond the
    model's own), fixed/free flips, figure on/off, data-source names, validation records (issue 15 items 1, 5)."""
    global _MODEL_PARAMS
    if _MODEL_PARAMS is None:
        _MODEL_PARAMS = build_model("trms.horizontal", terms=BASE["model"]["terms"],
                                    options=BASE["model"]["options"]).parameters
    cfg = copy.deepcopy(BASE)
    cfg["estimation"]["max_iter"] = draw(st.sampled_from([1, 3]))
    cfg["report"]["plots"] = draw(st.booleans())
    done = [f"plots={cfg['report']['plots']}"]
    for _ in range(draw(st.integers(1, 3))):
        p = _MODEL_PARAMS[draw(st.sampled_from([q.name for q in _MODEL_PARAMS if q.vary or q.name in ("B_tr", "J_tr")]))]
        span = max(abs(p.value), p.typical) * draw(st.sampled_from([3.0, 30.0]))
        lo = p.lower if not math.isfinite(p.lower) else p.lower - span * draw(st.sampled_from([0.0, 1.0]))
        hi = p.upper if not math.isfinite(p.upper) else p.upper + span
        value = draw(st.sampled_from([p.value, hi - 0.1 * span if math.isfinite(hi) else p.value + span,
                                      lo + 0.1 * span if math.isfinite(lo) else p.value - span]))
        cfg["parameters"][p.name] = {"value": value, "lower": lo if math.isfinite(lo) else "-inf",
                                     "upper": hi if math.isfinite(hi) else "inf", "vary": draw(st.booleans())}
        done.append(f"{p.name}={cfg['parameters'][p.name]}")
    name = draw(st.sampled_from([None, "h.v1", "x-y_z", "a/b", "..", "h2"]))
    if name is not None:
        cfg["data"]["validation"][0]["name"] = name
        done.append(f"validation name {name!r}")
    return cfg, done


def _real_fit(path: Path, out_dir: Path) -> tuple[int | str, str]:
    out, err = io.StringIO(), io.StringIO()
    result: list = []

    def call():
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            result.append(main(["fit", str(path), "--quiet", "--out", str(out_dir)]))

    outcome = _classify(call)
    _assert_final_status(out_dir)
    return (result[0] if result else outcome), err.getvalue()


@pytest.mark.slow  # real IPOPT solves (a few iterations each on 41 samples)
@settings(_SETTINGS, max_examples=16)
@given(post_solve_configs())
def test_real_short_fits_on_mutated_configs_end_with_a_status_and_no_traceback(mutant):
    cfg, done = mutant
    root = _workspace()
    with tempfile.TemporaryDirectory(dir=root) as d:
        path = Path(d) / "fit.yaml"
        (Path(d) / "data").symlink_to(root / "data")
        path.write_text(yaml.safe_dump(cfg, allow_unicode=True))
        out_dir = Path(d) / "run"
        code, err = _real_fit(path, out_dir)
        event(str(code))
        assert code in (0, 1, 2), (code, done, err)
        assert "Traceback" not in err, err
        if code in (0, 1):  # a finished fit: its result and its evaluation of every split are written
            res = yaml.safe_load((out_dir / "result.json").read_text())
            assert set(res["evaluation"]) >= {"train", "validation"}, done
            assert cfg["report"]["plots"] == any((out_dir / "figures").iterdir()), done


# --- 6. regression tests of the leaks the properties found (all fixed) ----------------------------------------
def _leak_outcome(change: Callable[[dict], None], monkeypatch) -> tuple[int | str, str]:
    root = _workspace()
    path = root / f"leak{next(_RUNS)}.yaml"
    path.write_text(yaml.safe_dump(_with(change), allow_unicode=True))
    return _fit_cli(path, monkeypatch)


_LEAK_CASES = [
    pytest.param(_set("model/terms/friction_yaw", {"kind": ["coulomb"]}), "model.terms.friction_yaw",
                 id="term-kind-list"),
    pytest.param(_set("model/add", [{"kind": "friction.viscous", "at": ["yaw"]}]), "model.add[0].at",
                 id="extra-term-site-list"),
    pytest.param(_set("model/terms/friction_yaw", {"kind": "coulomb", 1: 2}), "model.terms.friction_yaw",
                 id="term-option-int-key"),
    pytest.param(_set("model/terms/friction_yaw", {"kind": "coulomb", "width": "wide"}),
                 "model.terms.friction_yaw", id="friction-width-string"),
    pytest.param(_set("model/terms/cable", {"kind": "linear", "k": "stiff"}), "model.terms.cable",
                 id="cable-k-string"),
    pytest.param(_set("estimation/integrator", {"method": "cvodes", "rtol": "tight"}),
                 "estimation.integrator.rtol", id="integrator-rtol-string"),
    pytest.param(_set("estimation/integrator", {"method": "cvodes", "rtol": -1.0}),
                 "estimation.integrator.rtol", id="integrator-rtol-negative"),
    pytest.param(_set("estimation/integrator", {"method": "collocation", "degree": "high"}),
                 "estimation.integrator.degree", id="integrator-degree-string"),
    pytest.param(_set("estimation/noise_sigma/alpha_h", 1e-300), "estimation.noise_sigma.alpha_h",
                 id="noise-sigma-underflow"),
]


@pytest.mark.parametrize("change, path", _LEAK_CASES)
def test_found_leak_is_fixed(change, path, monkeypatch):
    code, err = _leak_outcome(change, monkeypatch)
    assert code == 2 and path in err, (code, err)


def test_dataset_unit_incompatible_with_the_model_signal_is_rejected(tmp_path, monkeypatch):
    root = _workspace()
    side = yaml.safe_load((root / "data" / "h.yaml").read_text())
    side["units"]["alpha_h"] = "m"  # a valid SI unit, but alpha_h is an angle
    (tmp_path / "data").mkdir()
    _write_frame(tmp_path / "data", (root / "data" / "h.csv").read_text(), yaml.safe_dump(side))
    path = tmp_path / "fit.yaml"
    cfg = _with(lambda c: c["data"].pop("columns"))
    path.write_text(yaml.safe_dump(cfg))
    code, err = _fit_cli(path, monkeypatch)
    assert code == 2 and "alpha_h" in err, (code, err)
