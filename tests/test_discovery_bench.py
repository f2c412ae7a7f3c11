"""Discovery benchmarks (benchmarks/discovery/): independent simulators, sizing, noise, statistics, harness, results.

The independent simulators are checked against the trms_id models where their structures coincide (agreement
between two implementations of the same physics); the harness's binomial intervals against SciPy's exact
interval; the runner's cache and failure handling on a stub suite; the committed results against the code that
summarises them and against today's thresholds (a result produced with other thresholds is stale).
"""

from __future__ import annotations

import json
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from benchmarks.discovery import generic, harness, mismatch, run as bench_run, simulators as S
from benchmarks.discovery.common import size_to_strength, stream
from benchmarks.discovery.harness import Case
from trms_id.integrators import IntegratorOptions
from trms_id.models.registry import build_model
from trms_id.simulation import simulate

HERE = Path(__file__).resolve().parent.parent / "benchmarks" / "discovery"


# --- independent simulators against the trms_id models ------------------------------------------------------

def _trms_newton(rig: S.TwoRotorRig, stribeck: bool):
    terms = {"gyroscopic": None, "coupling_main_yaw": None, "coupling_tail_pitch": None,
             "friction_pitch": {"kind": "viscous"},
             "friction_yaw": {"kind": "stribeck", "width": rig.eps_h} if stribeck else {"kind": "viscous"}}
    m = build_model("trms.newton", terms=terms, add=[{"kind": "cable.cubic", "at": "cable"}])
    p = {"J_mr": rig.main.J, "B_mr": rig.main.B, "k_tv": rig.main.k_L, "k_fvp": rig.main.k_p, "k_fvn": rig.main.k_n,
         "J_tr": rig.tail.J, "B_tr": rig.tail.B, "k_th": rig.tail.k_L, "k_fhp": rig.tail.k_p, "k_fhn": rig.tail.k_n,
         "b_v": rig.b_v, "b_h": rig.b_h, "k_cable": rig.k_c, "k3_cable": rig.k3}
    if stribeck:
        p.update(fc_h=rig.fc_h, fs_h=rig.fs_ratio * rig.fc_h, omega_s_h=rig.omega_s)
    return m, p


@pytest.mark.parametrize("with_effects", [False, True], ids=["plain", "stribeck+cubic"])
def test_two_rotor_rig_agrees_with_trms_newton_where_the_structures_coincide(with_effects):
    """No interface nonlinearity, no inflow thrust term: the NumPy rig and trms.newton (DC chain, quadratic
    thrust) are the same physics; with yaw Stribeck friction and a cubic cable on both sides too."""
    rig = mismatch.draw_rig(3)
    rig = S.TwoRotorRig(S.Rotor(rig.main.J, rig.main.B, rig.main.k_L, k_p=rig.main.k_p, k_n=rig.main.k_n),
                        S.Rotor(rig.tail.J, rig.tail.B, rig.tail.k_L, k_p=rig.tail.k_p, k_n=rig.tail.k_n),
                        b_v=rig.b_v, b_h=rig.b_h, k_c=rig.k_c)
    if with_effects:
        rig = S.with_values(rig, fc_h=4e-4, fs_ratio=1.4, omega_s=0.05, eps_h=0.01, k3=0.05)
    t = np.arange(0.0, 8.0 + 1e-9, 0.02)
    rng = np.random.default_rng(1)
    U = np.column_stack([S.random_steps(t, rng, 3.0, 5.5, (0.5, 1.0)), S.random_steps(t, rng, -3.0, 3.0, (1.0, 2.0))])
    y = rig.simulate(t, U)
    m, p = _trms_newton(rig, with_effects)
    sim = simulate(m, t, U, p, {"alpha_v": rig.rest_angle()}, IntegratorOptions(method="rk4", substeps=20))
    ref = np.column_stack([sim["alpha_v"], sim["alpha_h"]])
    assert np.ptp(y[:, 0]) > 0.05 and np.ptp(y[:, 1]) > 0.01  # both axes move
    assert np.max(np.abs(y - ref)) < 2e-6, np.max(np.abs(y - ref), axis=0)


