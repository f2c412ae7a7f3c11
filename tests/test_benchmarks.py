"""The benchmark suite: the peers' NumPy models equal the CasADi models, and a quick run writes well-formed output."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from trms_id.models.registry import build_model

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str, alias: str):
    if str(BENCH) not in sys.path:
        sys.path.insert(0, str(BENCH))  # run.py imports baselines by name, as when run as a script
    if alias in sys.modules:
        return sys.modules[alias]
    spec = importlib.util.spec_from_file_location(alias, BENCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[alias] = mod  # dataclasses look their module up while the class is created
    spec.loader.exec_module(mod)
    return mod


baselines = _load("baselines", "baselines")
run = _load("run", "trms_benchmark_run")


def _random_parameters(model, rng, spread=0.5):
    """Defaults scaled by random factors in [1 - spread, 1 + spread] (signs kept, bounds respected)."""
    vals = {}
    for p in model.parameters:
        v = p.value * rng.uniform(1 - spread, 1 + spread) if p.value != 0 else rng.uniform(0, p.typical)
        vals[p.name] = float(np.clip(v, p.lower, p.upper))
    return vals


def test_trms_numpy_rhs_equals_casadi_model_rhs():
    model = build_model("trms.newton")
    assert model.state_names == baselines.TRMS_STATES and model.input_names == baselines.TRMS_INPUTS
    xdot, _ = model.reduced_ode()  # the quasi-static currents eliminated, as the RK4 step does
    f = ca.Function("f", [model.x, model.u, model.p], [xdot])
    rng = np.random.default_rng(7)
    n = 200
    # States across both rotation directions (the thrust and friction branches) and large angles.
    X = rng.normal(size=(6, n)) * np.array([1.0, 2.0, 3.0, 2.0, 150.0, 150.0])[:, None]
    X[1, :10] = rng.normal(size=10) * 1e-3  # inside the tanh smoothing width of the friction sign
    U = rng.uniform(-5, 5, size=(2, n))
    for trial in range(3):
        pvals = model.parameters.value_dict() if trial == 0 else _random_parameters(model, rng)
        pvec = model.parameters.with_values(pvals).values
        ref = np.asarray(f(X, U, ca.repmat(ca.DM(pvec), 1, n)))
        got = baselines.trms_rhs(X, U, pvals)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
        # One column at a time (the form solve_ivp calls) gives the same numbers.
        np.testing.assert_allclose(baselines.trms_rhs(X[:, 3], U[:, 3], pvals), ref[:, 3], rtol=1e-12, atol=1e-15)


def test_trms_numpy_rhs_detects_a_changed_term():
    """The comparison above can fail: with the yaw Coriolis term switched on the models differ."""
    model = build_model("trms.newton", terms={"coriolis_yaw": True})
    xdot, _ = model.reduced_ode()
    f = ca.Function("f", [model.x, model.u, model.p], [xdot])
    x = np.array([-0.5, 0.8, 1.0, 0.6, 50.0, 40.0])
    u = np.array([1.0, 1.0])
    ref = np.asarray(f(x, u, model.parameters.values)).ravel()
    got = baselines.trms_rhs(x, u, model.parameters.value_dict())
    np.testing.assert_allclose(got[:3], ref[:3], rtol=1e-12)
    assert abs(got[3] - ref[3]) > 1e-3 * abs(ref[3])


def test_gyro_numpy_rhs_equals_casadi_model_rhs():
    T = 1e-5
    model = build_model("gyro.linear", options={"drive": "ideal", "time_scale": T})
    assert model.state_names == baselines.GYRO_STATES and model.input_names == baselines.GYRO_INPUTS
    f = ca.Function("f", [model.x, model.u, model.p], [model.ode])
    rng = np.random.default_rng(11)
    n = 100
    X = rng.normal(size=(6, n)) * np.array([1e-3, 1e-4, 1e-3, 60.0, 6.0, 60.0])[:, None]
    U = rng.normal(size=(2, n)) * 3.0
    pvals = _random_parameters(model, rng, spread=0.2)
    ref = np.asarray(f(X, U, ca.repmat(ca.DM(model.parameters.with_values(pvals).values), 1, n)))
    np.testing.assert_allclose(baselines.gyro_rhs(X, U, pvals, T), ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


def test_peers_recover_truth_on_noise_free_data():
    """Both peers, started off the truth, return it from exact data of their own discretisation."""
    spec = {"name": "t", "group": "t", "kind": "trms", "modes": [4], "duration": 3.0, "dt": 0.01,
            "description": "", "data_substeps": 1, "fit_substeps": 1}
    prob = run.build_problem(spec)
    peer = prob["peer"]
    model = prob["model"]
    # Replace the noisy outputs by an exact RK4 simulation (the CasADi peer's discretisation).
    from trms_id.simulation import simulate
    exps = []
    for e in peer.experiments:
        sim = simulate(model, e.t, e.u, prob["truth"])
        exps.append(baselines.PeerExperiment(e.t, e.u, np.column_stack([sim["alpha_v"], sim["alpha_h"]]), e.x0))
    clean = dataclasses.replace(peer, experiments=exps)
    res = baselines.casadi_peer_fit(clean)
    assert res.success
    for k in prob["free"]:
        assert res.values[k] == pytest.approx(prob["truth"][k], rel=1e-5)
    assert res.wall_time_build > 0 and res.wall_time_solve > 0 and res.iterations > 0


@pytest.mark.slow  # ~40-80 s: 18 fresh worker processes, each importing CasADi
def test_quick_benchmark_writes_well_formed_results(tmp_path):
    proc = subprocess.run([sys.executable, str(BENCH / "run.py"), "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads((tmp_path / "results.json").read_text())  # strict JSON: NaN/inf were replaced
    md = (tmp_path / "results.md").read_text()
    assert res["meta"]["quick"] is True
    groups = {c["spec"]["group"] for c in res["cases"]}
    assert groups == {"trms_1x30", "trms_5x30", "trms_1x60_1k", "trms_1x1000_1k", "gyro_0p2"}
    assert len(res["sweep"]["runs"]) >= 2
    for c in res["cases"] + res["sweep"]["runs"]:
        assert set(c["methods"]) == set(run.METHODS)
        for name, rec in c["methods"].items():
            if name != "trms_id" and c["spec"].get("peers") is False:  # the scale case runs trms-id alone
                assert rec["status"] == "skipped", (c["spec"]["name"], name)
                continue
            assert rec["status"] == "ok", (c["spec"]["name"], name, rec.get("message"))
            for key in ("wall_time_build", "wall_time_solve", "wall_time_total", "iterations", "peak_rss_mb",
                        "parameters", "errors", "success"):
                assert key in rec, (name, key)
            assert rec["wall_time_build"] >= 0 and rec["wall_time_solve"] > 0
            assert rec["wall_time_init"] >= 0
            assert rec["wall_time_total"] == pytest.approx(rec["wall_time_init"] + rec["wall_time_build"]
                                                           + rec["wall_time_solve"])
            assert rec["peak_rss_mb"] > rec["rss_after_import_mb"] * 0.99 > 10  # a real process measurement
            assert set(rec["parameters"]) == set(c["free"])
            err = rec["errors"]
            assert set(err["relative"]) == set(c["free"])
            rel = np.array(list(err["relative"].values()))
            assert math.isfinite(err["max_rel"]) and err["max_rel"] == pytest.approx(np.max(np.abs(rel)))
            assert err["rms_rel"] == pytest.approx(np.sqrt(np.mean(rel ** 2)))
        for name, r in c["ratios"].items():
            if c["spec"].get("peers") is False:
                continue
            for key in ("time_over_trms_id", "time_over_baseline", "error_over_trms_id"):
                v = r[key]
                assert v is not None and math.isfinite(v) and v > 0, (c["spec"]["name"], name, key, v)
        assert c["ratios"]["trms_id"]["time_over_trms_id"] == pytest.approx(1.0)
        if c["spec"].get("peers") is not False:  # the scale case runs no baseline to compare with
            assert c["ratios"]["scipy"]["time_over_baseline"] == pytest.approx(1.0)
        else:
            assert c["ratios"]["scipy"]["time_over_baseline"] is None
    sw = res["sweep"]["methods"]["trms_id"]
    assert sw["exponent_total"] is not None and math.isfinite(sw["exponent_total"])
    names = [t["name"] for t in res["targets"]]
    assert any("speed-up" in n for n in names) and any("exponent" in n for n in names)
    for t in res["targets"]:
        assert t["measured"] is not None, t
        assert t["pass"] is _expected_verdict(t), t  # the verdict follows from the measured value and target
    # the accuracy targets do not depend on the machine's speed: trms-id is as accurate as each peer
    accuracy = [t for t in res["targets"] if ": accuracy vs " in t["name"]]
    assert len(accuracy) == 2 and all(t["pass"] for t in accuracy), accuracy
    assert "| trms-id |" in md and "## Targets" in md


def _expected_verdict(t: dict) -> bool:
    """A benchmark target's verdict recomputed from its measured value and run.TARGETS (independent of run.py)."""
    name, v, tg = t["name"], t["measured"], run.TARGETS
    if "speed-up over" in name:
        if isinstance(v, dict):  # the two did not reach equal accuracy: no speed-up can be claimed, only a time ratio
            assert list(v) == ["time ratio (not at equal accuracy)"], v
            return False
        return v >= (tg["speedup_scipy_1x30"] if "SciPy" in name else tg["speedup_peer_1x30"])
    if "accuracy" in name:
        return v["trms_id"] <= tg["accuracy_slack"] * v["peer"]
    rules = {"total time": lambda: v < tg["time_60k"], "peak memory": lambda: v < tg["memory_60k_mb"],
             "cost exponent": lambda: v <= tg["sweep_exponent"], "build fraction": lambda: v < tg["build_fraction"],
             "gyro vs TRMS": lambda: v <= tg["gyro_vs_trms"]}
    for key, rule in rules.items():
        if key in name:
            return bool(rule())
    raise AssertionError(f"target without a known rule: {name!r}")


