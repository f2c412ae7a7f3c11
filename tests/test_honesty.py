"""A fit says plainly when it did not work: trivial predictors, identifiability that never lies, start tally,
degenerate data, held-out divergence (issue 12 item 3, issue 15 items 12 and 16)."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from trms_id.cli import main
from trms_id.data import Dataset, write_dataset
from trms_id.data.synthetic import make_synthetic
from trms_id.estimation import EstimationOptions
from trms_id.estimation.diagnostics import (
    FitDiagnostics, OutputBaseline, baseline_findings, diverged, identifiability_findings, identifiability_lines,
    noise_variance, starts_at_best)
from trms_id.estimation.result import ParameterEstimate, StartRecord
from trms_id.estimation.uncertainty import Entry, analyse
from trms_id.models.registry import build_model, load_system_file
from trms_id.pipeline import evaluate, held_out_findings, load_data, model_from_config, run_fit
from trms_id.config import load_config
from trms_id.reporting.fit_report import _identifiability_text, fit_report_markdown, split_mse

ROOT = Path(__file__).resolve().parents[1]
MODELS = Path(__file__).resolve().parent / "models"
TANKS = MODELS / "two_tanks.py"
EMPS_FILE = ROOT / "configs" / "models" / "emps.py"
TANK_TRUTH = {"k1": 0.005, "k2": 0.05, "k3": 0.05, "k4": 0.05}
EMPS_TRUTH = {"M": 95.0, "Fv": 200.0, "Fc": 20.0, "offset": -3.0}
NEVER = "All free parameters are locally identifiable"


# --- data and configs ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tank_model():
    return build_model(load_system_file(TANKS))


@pytest.fixture(scope="module")
def tank_data(tmp_path_factory, tank_model):
    """20 min of a square-wave pump (±3 V about 5 V, period 200 s) from declared truth, lower level ± 5 mm noise."""
    folder = tmp_path_factory.mktemp("tanks")
    ds = make_synthetic(tank_model, inputs={"u": {"type": "square", "frequency": 0.005, "amplitude": 3.0,
                                                   "offset": 5.0}},
                        true_params=TANK_TRUTH, x0={"h1": 0.25, "h2": 0.25}, noise={"h2": {"sigma": 0.005}},
                        seed=1, duration=1200.0, dt=1.0, name="tanks")
    return write_dataset(ds, folder), ds


def _tank_config(tmp_path, data, **changes):
    cfg = {"name": "tanks", "model": {"file": str(TANKS)}, "parameters": {},
           "data": {"train": [str(data)]},
           "estimation": {"initial_states": {"default": "estimate"}, "uncertainty": "gauss_newton"},
           "report": {"folder": str(tmp_path / "run"), "plots": False}}
    for key, value in changes.items():
        cfg[key] = {**cfg.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / "tanks.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


@pytest.fixture(scope="module")
def emps_model():
    return build_model(load_system_file(EMPS_FILE))


@pytest.fixture(scope="module")
def emps_data(tmp_path_factory, emps_model):
    folder = tmp_path_factory.mktemp("emps")
    paths = []
    for k, (amp, freq) in enumerate([(1.0, 0.5), (0.7, 1.1), (1.2, 0.8)]):
        ds = make_synthetic(emps_model, inputs={"u": {"type": "sine", "amplitude": amp, "frequency": freq}},
                            true_params=EMPS_TRUTH, duration=4.0, dt=0.01, noise={"q": {"sigma": 1e-4}}, seed=k,
                            name=f"emps_{k}")
        paths.append(write_dataset(ds, folder))
    return paths


def _emps_config(tmp_path, train, validation=(), **changes):
    cfg = {"name": "emps_h", "model": {"file": str(EMPS_FILE)},
           "parameters": {"M": {"value": 60.0}, "Fv": {"value": 100.0}, "Fc": {"value": 5.0}, "offset": {"value": 0.0}},
           "data": {"train": [str(p) for p in train], "validation": [str(p) for p in validation]},
           "estimation": {"shooting_interval": 10, "noise_sigma": {"q": 1e-4}, "uncertainty": "gauss_newton"},
           "report": {"folder": str(tmp_path / "run"), "plots": False}}
    for key, value in changes.items():
        cfg[key] = {**cfg.get(key, {}), **value} if isinstance(value, dict) else value
    path = tmp_path / "emps.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _variant(ds: Dataset, folder: Path, name: str, **signals) -> Path:
    """A copy of ``ds`` with some signals replaced (a user's wrong column, a wrong unit)."""
    new = dataclasses.replace(ds, name=name, signals={**ds.signals, **signals})
    return write_dataset(new, folder)


def _run(tmp_path):
    run = tmp_path / "run"
    status = json.loads((run / "status.json").read_text())
    result = json.loads((run / "result.json").read_text())
    return status, result, (run / "report.md").read_text()


# --- the reported two-tank case -----------------------------------------------------------------------

def test_two_tank_user_model_from_its_default_start_is_never_called_converged(tmp_path, tank_data, capsys):
    """Four free coefficients and a free unmeasured level: exact scaling symmetry h1 → c·h1. From the model's
    default start the solver reports Solve_Succeeded at a point that is no better than the training mean (the
    issue's case); whatever point it reaches, the verdict names what is wrong and is never 'converged'."""
    path, ds = tank_data
    cfg = _tank_config(tmp_path, path)
    code = main(["fit", str(cfg), "--quiet"])
    out = capsys.readouterr().out
    status, result, report = _run(tmp_path)
    assert code == 1 and status["status"] in ("unreliable", "failed")
    assert NEVER not in report
    base = result["judgement"]["baselines"][0]
    # the baseline is the variance of the measured level, computed here independently
    assert base["mse_constant"] == pytest.approx(float(np.var(ds["h2"])), rel=1e-9)
    assert base["mse_fit"] == pytest.approx(result["mse"]["train"]["h2"], rel=1e-9)
    if status["status"] == "failed":
        assert "solver" in report.lower()
        return
    assert "UNRELIABLE" in out and "UNRELIABLE" in report
    if base["explained"] < 0.1:  # the reported case: training MSE ≈ variance of the output
        assert result["solver"]["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        assert any("no better than a constant" in p for p in status["problems"])
        assert "no better than a constant" in out
    else:  # a good fit along the symmetry: the undetermined combination is named
        assert any("δk1/k1 + 0.5·δk2/k2 − 0.5·δk3/k3" in p for p in status["problems"])


def test_two_tank_scaling_symmetry_is_named_including_the_initial_level(tank_model, tank_data):
    """From the truth the fit succeeds; the symmetry (1, ½, −½) in log k1, k2, k3 with h1(0) ∝ c is named."""
    from trms_id.estimation import EstimationProblem, Experiment, UncertaintyOptions

    _, ds = tank_data
    exp = Experiment(name="tanks", t=ds.t, u=ds.columns(("u",)), y=ds.columns(("h2",)), outputs=("h2",),
                     x0={"h1": 0.25, "h2": float(ds["h2"][0])}, x0_free=("h1", "h2"))
    res = EstimationProblem(tank_model, exp, tank_model.parameters.with_values(TANK_TRUTH),
                            EstimationOptions(uncertainty=UncertaintyOptions(method="gauss_newton"))).solve()
    assert res.success
    assert res.fit_status == "unreliable"
    assert res.identifiability.rank == 5 and len(res.identifiability.names) == 6
    (conf,) = res.identifiability.confounded
    w = conf.parameters
    assert set(w) == {"k1", "k2", "k3", "tanks.x0[h1]"}
    assert w["k1"] == pytest.approx(1.0, abs=0.02) and w["k2"] == pytest.approx(0.5, abs=0.02)
    assert w["k3"] == pytest.approx(-0.5, abs=0.02) and w["tanks.x0[h1]"] == pytest.approx(1.0, abs=0.02)
    assert "δk1/k1 + 0.5·δk2/k2 − 0.5·δk3/k3 + δtanks.x0[h1]/(" in conf.sentence
    assert "is not determined by the data" in conf.sentence
    text = res.summary()
    assert "UNRELIABLE" in text and NEVER not in text
    # the non-identifiable parameters get no interval; k4 (outside the symmetry) keeps one
    assert {e.name for e in res.estimates if e.stderr is None} == {"k1", "k2", "k3"}


def test_trivial_predictor_is_flagged_when_the_input_column_is_wrong(tmp_path, tank_data, capsys):
    """The pump column replaced by its mean (a wrong column): no parameter value can follow the level, the fit
    ends no better than the training mean and must say so (k1 fixed, so the scaling symmetry is gone)."""
    _, ds = tank_data
    flat = _variant(ds, tmp_path, "tanks_flat_pump", u=np.full(ds.n, float(np.mean(ds["u"]))))
    cfg = _tank_config(tmp_path, flat, parameters={"k1": {"value": 0.005, "vary": False},
                                                   "k2": {"value": 0.05}, "k3": {"value": 0.05},
                                                   "k4": {"value": 0.05}})
    assert main(["fit", str(cfg), "--quiet"]) == 1
    out = capsys.readouterr().out
    status, result, report = _run(tmp_path)
    assert status["status"] == "unreliable", status
    assert any(p.startswith("output h2: the fit is no better than a constant") for p in status["problems"])
    assert "the solver reported success" in status["message"]
    assert "UNRELIABLE: output h2: the fit is no better than a constant" in out
    assert "## Why this fit must not be trusted" in report
    assert result["judgement"]["baselines"][0]["explained"] < 0.1


# --- multistart tally ---------------------------------------------------------------------------------

def test_multistart_tally_in_console_status_and_report(tmp_path, emps_data, capsys):
    cfg = _emps_config(tmp_path, emps_data[:2], estimation={"multistart": 4})
    assert main(["fit", str(cfg), "--quiet"]) == 0
    out = capsys.readouterr().out
    status, result, report = _run(tmp_path)
    costs = [s["cost"] for s in result["multistart"]]
    best = min(c for c in costs if c is not None)
    expected = sum(c is not None and c <= best * (1 + 1e-6) for c in costs)
    assert status["n_starts"] == 4 and status["starts_at_best"] == expected
    assert result["multistart_at_best"] == {"starts_at_best": expected, "starts": 4}
    tally = f"{expected} of 4 starts reached the best cost"
    assert tally in out and tally in report


def test_starts_at_best_counts_within_relative_tolerance():
    rec = lambda c: StartRecord(0, {}, c, True, "Solve_Succeeded", 1, 0.0)  # noqa: E731
    assert starts_at_best([rec(1.0), rec(1.0 + 5e-7), rec(1.0 + 2e-6), rec(math.nan), rec(5.0)]) == 2
    assert starts_at_best([rec(math.nan)]) == 0
    assert FitDiagnostics(True, starts_at_best=3, n_starts=8).tally().startswith("3 of 8 starts reached")


# --- a failed fit never says "all identifiable" ---------------------------------------------------------

def test_failed_fit_report_never_says_identifiable(tmp_path, emps_data, capsys):
    cfg = _emps_config(tmp_path, emps_data[:2], estimation={"max_iter": 1})
    assert main(["fit", str(cfg), "--quiet"]) == 1
    out = capsys.readouterr().out
    status, result, report = _run(tmp_path)
    assert status["status"] == "failed" and "FAILED" in out
    assert NEVER not in report
    assert "The solver did not converge" in report


def test_non_finite_sensitivities_are_not_assessed_and_never_identifiable():
    """#15 item 12: an Invalid_Number_Detected fit reported 'rank 0 of 11 … all identifiable'."""
    entries = [Entry(f"p{i}", 1.0, 1.0, True) for i in range(3)]
    F = np.full((3, 3), np.nan)
    unc = analyse(F, math.nan, 100, entries)
    assert not unc.report.assessed and not unc.report.identifiable
    assert unc.report.to_dict()["rank"] is None
    for success in (False, True):
        text = _identifiability_text(unc.report, [], success)
        assert NEVER not in text and "not assessed" in text
    findings = identifiability_findings([], unc.report, success=True)
    assert findings[0].kind == "not_assessed" and findings[0].severity == "unreliable"
    # and a genuine full-rank, successful case does say it
    ok = analyse(np.eye(3), 97.0, 100, entries)
    assert identifiability_lines(ok.report, [], True) == [f"{NEVER} from these data."]
    assert NEVER not in " ".join(identifiability_lines(ok.report, [], False))


def _estimate(name, value, lower, upper, se, at_bound=False):
    sym = (value - 1.96 * se, value + 1.96 * se)
    crosses = tuple(s for s, hit in (("lower", sym[0] < lower), ("upper", sym[1] > upper)) if hit)
    return ParameterEstimate(name, value, value, "m", lower, upper, se, (max(sym[0], lower), min(sym[1], upper)),
                             at_bound, sym, crosses)


def test_identifiability_summary_names_bounds_and_crossing_intervals():
    entries = [Entry("k2", 0.99, 0.05, True), Entry("k4", 2.5e-4, 0.05, True)]
    rep = analyse(np.diag([4.0, 9.0]), 10.0, 100, entries).report
    k2 = _estimate("k2", 0.99, 1e-4, 1.0, 0.02)  # interval [0.951, 1.029] crosses the upper bound
    k4 = _estimate("k4", 1.0001e-4, 1e-4, 1.0, 1e-3, at_bound=True)
    lines = identifiability_lines(rep, [k2, k4], True)
    text = " ".join(lines)
    assert NEVER not in text
    assert "the 95 % interval of k2, [0.9508, 1.0292] m, crosses its upper bound (1)" in text
    assert "reported clipped to [0.9508, 1]" in text
    assert "k4 = 0.00010001 m is at its lower bound" in text


def test_three_way_null_direction_with_an_initial_state_is_named_as_a_combination():
    """A Fisher matrix with the exact null direction δa/a + 0.5·δb/b − 0.5·δc/c + δx0/x0."""
    rng = np.random.default_rng(0)
    vals = {"a": 2.0, "b": 0.5, "c": 3.0}
    x0 = 0.8
    entries = [Entry(n, v, v, True) for n, v in vals.items()] + [Entry("run.x0[h]", x0, 0.4, False, "m")]
    # null direction in scaled coordinates: d(log p)·p/scale = 1·(p/scale) for relative entries,
    # δx0/scale for the state: relative weights (1, 0.5, -0.5) and δx0 = x0·1
    null = np.array([1.0 * 2.0 / 2.0, 0.5 * 0.5 / 0.5, -0.5 * 3.0 / 3.0, x0 / 0.4])
    J = rng.normal(size=(200, 4))
    J -= np.outer(J @ null, null) / (null @ null)
    unc = analyse(J.T @ J, 190.0, 200, entries)
    (conf,) = unc.report.confounded
    assert conf.sentence.startswith("a, b, c and run.x0[h] are confounded: the combination "
                                    "δa/a + 0.5·δb/b − 0.5·δc/c + δrun.x0[h]/(0.8 m) is not determined")


def test_an_offset_confounded_with_a_large_initial_state_names_both():
    """y = x0 + offset with a small offset and a state of large scale: in natural coordinates the state's
    weight is 0.002, below the listing threshold. It must still be named, and the offset must not be said
    to "not influence the outputs" (its column is not zero)."""
    rng = np.random.default_rng(1)
    n = 300
    entries = [Entry("offset", 0.002, 0.002, True, "rad"), Entry("run.x0[q]", 0.0, 1.0, False, "rad"),
               Entry("a", 1.5, 1.5, True)]
    J = np.column_stack([0.002 * np.ones(n), np.ones(n), rng.normal(size=n)])  # scaled-coordinate columns
    unc = analyse(J.T @ J, 290.0, n, entries)
    (conf,) = unc.report.confounded
    assert set(conf.parameters) == {"offset", "run.x0[q]"}
    assert conf.sentence.startswith("offset and run.x0[q] are confounded")
    assert "does not influence" not in conf.sentence
    assert conf.parameters["run.x0[q]"] == pytest.approx(-0.002, rel=1e-6)


# --- degenerate data (#15 item 16) ----------------------------------------------------------------------

def test_two_row_and_constant_output_datasets_are_refused_naming_the_dataset(tmp_path, emps_data, emps_model,
                                                                             capsys):
    ds = make_synthetic(emps_model, inputs={"u": {"type": "sine", "amplitude": 1.0, "frequency": 0.5}},
                        true_params=EMPS_TRUTH, duration=0.01, dt=0.01, name="emps_two_rows")
    assert ds.n == 2
    two = write_dataset(ds, tmp_path)
    cfg = _emps_config(tmp_path, [two])
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "data.train: datasets emps_two_rows (2 samples) give 2 residuals for 6 unknowns (4 free parameters + 2 estimated initial states)" in err
    assert "Traceback" not in err
    full = make_synthetic(emps_model, inputs={"u": {"type": "sine", "amplitude": 1.0, "frequency": 0.5}},
                          true_params=EMPS_TRUTH, duration=2.0, dt=0.01, name="emps_base")
    const = _variant(full, tmp_path, "emps_constant_q", q=np.full(full.n, 0.0123))
    cfg = _emps_config(tmp_path, [const])
    assert main(["fit", str(cfg), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("data.train[0] (emps_constant_q: 0.0123 over 201 samples): output 'q' is exactly constant in every "
            "training record") in err
    assert not (tmp_path / "run").exists() or not (tmp_path / "run" / "result.json").exists()
    # constant in one record of two (an axis held still in one run, or a sensor dead there): fitted, with a warning
    cfg = _emps_config(tmp_path, [emps_data[0], const])
    main(["fit", str(cfg), "--quiet"])
    status = json.loads((tmp_path / "run" / "status.json").read_text())
    assert any("output q is exactly constant in data.train[1] (emps_constant_q" in w for w in status["warnings"])


def test_fifteen_row_dataset_is_unreliable_with_the_undetermined_direction_named(tmp_path, emps_model, capsys):
    """15 samples of one slow sine: the velocity keeps its sign, so Coulomb friction and offset act alike."""
    ds = make_synthetic(emps_model, inputs={"u": {"type": "sine", "amplitude": 1.0, "frequency": 0.5}},
                        true_params=EMPS_TRUTH, duration=0.14, dt=0.01, noise={"q": {"sigma": 1e-4}}, seed=0,
                        name="emps_15_rows", x0={"q": 0.0, "v": 0.05})
    assert ds.n == 15
    cfg = _emps_config(tmp_path, [write_dataset(ds, tmp_path)])
    code = main(["fit", str(cfg), "--quiet"])
    status, result, report = _run(tmp_path)
    assert code == 1 and status["status"] in ("unreliable", "failed"), status
    assert NEVER not in report
    if status["status"] == "unreliable":
        named = [p for p in status["problems"] if "confounded" in p or "not identifiable" in p
                 or "does not influence" in p]
        assert named, status["problems"]


# --- held-out honesty -----------------------------------------------------------------------------------

def test_held_out_divergence_is_flagged_and_split_mse_given_without_it(tmp_path, emps_data, emps_model, capsys):
    """A held-out record whose input column is 1000× too large (a unit error): its free run leaves the measured
    range by far; the report flags it, and the validation MSE is shown with and without it."""
    from trms_id.data import read_dataset

    good = read_dataset(emps_data[2])
    bad = _variant(good, tmp_path, "emps_volts_as_mV", u=good["u"] * 1000.0)
    cfg = _emps_config(tmp_path, emps_data[:2], validation=[emps_data[2], bad])
    assert main(["fit", str(cfg), "--quiet"]) == 0  # held-out trouble is a warning: the fit itself is fine
    out = capsys.readouterr().out
    status, result, report = _run(tmp_path)
    assert status["status"] == "converged"
    assert any("validation record emps_volts_as_mV: the free run diverges" in w for w in status["warnings"])
    assert result["diverged"] == {"validation": ["emps_volts_as_mV"]}
    assert result["held_out"]["emps_volts_as_mV"]["diverged"] is True
    assert result["held_out"]["emps_2"]["diverged"] is False
    with_bad = result["mse"]["validation"]["q"]
    without = result["mse_without_diverged"]["validation"]["q"]
    assert without == pytest.approx(result["evaluation"]["validation"]["emps_2"]["q"]["mse"])
    assert with_bad > 1e3 * without
    assert "DIVERGED" in report and "validation (without diverged)" in report
    assert "validation (without diverged)" in out


def test_held_out_fallback_note_reaches_the_report(tmp_path, emps_data):
    cfg_path = _emps_config(tmp_path, emps_data[:2], validation=[emps_data[2]])
    outcome = run_fit(cfg_path)
    cfg = load_config(cfg_path)
    model = model_from_config(cfg.model)
    loaded = load_data(cfg, model)
    # an initial-state fit that cannot converge (no iterations allowed) falls back to the first sample
    ev = evaluate(model, outcome.result.parameters, loaded, outcome.result, None, EstimationOptions(max_iter=0))
    rec = ev["validation"]["emps_2"]
    assert rec["x0_source"] == "data"
    assert rec["note"].startswith("held-out initial-state fit failed (Maximum_Iterations_Exceeded)")
    notes = held_out_findings(ev)
    assert [f.kind for f in notes] == ["held_out_fallback"]
    labels = {o.name: o.name for o in model.outputs}
    md = fit_report_markdown(cfg, model, outcome.result, [], {"validation": split_mse(ev, "validation")}, labels, ev,
                             outcome.diagnostics.with_findings(notes))
    assert "validation record emps_2: held-out initial-state fit failed" in md


def test_held_out_per_experiment_parameters_are_reported(tmp_path, emps_data):
    cfg = _emps_config(tmp_path, emps_data[:2], validation=[emps_data[2]],
                       parameters={"M": {"value": 60.0}, "Fv": {"value": 100.0}, "Fc": {"value": 5.0},
                                   "offset": {"value": 0.0, "per_experiment": True}})
    assert main(["fit", str(cfg), "--quiet"]) == 0
    status, result, report = _run(tmp_path)
    held = result["held_out"]["emps_2"]["parameters"]["offset"]
    assert held["value"] == pytest.approx(EMPS_TRUTH["offset"], abs=0.5)
    assert held["stderr"] is not None and held["stderr"] > 0
    assert "Per-experiment parameters fitted on the held-out records" in report
    assert "| emps_2 | offset |" in report


# --- the pieces -----------------------------------------------------------------------------------------

def test_baseline_findings_no_signal_and_worse_than_start():
    noise_only = OutputBaseline("z", 500, 1.0, 1.0, 1.0, 0.95, None)
    (f,) = baseline_findings([noise_only], 10.0, 10.0)
    assert f.kind == "no_signal" and f.severity == "warning"
    good = OutputBaseline("y", 500, 0.01, 1.0, 0.5, 0.01, 1.0)
    (g,) = baseline_findings([good], 12.0, 10.0)
    assert g.kind == "worse_than_start" and g.severity == "unreliable"
    assert baseline_findings([good], 10.0, 10.0) == []


def test_noise_variance_and_divergence_helpers():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 10, 5000)
    y = np.sin(t) + rng.normal(scale=0.01, size=t.size)
    assert noise_variance(y) == pytest.approx(1e-4, rel=0.1)
    assert not diverged(y, y + 0.5)
    assert diverged(y, y * 100.0)
    assert diverged(y, np.where(t > 5, np.nan, y))
    assert diverged(y, None)


@pytest.mark.parametrize("time_constant, flagged", [(0.1 / 2.7, True), (1.0, False)])
def test_a_fit_that_follows_the_integrators_discretisation_is_flagged(time_constant, flagged):
    """A first-order lag fitted to records of its own RK4 run at one step per sample, with λ·h = −2.7 (RK4 is
    stable there but follows the ODE badly): the fit "succeeds" at the truth, yet halving the step changes
    the free run far beyond the noise — the fit is the integrator's, not the model's (a two-mass drive's
    nominal reached such a point, stop 26). At λ·h = −0.1 the same check stays silent."""
    from trms_id.estimation import Experiment, estimate
    from trms_id.integrators import IntegratorOptions

    model = build_model(load_system_file(Path(__file__).resolve().parent / "models" / "first_order.py"))
    coarse = IntegratorOptions(method="rk4", substeps=1)
    truth = {"K": 2.0, "T": time_constant, "b": 0.0}
    ds = make_synthetic(model, inputs={"u": [{"type": "square", "amplitude": 1.0, "frequency": 0.5}]},
                        true_params=truth, duration=6.0, dt=0.1, integrator=coarse,
                        noise={"y": {"sigma": 0.002}}, seed=4, name="lag")
    params = model.parameters.with_values(truth)
    for p in ("T", "b"):
        params = params.updated(p, vary=False)
    exp = Experiment("lag", ds.t, ds.columns(["u"]), ds.columns(["y"]), ("y",), {"x": 0.0}, ())
    res = estimate(model, [exp], params.with_values({"K": 1.5}),
                   EstimationOptions(integrator=coarse, noise_sigma={"y": 0.002}))
    assert res.success and res.parameters["K"].value == pytest.approx(2.0, rel=1e-2)
    kinds = [f.kind for f in res.diagnostics.findings]
    assert ("step_dependent" in kinds) is flagged, res.diagnostics.findings
    if flagged:
        msg = next(f.message for f in res.diagnostics.findings if f.kind == "step_dependent")
        assert "1 → 2 substeps" in msg and "raise estimation.integrator.substeps" in msg
        # a fit whose diagnostics nobody reads (held-out initial states, bootstrap refits) is not judged
        from trms_id.estimation import EstimationProblem

        quiet = EstimationProblem(model, [exp], params.with_values({"K": 1.5}),
                                  EstimationOptions(integrator=coarse, noise_sigma={"y": 0.002}),
                                  judge_step=False).solve()
        assert quiet.parameters["K"].value == res.parameters["K"].value
        assert "step_dependent" not in [f.kind for f in quiet.diagnostics.findings]


def test_a_fit_that_cannot_start_because_the_step_is_far_beyond_rk4s_limit_says_so(tmp_path, capsys):
    """A record logged in ms and read as s (1 s samples become 1000 s) against a 200 s cooling time constant:
    RK4 diverges at the first step and IPOPT stops with invalid numbers after 0 iterations. The failed fit says
    why — the start's fastest mode against the RK4 step, the time unit to check, the substeps that would
    integrate it — in its result, status and terminal line."""
    from trms_id.estimation import EstimationProblem, Experiment
    from trms_id.integrators import IntegratorOptions

    model = build_model(load_system_file(Path(__file__).parent / "models" / "heated_block.py"))
    ds = make_synthetic(model, inputs={"duty": {"type": "step", "amplitude": 0.6, "start": 10.0}},
                        duration=600.0, dt=2.0, seed=0, noise={"temp": {"sigma": 0.05}}, name="block")
    exp = Experiment("block_ms_as_s", ds.t * 1000.0, ds.columns(("duty",)), ds.columns(("temp",)), ("temp",),
                     {"T": float(ds["temp"][0])}, "none")
    opts = EstimationOptions(integrator=IntegratorOptions(method="rk4", substeps=1))
    P = model.parameters.updated("tau", vary=False)  # the cooling time constant known (a datasheet value)
    res = EstimationProblem(model, exp, P, opts).solve()
    assert not res.success
    assert "time constant of 200 s against the RK4 step 2e+03 s" in res.start_note
    assert "time unit of the data (sample time 2000 s)" in res.start_note and "substeps to at least 5" in res.start_note
    assert res.start_note in res.message
    ok = EstimationProblem(model, Experiment("block", ds.t, ds.columns(("duty",)), ds.columns(("temp",)),
                                             ("temp",), {"T": float(ds["temp"][0])}, "none"),
                           P, opts).solve()
    assert ok.success and ok.start_note == ""