def test_two_rotor_mismatch_terms_change_the_response():
    """The structure details that differ from trms.newton (interface compression, inflow thrust) act."""
    rig = mismatch.draw_rig(0)
    t = np.arange(0.0, 4.0 + 1e-9, 0.02)
    U = np.column_stack([S.sine(t, 1.0, 0.3, 4.0), S.sine(t, 2.0, 0.3)])
    base = S.with_values(rig, main=S.with_values(rig.main, c3=0.0, k_lin=0.0),
                         tail=S.with_values(rig.tail, c3=0.0, k_lin=0.0)).simulate(t, U)
    assert rig.main.c3 > 0 and rig.main.k_lin > 0
    assert np.max(np.abs(rig.simulate(t, U) - base)) > 1e-3


def test_rate_gyro_agrees_with_gyro_nonlinear_at_constant_rate():
    """Ideal drive, no harmonic, constant platform rate: the small-angle truth and gyro.nonlinear coincide (the
    nonlinear model's extra cross-axis terms are ~1e-8 of the sense stiffness here)."""
    g = S.RateGyro(omega_x=1.003, omega_z=1.0, Q_x=40.0, ratio=2.1, Z0=1e-3, kappa=3e-6, omega_0=mismatch.OMEGA_0)
    tau = np.arange(0, 30 * 2 * np.pi + 1e-9, 2 * np.pi / 20)
    y = g.simulate(tau, lambda x: 8.0 + 0.0 * x, lambda x: 0.0 * x)
    m = build_model("gyro.nonlinear", options=mismatch.GYRO_NOMINAL_OPTIONS,
                    add=[{"kind": "gyro_coupling.stiffness_z", "at": "sense_x"}])
    w0 = mismatch.OMEGA_0
    z = 0 * tau
    U = np.column_stack([z, z + 8.0, z, z, z, z])
    p = {"omega_xn": 1.003 * w0, "omega_zn": w0, "Q_x": 40.0, "J_zz": 2.1 * m.parameters["J_xx"].value,
         "kappa_xz": 3e-6}
    ref = simulate(m, tau, U, p, {}, IntegratorOptions(method="rk4", substeps=16))["theta_x"]
    assert np.max(np.abs(y)) > 5e-6  # the sense axis responds (≈ 50 σ of the benchmark)
    assert np.max(np.abs(y - ref)) < 2e-3 * np.max(np.abs(y))


def test_carriage_agrees_with_the_sled_user_model():
    c = S.Carriage(m=2.3, c=3.1, k=47.0, g_u=1.8)
    t = np.arange(0.0, 5.0 + 1e-9, 0.02)
    u = S.random_steps(t, np.random.default_rng(2), -4.0, 4.0, (0.3, 1.0))
    m = generic.SLED_SPEC.build()
    ref = simulate(m, t, u[:, None], {"mass": 2.3, "damp": 3.1, "stiff": 47.0, "gain": 1.8}, {},
                   IntegratorOptions(method="rk4", substeps=10))["pos_m"]
    y = c.simulate(t, u)
    assert np.ptp(y) > 0.1
    assert np.max(np.abs(y - ref)) < 1e-7


def test_two_tanks_agree_with_the_vessels_user_model():
    v = S.TwoTanks(area=0.014, a1=4.6e-5, a2=5.3e-5, g_p=2.9e-5, h0=(0.15, 0.12))
    t = np.arange(0.0, 300.0 + 1e-9, 1.0)
    u = S.random_steps(t, np.random.default_rng(3), 2.0, 5.0, (40.0, 80.0))
    r2g = math.sqrt(2 * S.G)
    m = generic.VESSELS_SPEC.build()
    ref = simulate(m, t, u[:, None], {"q_gain": 2.9e-5 / 0.014, "c_up": 4.6e-5 * r2g / 0.014,
                                      "c_low": 5.3e-5 * r2g / 0.014}, {"upper": 0.15, "lower": 0.12},
                   IntegratorOptions(method="rk4", substeps=4))["level"]
    y = v.simulate(t, u)
    assert np.ptp(y) > 0.05
    # the user model's regularised root differs from √h by < 0.25 % above 1 cm
    assert np.max(np.abs(y - ref)) < 1e-3 * np.max(y)