def test_target_verdict_check_can_fail():
    """The check above catches a wrong verdict (the mutation a `pass in (True, False)` assertion let through)."""
    ok = {"name": "1×30 s: speed-up over SciPy baseline", "target": "≥ 50×", "measured": 80.0, "pass": True}
    assert ok["pass"] is _expected_verdict(ok)
    for wrong in ({**ok, "pass": False}, {**ok, "measured": 20.0},
                  {"name": "sweep: cost exponent (total fit time vs N)", "measured": 1.5, "pass": True},
                  {"name": "1×30 s: accuracy vs SciPy baseline", "measured": {"trms_id": 0.3, "peer": 0.1},
                   "pass": True}):
        assert wrong["pass"] is not _expected_verdict(wrong), wrong


def test_power_law_fit_and_skip_prediction():
    sizes = np.array([1e3, 3e3, 1e4])
    b, c = run._power_law(sizes, 2e-3 * sizes ** 1.5)
    assert b == pytest.approx(1.5) and c == pytest.approx(2e-3)
    assert run._power_law([1e3], [1.0]) is None
    spec = {"kind": "trms", "modes": [4], "duration": 99.999, "dt": 0.001}  # 100 000 samples
    history = {"scipy": [(s, 1e-3 * s) for s in sizes]}
    assert run._predict(history, spec, "scipy") == pytest.approx(100.0, rel=1e-3)
    assert run._predict({}, spec, "scipy") is None
    assert run._predict({"scipy": [(1e3, 2.0)]}, spec, "scipy") == pytest.approx(200.0, rel=1e-3)  # linear