def test_held_inputs_and_an_exact_transport_delay():
    """dx/dt = u with a unit step held from t = 1 s and delayed by 33 ms: x = max(0, t − 1.033) exactly."""
    t = np.arange(0.0, 2.0 + 1e-9, 0.1)
    u = (t >= 1.0 - 1e-12).astype(float)[:, None]
    x = S.integrate_held(lambda _t, x, uu: np.array([uu[0]]), np.zeros(1), t, u, {0: 0.033})[:, 0]
    np.testing.assert_allclose(x, np.maximum(0.0, t - 1.033), atol=1e-9)
    edges, vals = S.held_segments(t, u, {0: 0.033})
    assert 1.033 in np.round(edges, 12) and vals[np.searchsorted(edges, 1.0) - 1, 0] == 0.0


def test_noise_kinds_have_their_declared_structure():
    n, sigma = 200_000, 2.0
    rng = np.random.default_rng(0)
    white = S.add_noise(np.zeros(n), sigma, "white", rng)
    assert abs(np.std(white) / sigma - 1) < 0.01
    col = S.add_noise(np.zeros(n), sigma, "coloured", np.random.default_rng(1))
    assert abs(np.var(col) / (1.25 * sigma ** 2) - 1) < 0.15  # 0.25σ² white + σ² AR(1)
    lag = 200  # the AR(1) part keeps 0.995^200 = 37 % of its variance at lag 200, the white part none
    r = np.mean(col[:-lag] * col[lag:]) / np.var(col)
    assert 0.2 < r < 0.4
    walk = S.add_noise(np.zeros(5000), sigma, "drift", np.random.default_rng(2))
    assert abs(np.sqrt(np.mean(walk ** 2)) / (math.sqrt(2) * sigma) - 1) < 0.15  # σ white + a walk of RMS σ
    assert np.mean(walk[:-20] * walk[20:]) / np.mean(walk ** 2) > 0.4  # wanders: ≈ 0.5 (white alone: 0 ± 0.02)
    with pytest.raises(ValueError, match="unknown noise kind 'pink'"):
        S.add_noise(np.zeros(3), 1.0, "pink", rng)


def test_size_to_strength_brackets_and_reports_the_realised_strength():
    theta, s = size_to_strength(lambda th: 5.0 * th ** 2, 1e-3, 10.0)
    assert abs(s / 10.0 - 1) < 0.02 and abs(theta - math.sqrt(2.0)) < 0.03
    # a strength that saturates below the target: the closest point is returned, and it says so
    theta, s = size_to_strength(lambda th: 3.0 * th / (1 + th), 0.1, 10.0, max_iter=12)
    assert s < 3.0


def test_seeded_streams_are_independent_per_purpose():
    a1 = stream(4, "rig").random(3)
    assert np.array_equal(a1, stream(4, "rig").random(3))
    assert not np.array_equal(a1, stream(4, "noise").random(3))
    assert not np.array_equal(a1, stream(5, "rig").random(3))


@pytest.mark.parametrize("family,effect", [("2dof", "cubic_cable"), ("gyro", "quadrature")])
def test_mismatch_case_is_sized_and_paired_with_its_null(family, effect):
    build = mismatch.two_rotor_case if family == "2dof" else mismatch.gyro_case
    spec, P, splits, est, truth = build(Case("mismatch", family, effect, 3.0, 1))
    assert abs(truth["strength_realised"] / 3.0 - 1) < 0.02 and truth["theta"] > 0
    _, _, null_splits, _, null_truth = build(Case("mismatch", family, None, 0.0, 1, "white"))
    assert null_truth["theta"] == 0.0
    for a, b in zip(splits["validation"], null_splits["validation"]):  # same rig and inputs, other effect
        np.testing.assert_array_equal(a.u, b.u)
    assert set(splits) == {"train", "validation"} and len(splits["train"]) == 2
    assert all(p.vary for p in P if p.name in (mismatch.TWO_DOF_FREE if family == "2dof" else mismatch.GYRO_FREE))


def test_every_suite_plans_at_least_20_seeds_and_60_nulls():
    for mod in (mismatch, generic):
        cs = mod.cases(seeds=20)
        effects = {(c.family, c.effect, c.strength) for c in cs if not c.is_null}
        for key in effects:
            assert sum((c.family, c.effect, c.strength) == key for c in cs) == 20, key
        assert sum(c.is_null for c in cs) >= 60
        assert {c.noise for c in cs if c.is_null} == {"white", "coloured", "drift"}
        assert {c.strength for c in cs if not c.is_null} == {3.0, 10.0}
        quick = mod.cases(quick=True)
        assert set(c.key for c in quick) <= set(c.key for c in cs)


# --- statistics and summaries --------------------------------------------------------------------------------

@pytest.mark.parametrize("k,n", [(0, 60), (3, 60), (18, 20), (20, 20), (7, 13)])
def test_clopper_pearson_matches_scipy_exact_interval(k, n):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    lo, hi = harness.clopper_pearson(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-9) and hi == pytest.approx(ci.high, abs=1e-9)
    one = stats.binomtest(k, n, alternative="less").proportion_ci(confidence_level=0.95, method="exact")
    assert harness.upper_bound(k, n) == pytest.approx(one.high, abs=1e-9)


def test_zero_false_alarms_in_60_nulls_reaches_the_5_percent_bound():
    assert harness.upper_bound(0, 60) == pytest.approx(1 - 0.05 ** (1 / 60))
    assert harness.upper_bound(0, 60) < 0.05 < harness.upper_bound(0, 58)


def _rec(family, effect, strength, verdict, found=(), ambiguous=(), top1=None, correct_names=(), noise="white"):
    case = Case("x", family, effect, strength, 0, noise)
    res = types.SimpleNamespace(
        verdict=verdict, found=tuple(found), ambiguous=tuple(ambiguous), top_candidate=top1,
        first_ranking=tuple(types.SimpleNamespace(effect=types.SimpleNamespace(name=n)) for n in ([top1] if top1 else [])),
        sigma={"y": 1.0}, wall_time=2.0, nominal_fit_time=1.0, speed_ratio=2.0, peak_memory_mb={}, at_bounds=(),
        steps=(), rule_failures=(), accepted=(),
        final_result=types.SimpleNamespace(success=True), nominal_result=types.SimpleNamespace(success=True,
                                                                                                 status="ok"),
        before=None, after=None)
    rec = harness.outcome_fields(res, case, correct_names)
    return {**case.to_dict(), "name": case.key, **rec, "wall_time": 2.0}


def test_summary_counts_ambiguous_nulls_as_false_alarms_and_spurious_effects_as_false_discoveries():
    recs = [_rec("f", "e", 10.0, "found", ["A"], top1="A", correct_names=["A"]),
            _rec("f", "e", 10.0, "found", ["A", "B"], top1="A", correct_names=["A"]),  # B is spurious
            _rec("f", "e", 10.0, "unexplained", top1="C", correct_names=["A"]),
            _rec("f", None, 0.0, "ambiguous", ambiguous=["A", "B"], noise="coloured"),
            _rec("f", None, 0.0, "unexplained", noise="drift"),
            _rec("f", None, 0.0, "nothing_missing"),
            _rec("f", None, 0.0, "nominal_failed")]
    s = harness.summarise(recs)
    assert s["pooled"]["s=10"]["top1"]["k"] == 2 and s["pooled"]["s=10"]["correct"]["k"] == 2
    fa = s["nulls"]["false_alarm"]
    assert (fa["k"], fa["n"]) == (1, 4)
    assert s["nulls"]["by_noise"]["coloured"]["false_alarm"]["k"] == 1
    assert s["fdr"]["false"] == 2 and s["fdr"]["named"] == 4  # B, and the ambiguous null
    assert s["targets"]["top1_at_s10"]["pass"] is False
    assert s["targets"]["false_alarm_upper95"]["pass"] is False
    nulls = [r for r in recs if r["effect"] is None]
    assert [r["correct"] for r in nulls] == [False, True, True, False]  # nominal_failed is not a correct null
    md = harness.summary_markdown("t", s, recs, {"command": "cmd", "thresholds": {"alpha": 0.01}})
    assert "1/4" in md and "cmd" in md