hard = _load("hard", "trms_hard_benchmark")


def test_hard_benchmark_box_and_starts_are_seeded_and_inside_the_bounds():
    model = build_model("trms.newton")
    free = hard.SYNTHETIC["trms2"]["free"]
    a = hard.draw_starts(model, free, 20, seed=11)
    assert a == hard.draw_starts(model, free, 20, seed=11) and a != hard.draw_starts(model, free, 20, seed=12)
    defaults = model.parameters.value_dict()
    for start in a:
        for name, v in start.items():
            p = model.parameters[name]
            assert p.lower <= v <= p.upper
            kind, lo, hi = hard.box(p, defaults[name])
            assert lo <= v <= hi
            if kind == "log":  # within a decade of the default, never 0
                assert defaults[name] / 10 <= v <= defaults[name] * 10
    # k_cable may change sign ([-1, 1] bounds): drawn on both sides of 0
    assert min(s["k_cable"] for s in a) < 0 < max(s["k_cable"] for s in a)


def test_hard_benchmark_scores_by_one_cost_and_flags_drift():
    recs = {"trms_id": {"records": [{"kind": "start", "start": 0, "cost": 10.0, "time": 1.0},
                                    {"kind": "start", "start": 1, "cost": 10.0 + 1e-4, "time": 2.0},
                                    {"kind": "well_started", "start": -1, "cost": 10.0, "time": 0.5}]},
            "casadi_peer": {"records": [{"kind": "start", "start": 0, "cost": 10.0 * (1 + 5e-7), "time": 3.0},
                                        {"kind": "start", "start": 1, "cost": None, "time": 9.0}]}}
    s = hard.summarise("p", {"kind": "synthetic"}, recs)
    assert s["best_cost"] == 10.0
    t, peer = s["methods"]["trms_id"], s["methods"]["casadi_peer"]
    assert (t["n_success"], t["n_starts"]) == (1, 2)  # 1e-5 relative above the best is not a success
    assert (peer["n_success"], peer["n_starts"]) == (1, 2)  # within 1e-6 is
    assert peer["time_over_trms_id_at_equal_accuracy"] == pytest.approx(3.0)
    assert t["time_over_well_started"] == pytest.approx(2.0) and t["target_rate_pass"] is False
    ref = {"problems": [{"problem": "p", "best_cost": 10.0,
                         "methods": {"trms_id": {"n_success": 1, "n_starts": 2},
                                     "casadi_peer": {"n_success": 1, "n_starts": 2}}}]}
    assert hard.compare_with_reference({"problems": [s]}, ref) == []
    ref["problems"][0]["methods"]["trms_id"]["n_success"] = 2
    ref["problems"][0]["best_cost"] = 10.001
    drift = hard.compare_with_reference({"problems": [s]}, ref)
    assert len(drift) == 2 and any("best cost" in d for d in drift) and any("1/2 successes" in d for d in drift)


@pytest.mark.slow  # ~20-60 s: three fresh worker processes on a 151-sample problem
def test_hard_quick_subset_matches_the_committed_reference(tmp_path):
    proc = subprocess.run([sys.executable, str(BENCH / "hard.py"), "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads((tmp_path / "hard.json").read_text())
    assert res["casiopeia"]["runs"] is False and "casadi==3.1.0" in res["casiopeia"]["reason"]
    reference = json.loads(hard.QUICK_REFERENCE.read_text())
    assert hard.compare_with_reference(res, reference) == []
    for p in res["problems"]:
        for m, e in p["methods"].items():
            assert e["n_starts"] == hard.QUICK_STARTS, (p["problem"], m)