# --- runner: cache, resume, failures ----------------------------------------------------------------------------

@pytest.fixture
def stub_suite(tmp_path, monkeypatch):
    """A suite module whose ``run`` fails for effect 'boom' and counts its calls in a file."""
    mod = types.ModuleType("stub_discovery_suite")
    calls = tmp_path / "calls.txt"

    def run(case):
        with calls.open("a") as f:
            f.write(case.key + "\n")
        if case.effect == "boom":
            raise RuntimeError("simulated failure")
        return {"verdict": "found", "found": [case.effect], "ambiguous": [], "top1": case.effect,
                "top1_correct": True, "correct": True, "false_alarm": False, "false_named": [], "named": 1}

    mod.run = run
    monkeypatch.setitem(sys.modules, "stub_discovery_suite", mod)
    return mod, calls


def test_runner_caches_each_case_and_records_failures_instead_of_stopping(tmp_path, stub_suite):
    _, calls = stub_suite
    cases = [Case("stub", "f", "a", 10.0, 0), Case("stub", "f", "boom", 10.0, 0), Case("stub", "f", "b", 3.0, 1)]
    th = {"alpha": 0.01}
    recs = harness.run_cases("stub_discovery_suite", cases, tmp_path / "cache", thresholds=th, fingerprint="v1",
                             workers=1)
    assert [r["verdict"] for r in recs] == ["found", "error", "found"]
    assert "simulated failure" in recs[1]["error"] and not recs[1]["correct"]
    assert len(calls.read_text().split()) == 3
    again = harness.run_cases("stub_discovery_suite", cases, tmp_path / "cache", thresholds=th, fingerprint="v1",
                              workers=1)
    assert [r["name"] for r in again] == [r["name"] for r in recs]
    assert len(calls.read_text().split()) == 3  # resumed from the cache: nothing ran again
    harness.run_cases("stub_discovery_suite", cases, tmp_path / "cache", thresholds={"alpha": 0.05},
                      fingerprint="v1", workers=1)
    assert len(calls.read_text().split()) == 6  # other thresholds: nothing reused
    harness.run_cases("stub_discovery_suite", cases[:1], tmp_path / "cache", thresholds={"alpha": 0.05},
                      fingerprint="v2", workers=1)
    assert len(calls.read_text().split()) == 7  # other code: nothing reused


def test_code_fingerprint_follows_outcome_code_only(tmp_path):
    (tmp_path / "trms_id").mkdir()
    (tmp_path / "benchmarks" / "discovery").mkdir(parents=True)
    (tmp_path / "trms_id" / "a.py").write_text("x = 1\n")
    (tmp_path / "benchmarks" / "discovery" / "harness.py").write_text("layout = 1\n")
    f1 = harness.code_fingerprint(tmp_path)
    (tmp_path / "benchmarks" / "discovery" / "harness.py").write_text("layout = 2\n")
    assert harness.code_fingerprint(tmp_path) == f1  # presentation code does not invalidate results
    (tmp_path / "trms_id" / "a.py").write_text("x = 2\n")
    assert harness.code_fingerprint(tmp_path) != f1


def test_quick_comparison_reports_drift(tmp_path):
    committed = tmp_path / "results_x.json"
    committed.write_text(json.dumps({"records": [{"name": "c1", "verdict": "found", "found": ["A"], "ambiguous": [],
                                                  "top1": "A"}]}))
    same = {"records": [{"name": "c1", "verdict": "found", "found": ["A"], "ambiguous": [], "top1": "A"}]}
    assert bench_run.compare_with_committed(same, committed) == []
    moved = {"records": [{"name": "c1", "verdict": "unexplained", "found": [], "ambiguous": [], "top1": "A"},
                         {"name": "c2", "verdict": "found", "found": ["A"], "ambiguous": [], "top1": "A"}]}
    diffs = bench_run.compare_with_committed(moved, committed)
    assert any("c1: verdict" in d for d in diffs) and any("c2: not in" in d for d in diffs)


def test_the_quick_commands_compare_with_the_committed_result_files():
    """`run.py --quick` and `regenerate.py --quick` compared with the result *stem* (no .json) and reported "no
    committed results to compare with" for every suite, so both always exited 1."""
    for suite in bench_run.SUITES:
        path = bench_run.committed_results(suite)
        assert path.suffix == ".json" and path.is_file(), path
        doc = json.loads(path.read_text())
        assert bench_run.compare_with_committed(doc, path) == []  # the committed records agree with themselves


# --- committed results -----------------------------------------------------------------------------------------

COMMITTED = sorted(HERE.glob("results_*.json"))


@pytest.mark.parametrize("path", COMMITTED, ids=[p.stem for p in COMMITTED])
def test_committed_results_match_their_summary_and_todays_thresholds(path):
    doc = json.loads(path.read_text())
    suite = doc["header"]["suite"]
    mod = __import__(f"benchmarks.discovery.{suite}", fromlist=["thresholds"])
    # a sensitivity run (run.py --set) differs from today's defaults in exactly the options it set
    expected = {**mod.thresholds(), **doc["header"].get("overrides", {})}
    assert doc["header"]["thresholds"] == expected, (
        f"{path.name} was produced with other thresholds than today's: regenerate with `{doc['header']['command']}`")
    assert path.stem == "_".join([f"results_{suite}"] + sorted(doc["header"].get("overrides", {})))
    assert json.loads(json.dumps(harness.summarise(doc["records"]), default=str)) == doc["summary"]
    assert {r["fingerprint"] for r in doc["records"]} == {doc["header"]["fingerprint"]}
    assert doc["header"]["command"] in path.with_suffix(".md").read_text()
    planned = {c.key for c in mod.cases(seeds=doc["header"]["seeds"], quick=doc["header"]["quick"])}
    names = {r["name"] for r in doc["records"]}
    assert names == planned if doc["header"]["complete"] else names < planned
    assert doc["header"]["cases_done"] == len(names) and doc["header"]["cases_planned"] == len(planned)
    if not doc["header"]["complete"]:
        assert "INCOMPLETE" in path.with_suffix(".md").read_text()


def test_the_mismatch_and_generic_results_are_committed():
    names = {p.stem for p in COMMITTED}
    assert {"results_mismatch", "results_generic"} <= names, "run python benchmarks/discovery/run.py --suite all"


def test_overview_is_the_rendering_of_the_committed_results():
    docs = [json.loads(p.read_text()) for p in (HERE / f"results_{s}.json" for s in bench_run.SUITES) if p.is_file()]
    if not docs:
        pytest.skip("no committed suite results yet (test_the_mismatch_and_generic_results_are_committed fails)")
    base = [json.loads(p.read_text()) for p in (HERE / "baseline_main" / f"results_{s}.json" for s in bench_run.SUITES)
            if p.is_file()]
    assert (HERE / "results.md").read_text() == harness.overview_markdown(docs, base), (
        "results.md is stale: python benchmarks/discovery/regenerate.py writes it")


@pytest.mark.slow
def test_quick_generic_subset_reproduces_the_committed_cases(tmp_path):
    """The drift check of the benchmarks (CI): the quick subset of the generic suite (three user-model cases,
    ~1 min on an idle machine) gives the verdict, named effects and top-1 candidate committed for those cases."""
    committed = bench_run.committed_results("generic")
    if not committed.is_file():
        pytest.fail("benchmarks/discovery/results_generic.json is not committed")
    doc = bench_run.run_suite("generic", quick=True, workers=1, cache=tmp_path / "cache", out=tmp_path,
                              verbose=False)
    assert doc["header"]["complete"] and len(doc["records"]) == len(generic.cases(quick=True))
    diffs = bench_run.compare_with_committed(doc, committed)
    assert not diffs, "committed benchmark results no longer match the code (regenerate them):\n" + "\n".join(diffs)


def test_an_unreachable_strength_is_capped_and_recorded_not_chased():
    """Seed 3 puts the weir crest just under the record's peak level: clipping there cannot change the level by
    10 σ. Sizing stops at the weir that already clips (θ capped) instead of growing θ until the truth turns
    stiff (it ran for hours), and the case records the strength it realised."""
    spec, P, splits, est, info = generic.vessels_case(Case("generic", "vessels", "overflow", 10.0, 3))
    assert 2.0 < info["strength_realised"] < 5.0
    assert info["theta"] <= 100.0 * info["area"] / generic.DT_VESSELS * (1 + 1e-12)


def test_run_cases_replaces_its_worker_pool_and_finishes_every_case(tmp_path, monkeypatch):
    """More cases than the workers' quota (two workers, one case each per pool): every case finishes, each batch
    in a fresh pool. ProcessPoolExecutor's max_tasks_per_child hung such a run once every worker had used its
    quota."""
    (tmp_path / "toy_suite.py").write_text(
        "import os\n\ndef run(case):\n    return {'verdict': 'nothing_missing', 'pid': os.getpid()}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(harness, "TASKS_PER_WORKER", 1)
    cases = [Case("toy", "fam", None, 0.0, seed) for seed in range(5)]
    recs = harness.run_cases("toy_suite", cases, tmp_path / "cache", thresholds={}, fingerprint="f", workers=2)
    assert [r["seed"] for r in recs] == list(range(5))
    assert all(r["verdict"] == "nothing_missing" for r in recs)
    # batches of workers × quota = 2 cases, each in a fresh pool: no process serves two batches
    batches = [{r["pid"] for r in recs[i:i + 2]} for i in range(0, 5, 2)]
    assert all(not (a & b) for i, a in enumerate(batches) for b in batches[i + 1:])


def test_benchmark_workers_end_when_their_parent_is_killed(tmp_path):
    """A regeneration killed by a signal that skips its cleanup leaves no worker behind running cases."""
    import os
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import os, sys, time\n"
        f"sys.path.insert(0, {str(harness.ROOT)!r})\n"
        "import multiprocessing\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from benchmarks.discovery import harness\n"
        "if __name__ == '__main__':\n"
        "    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'),\n"
        "                               initializer=harness._worker_init)\n"
        "    print(pool.submit(os.getpid).result(), flush=True)\n"
        "    pool.submit(time.sleep, 60)\n"
        "    time.sleep(0.5)\n"
        "    os._exit(0)  # like SIGKILL: no executor shutdown\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    worker = int(out.stdout.split()[0])

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        with open(f"/proc/{pid}/stat") as f:  # a zombie waiting for init to reap it is gone too
            return f.read().split(")")[-1].split()[0] != "Z"

    deadline = time.monotonic() + 15
    while alive(worker) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not alive(worker), f"worker {worker} outlived its killed parent"


def test_a_sensitivity_run_sets_options_for_every_worker_and_says_so(monkeypatch):
    """``run.py --set OPTION=VALUE``: the option reaches the loop's options through the environment (worker
    processes inherit it), the recorded thresholds and the regeneration command carry it, the result files
    get its name; an unknown option, a non-JSON value or a value the options refuse stop with exit 2."""
    from benchmarks.discovery import common

    monkeypatch.setenv(common.OVERRIDES_ENV, json.dumps({"stationarity_veto": True}))
    assert common.loop_options().stationarity_veto is True
    assert harness.default_thresholds()["stationarity_veto"] is True
    assert bench_run.result_paths("generic", False).name == "results_generic_stationarity_veto"
    assert "--set stationarity_veto=true" in bench_run._command("generic", 20, False)
    monkeypatch.delenv(common.OVERRIDES_ENV)
    assert common.loop_options().stationarity_veto is False
    assert bench_run.result_paths("generic", False).name == "results_generic"
    for bad in ("nope=1", "stationarity_veto=yes", "stationarity_veto=2"):
        with pytest.raises(SystemExit) as exc:
            bench_run.main(["--suite", "generic", "--set", bad])
        assert exc.value.code == 2, bad
