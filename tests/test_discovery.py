"""Discovery loop, reduced CI version of the undeclared-effect benchmark (issue 5).

On the 1-DOF horizontal TRMS (yaw, σ = 1 mrad, 50 Hz, 15 s records, 2 train / 1 validation / 1 test), the
2-DOF TRMS (T3, T4; 10 s records) and the MEMS gyro (G1–G3; 40 drive periods): every injected effect at
s = 10 is ranked first (output-space score test) and accepted, with test error within 25 % of the oracle
refit of the true structure (per output); G2 is ``ambiguous {G2, RB}`` with the separating experiment named;
no negative control accepts an effect. Plus the re-test of earlier additions (discovery.md §1.8), the score
test's AD sensitivities against finite differences and the decoy / ambiguity selection rules. The full
benchmarks (s = 3 and 10, several seeds) are benchmarks/discovery/ (suite selfgen).

How much of the 25 % oracle margin is slack (the margin was chosen after seeing results): over the full
benchmarks (3 seeds × s ∈ {3, 10}, experiments/results/bench_discovery{,_2dof,_gyro}.md), the ratio of the
test score (Σ MSE/σ²) after discovery to the oracle refit, over the cases where the injected effect was found:
s = 10, 27 cases: min 0.934, median 1.000, 90 % quantile 1.040, max 1.144 (T5h seed 2: the thrust-lag model of
a transport delay); s = 3, 19 cases: min 0.988, median 1.000, 90 % quantile 1.016, max 1.042. Ratios below 1 are
oracle refits that ended in a slightly worse optimum. So 1.25 leaves ~0.1 above the worst case measured; a
margin of 1.10 would fail the T5h seed-2 case; the CI cases (seed 0) lie at 0.94–1.05 (per output, 2-DOF: ≤ 1.022).
"""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from benchmarks.discovery.selfgen import (CONTROLS, EFFECTS, GYRO_TRUTH, NOMINAL, TWO_DOF_TRUTH, discovery_options,
                                          estimation_options, gyro_case, make_scenario, run_case, size_effect, two_dof_case)


@pytest.mark.slow
@pytest.mark.parametrize("effect", EFFECTS)
def test_injected_effect_found_top1_and_close_to_oracle(effect):
    rec = run_case(make_scenario(effect, 10.0, seed=0))
    assert rec["top1"] == effect, rec
    assert rec["verdict"] == "found" and rec["found"][0] == effect, rec
    assert rec["test_mse_after"] <= 1.25 * rec["test_mse_oracle"], rec
    if effect == "T2":  # exact structure in the library (no shape grid): the coefficient itself is recovered
        assert rec["param_rel_error"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("control", CONTROLS)
def test_negative_control_accepts_nothing(control):
    """No control names an effect. White noise and a perturbed declared parameter leave white residuals
    (nothing_missing); quantised and AR(1) noise leave residual structure that no library effect passes
    (unexplained) — either way nothing is found and nothing is ambiguous (a false alarm, discovery.md §5)."""
    rec = run_case(make_scenario(None, seed=0, control=control))
    assert rec["found"] == [] and rec["ambiguous"] == [], rec
    expected = ("nothing_missing", "unexplained") if control in ("quantisation", "ar1") else ("nothing_missing",)
    assert rec["verdict"] in expected, rec


@pytest.mark.slow
@pytest.mark.parametrize("effect", list(TWO_DOF_TRUTH))
def test_two_dof_effect_found_top1_and_close_to_oracle(effect):
    """2-DOF TRMS: T3 (gyroscopic torque on pitch) and T4 (main-rotor spin-up reaction on yaw, library T4i)."""
    rec = two_dof_case(effect, 10.0, seed=0)
    assert rec["top1_correct"] and rec["rank_true"] == 1, rec["ranking"]
    assert rec["verdict"] == "found" and rec["correct"], rec
    for o, ratio in rec["after_oracle_ratio_per_output"].items():
        assert ratio <= 1.25, (o, rec)
    assert rec["achieved_fraction"] > 0.9, rec


@pytest.mark.slow
@pytest.mark.parametrize("effect", [e for e in GYRO_TRUTH if e != "G2"])
def test_gyro_effect_found_top1_and_close_to_oracle(effect):
    """MEMS gyro: G1 (quadrature stiffness coupling) and G3 (Euler term Ω̇·θ_z, only on the changing-rate record)."""
    rec = gyro_case(effect, 10.0, seed=0)
    assert rec["top1"] == effect and rec["rank_true"] == 1, rec["ranking"]
    assert rec["verdict"] == "found" and rec["found"][:1] == [effect], rec
    assert rec["test_mse_after"]["theta_x"] <= 1.25 * rec["test_mse_oracle_per_output"]["theta_x"], rec
    assert rec["param_rel_error"] < 0.05, rec  # exact structure in the library: the coefficient is recovered


@pytest.mark.slow
def test_gyro_zero_rate_output_is_ambiguous_with_a_rate_bias(tmp_path):
    """G2 (damping coupling ν_xz drive → sense) is reported ``ambiguous {G2, RB}`` with the flip experiment named.

    No scenario with the models we have separates them, so none is asserted ``found``: the sense equation
    is θ̈_x = … − (J_zz/J_xx)·θ̇_z·Ω_y − ν_xz·θ̇_z, and a platform-rate offset b turns Ω_y into Ω_y + b, which
    adds −(J_zz/J_xx)·b·θ̇_z — the same column θ̇_z with a constant coefficient, for *any* rate profile Ω_y(t)
    (constant, sine or steps) and any drive amplitude. Only a record in which the offset changes sign relative
    to the sensor (sensor flipped on the rate table) tells them apart, and neither gyro.nonlinear nor the RB
    term (γ·θ̇_z, one γ for all records) has a mounting sign to express it.
    """
    from trms_id.reporting.discovery_report import write_discovery

    rec, res = gyro_case("G2", 10.0, seed=0, oracle=False, return_result=True)
    assert rec["top1"] in ("G2", "RB"), rec["ranking"]
    assert rec["verdict"] == "ambiguous" and set(rec["ambiguous"]) == {"G2", "RB"} and rec["found"] == [], rec
    assert "flipped" in rec["separating"], rec["separating"]
    write_discovery(tmp_path, res, plots=False)
    on_disk = json.loads((tmp_path / "discovery.json").read_text())
    assert on_disk["verdict"] == "ambiguous" and "flipped" in on_disk["separating_experiment"]
    report = (tmp_path / "report.md").read_text()
    assert "**ambiguous** between" in report and "flipped" in report


@pytest.mark.slow
def test_earlier_addition_made_redundant_by_a_later_one_is_dropped(tmp_path):
    """§1.8: a yaw stopper (limit 0.25 rad) seeded as an earlier discovery absorbs part of a cubic cable torque
    (its k is far from 0 in the seeded nominal fit); once T2 is accepted, the model without the stopper is as
    good — the LR test and the validation rule fail — so it is dropped and recorded."""
    from trms_id.discovery import discover
    from trms_id.reporting.discovery_report import write_discovery

    sc = make_scenario("T2", 10.0, seed=0)
    opt = discovery_options()
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt,
                   initial_additions=[("T7h", {"limit": 0.25})])
    k0 = {e.name: e for e in res.nominal_result.estimates}["k_stop_h"]
    assert k0.interval95[0] > 0, k0  # the seeded stopper was significant before T2 was found
    assert res.verdict == "found" and res.found == ("T2",) and res.initial == ("T7h",)
    assert [d.name for d in res.dropped] == ["T7h"]
    d = res.dropped[0]
    assert d.iteration == 0 and not d.kept and (d.lr_p_adjusted >= opt.alpha or d.val_drop < opt.min_improvement)
    assert [a["kind"] for a in res.final_spec.add] == ["cable.cubic"]
    assert "k_stop_h" not in res.final_model.parameters.names
    write_discovery(tmp_path, res, plots=False)
    on_disk = json.loads((tmp_path / "discovery.json").read_text())
    assert [(x["name"], x["iteration"]) for x in on_disk["dropped"]] == [("T7h", 0)]
    assert on_disk["accepted"][0]["shape"] == dict(res.accepted[0].candidate.shape)  # what --previous RUN reads
    t2 = next(c for c in on_disk["candidates"] if c["name"] == "T2")
    k3 = {e["name"]: e["value"] for e in res.accepted[0].effect_estimates()}
    assert t2["refit_values"] == pytest.approx(k3) and k3  # the refit's estimate beside the scored grid point
    assert f"→ {next(iter(k3))} = " in (tmp_path / "report.md").read_text()
    assert {"lr_stat", "lr_p", "lr_p_adjusted", "val_drop"} <= set(on_disk["dropped"][0])
    assert "**dropped**" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_an_earlier_addition_the_data_do_not_support_is_dropped_when_nothing_is_accepted():
    """§1.8 when the run accepts nothing: Coulomb friction seeded as an earlier discovery (--previous) on data
    without it was never re-tested (re-tests ran only after an acceptance), so it stayed in the final model with
    its F_c fitted to the bound; it is re-tested once at the end and dropped."""
    from trms_id.discovery import discover

    sc = make_scenario(None, seed=0)
    opt = discovery_options()
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt,
                   initial_additions=[("T1h", {"width": 0.01})])
    assert res.found == () and res.initial == ("T1h",)
    assert [d.name for d in res.dropped] == ["T1h"] and not res.dropped[0].kept
    assert "fc_h" in res.nominal_result.parameters.names and "fc_h" not in res.final_model.parameters.names
    assert res.final_spec.add == () and [r.name for r in res.iterations[-1].retests] == ["T1h"]


@pytest.mark.slow
def test_two_real_effects_are_both_kept():
    """Truth with Coulomb friction and a cubic cable; Coulomb seeded as an earlier discovery, T2 found by the
    loop: the re-test of Coulomb against the model with T2 passes, nothing is dropped."""
    from trms_id.discovery import discover

    entry = {"kind": "friction.coulomb", "at": "yaw", "viscous": False, "fc": size_effect("T1h", 10.0), "width": 0.01}
    sc = make_scenario("T2", 10.0, seed=0, extra_truth=(entry,))
    opt = discovery_options()
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt,
                   initial_additions=[("T1h", {"width": 0.01})])
    assert res.found == ("T2",) and res.dropped == ()
    assert sorted(a["kind"] for a in res.final_spec.add) == ["cable.cubic", "friction.coulomb"]
    (rt,) = res.iterations[0].retests
    assert rt.name == "T1h" and rt.kept and rt.lr_p_adjusted < opt.alpha and rt.val_drop >= opt.min_improvement


def test_score_sensitivities_match_finite_differences():
    from trms_id.analysis.score import output_sensitivities
    from trms_id.estimation import free_run

    sc = make_scenario("T1h", 10.0, seed=0)
    m = NOMINAL.with_added({"kind": "friction.coulomb", "at": "yaw", "viscous": False, "fc": 0.0}).build()
    free = [p.name for p in sc.parameters if p.vary]
    new = [p.name for p in m.parameters if p.name not in sc.parameters.names]
    e = sc.splits["train"][0]
    pv = m.parameters.values.copy()
    integ = estimation_options().integrator
    sens = output_sensitivities(m, pv, free, new, [e], [dict(e.x0)], [("alpha_h",)], {"alpha_h": 1e-3}, integ)
    assert sens.J0.shape == (e.n, 1 + len(free)) and sens.Jc.shape == (e.n, 1)
    y0 = free_run(m, e, pv, dict(e.x0), integ)["alpha_h"]
    assert np.allclose(sens.r, (e.y[:, 0] - y0) / 1e-3)
    for j, name in enumerate(free + new):
        i = m.parameters.index(name)
        h = 1e-6 * max(abs(pv[i]), 1e-3)
        p2 = pv.copy()
        p2[i] += h
        fd = (free_run(m, e, p2, dict(e.x0), integ)["alpha_h"] - y0) / h / 1e-3
        col = sens.J0[:, 1 + j] if j < len(free) else sens.Jc[:, 0]
        assert np.linalg.norm(col - fd) < 1e-3 * np.linalg.norm(fd), name
    # the ranking's fast path: candidate columns alone (k sensitivity columns), nominal J₀ computed once
    from trms_id.analysis.score import candidate_columns

    Jc = candidate_columns(m, pv, new, [e], [dict(e.x0)], {"alpha_h": 1e-3}, integ)
    assert np.allclose(Jc, sens.Jc, rtol=1e-9, atol=1e-12 * np.abs(sens.Jc).max())
    nominal = NOMINAL.build()
    s0 = output_sensitivities(nominal, sc.parameters.values, free, (), [e], [dict(e.x0)], [("alpha_h",)],
                              {"alpha_h": 1e-3}, integ)
    assert np.allclose(s0.J0, sens.J0, rtol=1e-9, atol=1e-12 * np.abs(sens.J0).max())


def _refit(name, val_after, decoy=False, partners=(), confusable=()):
    eff = SimpleNamespace(name=name, title=f"effect {name}", decoy=decoy,
                          partners={p: f"separate {name}/{p}" for p in partners},
                          separating_experiment=lambda other, n=name: f"separate {n}/{other}")
    cand = SimpleNamespace(effect=eff, confusable=tuple((c, 0.95) for c in confusable))
    return SimpleNamespace(candidate=cand, val_after=val_after, accepted=True, val_drop=0.5, lr_p_adjusted=1e-6)


def test_selection_prefers_physics_over_decoys_and_reports_ties():
    from trms_id.discovery import DiscoveryOptions, select

    opt = DiscoveryOptions()
    # decoy slightly better than a physical effect: the physical effect is chosen, no rule failed
    sel = select([_refit("D2h", 1.00, decoy=True), _refit("T2", 1.10)], opt)
    assert sel.chosen.candidate.effect.name == "T2" and sel.ambiguous == () and sel.rule_failures == ()
    # decoy far better than the passing physical effect: nothing is chosen, the decoy is a rule failure and the
    # physical effect is refused with it (discovery.md §5: "a decoy that passes is a failure of the rules")
    sel = select([_refit("D2h", 1.00, decoy=True), _refit("T2", 2.0)], opt)
    assert sel.chosen is None and sel.ambiguous == ()
    assert len(sel.rule_failures) == 2 and "D2h" in sel.rule_failures[0] and "T2" in sel.rule_failures[1]
    # only a decoy passes: refused and reported, never the answer
    sel = select([_refit("D1h", 1.0, decoy=True)], opt)
    assert sel.chosen is None and len(sel.rule_failures) == 1 and "failure of the rules" in sel.rule_failures[0]
    # confusable physical effects within the margin: ambiguous with the separating experiment named
    chosen, amb, sep = select([_refit("G2", 1.00, confusable=("RB",)), _refit("RB", 1.02)], opt)
    assert chosen is None and amb == ("G2", "RB") and "separate G2/RB" in sep
    # confusable but clearly different on validation: the better one is chosen
    chosen, amb, _ = select([_refit("G2", 1.00, confusable=("RB",)), _refit("RB", 1.5)], opt)
    assert chosen.candidate.effect.name == "G2" and amb == ()
    # not confusable, close: the better one is chosen
    chosen, amb, _ = select([_refit("T1h", 1.00), _refit("T7h", 1.01)], opt)
    assert chosen.candidate.effect.name == "T1h"


def test_discovery_report_writes_schema(tmp_path):
    from benchmarks.discovery.selfgen import discovery_options
    from trms_id.discovery import discover
    from trms_id.reporting.discovery_report import write_discovery

    sc = make_scenario("T6h", 10.0, seed=1)
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), discovery_options())
    d = write_discovery(tmp_path, res, plots=True)
    on_disk = json.loads((tmp_path / "discovery.json").read_text())
    for key in ("verdict", "before", "after", "candidates", "accepted", "nominal_parameters", "residual_tests"):
        assert key in on_disk
    assert set(on_disk["before"]) == {"train", "validation", "test"}
    assert d["verdict"] == res.verdict
    assert on_disk["candidates"][0]["score"] is not None
    assert (tmp_path / "report.md").read_text().startswith("# Discovery")
    assert (tmp_path / "figures" / "residual_force.png").is_file()


def test_mechanical_dofs_of_a_time_scaled_model():
    """dθ/dτ = T·θ̇ (model option time_scale) still makes θ̇ the rate state of the measured angle θ."""
    from trms_id.analysis.force import mechanical_dofs
    from trms_id.models.registry import build_model

    m = build_model("gyro.linear", options={"time_scale": 1.6e-5, "drive": "ideal"})
    dofs = mechanical_dofs(m, ("theta_x",))
    assert dofs == [("theta_x", m.state_names.index("theta_x"), m.state_names.index("dtheta_x"))]
    m1 = build_model("gyro.linear", options={"drive": "ideal"})
    assert mechanical_dofs(m1, ("theta_x",)) == dofs
    # the rate state itself is not an angle with a rate state
    assert mechanical_dofs(m1, ()) == []


def test_heldout_difference_test_separates_real_from_chance_differences():
    from trms_id.discovery import heldout_difference_p

    rng = np.random.default_rng(3)
    n = 750
    y = rng.standard_normal((n, 1))

    def refit(err):
        rec = {"y": y, "y_sim": y - err[:, None], "outputs": ("a",)}
        return SimpleNamespace(evaluation=SimpleNamespace(records={"validation": {"v0": rec}}))

    white_a, white_b = rng.standard_normal(n), rng.standard_normal(n)
    assert heldout_difference_p(refit(white_a), refit(white_b), {"a": 1.0}) > 0.01  # same quality
    assert heldout_difference_p(refit(white_a), refit(2.0 * white_b), {"a": 1.0}) < 1e-6  # 4× the error
    # slow errors that favour one model in the first half and the other in the second: no significant difference
    drift = 0.8 * np.sin(np.linspace(0, np.pi, n))
    half = np.arange(n) < n // 2
    assert heldout_difference_p(refit(white_a + drift * half), refit(white_a + drift * ~half), {"a": 1.0}) > 0.05
    # ... but one that is worse everywhere by the same slow error is significantly worse
    assert heldout_difference_p(refit(white_a), refit(white_a + drift + 0.5), {"a": 1.0}) < 0.01


# --- issue 13: one held-out evaluation, verdicts, failures that are results, first-order force -----------------

def _yaw_case(**over):
    """The T2 yaw scenario of the benchmark (fast: one nominal fit) with discovery options ``over``."""
    from dataclasses import replace

    sc = make_scenario("T2", 10.0, seed=0)
    return sc, replace(discovery_options(), **over)


def test_discover_before_numbers_equal_fit_numbers(tmp_path):
    """discover's "before" errors are trms-id fit's for the same config (held-out initial states fitted the same
    way, by pipeline.evaluate): validation and training MSE agree to round-off."""
    from pathlib import Path

    from trms_id.cli.discover import run_discover
    from trms_id.discovery import DiscoveryOptions
    from trms_id.pipeline import run_fit

    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    fit = run_fit(cfg, out=tmp_path / "fit")
    _, res = run_discover(cfg, tmp_path / "disc", options=DiscoveryOptions(library=(), workers=1))
    assert res.nominal_routes[0].used and len(res.nominal_routes) == 1  # the nominal is fit's own fit
    for split in ("train", "validation"):
        for name, rec in fit.evaluation[split].items():
            got = res.before.records[split][name]["metrics"]["alpha_h"]["mse"]
            assert got == pytest.approx(rec["metrics"]["alpha_h"]["mse"], rel=1e-9), (split, name)
    held = next(iter(fit.evaluation["validation"].values()))
    assert held["x0_source"] == "estimated"  # the case where the old discover started from the first sample
    # library empty: "no candidates" when the residual tests detect structure, else "nothing missing"
    expected = "no_candidates" if res.iterations[0].detection.detected else "nothing_missing"
    assert res.verdict == expected
    on_disk = json.loads((tmp_path / "disc" / "discovery.json").read_text())
    assert on_disk["verdict"] == expected and on_disk["exit_code"] == 0
    assert expected.replace("_", " ") in on_disk["headline"]


def test_the_configs_discovery_section_sets_the_options_and_the_command_line_overrides_it(tmp_path, capsys):
    """`discovery:` in a config holds DiscoveryOptions fields (the README's `discovery.step_refinements`):
    checked when the config is read (a misspelt option or a value out of range is exit 2 naming it, for fit as
    well, before any run folder), used by discover, overridden by the command line's flags."""
    from pathlib import Path

    import yaml

    from trms_id.cli.discover import run_discover
    from trms_id.cli.main import main

    base = yaml.safe_load((Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml").read_text())
    root = Path(__file__).resolve().parents[1] / "configs"

    def write(discovery, name):
        cfg = {**base, "discovery": discovery, "report": {"folder": str(tmp_path / name)}}
        cfg["data"] = {k: ([str(root / e) for e in v] if k in ("train", "validation") else v)
                       for k, v in base["data"].items()}
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        return path

    for bad, msg in (({"step_refinement": 1}, "discovery.step_refinement: unknown discovery option"),
                     ({"alpha": 1.5}, "discovery.alpha: must be a number in [0, 1)")):
        for cmd in (["fit"], ["discover"]):
            assert main(cmd + [str(write(bad, "bad")), "--out", str(tmp_path / "never")]) == 2
            assert msg in capsys.readouterr().err
        assert not (tmp_path / "never").exists()
    good = write({"library": [], "workers": 1, "step_refinements": 0, "consistency_alpha": 0.01}, "good")
    _, res = run_discover(good, tmp_path / "disc")
    assert res.options.library == () and res.options.step_refinements == 0 and res.options.workers == 1
    assert res.options.consistency_alpha == 0.01
    assert yaml.safe_load((tmp_path / "disc" / "config.resolved.yaml").read_text())["discovery"]["workers"] == 1
    _, res = run_discover(good, tmp_path / "disc2", overrides={"library": ("T1h",), "top_k": 3})
    assert res.options.library == ("T1h",) and res.options.top_k == 3 and res.options.step_refinements == 0


def test_a_discover_request_that_cannot_run_writes_no_run_folder(tmp_path, capsys):
    """Everything discover checks before fitting comes before the run folder (README: an error then writes
    nothing): an unknown --library or --previous effect, no validation data, a flag out of range — exit 2 with
    the flag named, and no folder (before, each left a folder with status 'error', and a rerun with the same
    --out silently wrote to '<out>-2')."""
    from pathlib import Path

    import yaml

    from trms_id.cli.main import main

    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    no_val = yaml.safe_load(cfg.read_text())
    no_val["data"] = {"outputs": ["alpha_h"], "train": [str(cfg.parent / no_val["data"]["train"][0])]}
    no_val_path = tmp_path / "no_val.yaml"
    no_val_path.write_text(yaml.safe_dump(no_val))
    out = tmp_path / "run"
    for argv, msg in (([str(cfg), "--library", "T1h", "nope@x"], "--library: no effect 'nope@x'"),
                      ([str(cfg), "--previous", "nope@x"], "(--previous): no effect 'nope@x'"),
                      ([str(cfg), "--previous", "T1h:width=abc"], "(--previous) T1h:width=abc: term friction.coulomb"),
                      ([str(cfg), "--workers", "0"], "--workers: must be a positive integer"),
                      ([str(no_val_path)], "data.validation: discovery needs at least one validation")):
        assert main(["discover", *argv, "--out", str(out)]) == 2, argv
        assert msg in capsys.readouterr().err, argv
        assert not out.exists() and not list(tmp_path.glob("run*")), argv


def test_discover_shows_its_progress_on_stderr_unless_quiet(tmp_path, capsys):
    """One line per step — the nominal fit, the ranking with the refits it chose, each refit as it ends with its
    validation score, the iteration's decision — with the elapsed time; --quiet silences them."""
    from pathlib import Path

    from trms_id.cli.main import main

    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    main(["discover", str(cfg), "--library", "T1h", "--workers", "1", "--max-additions", "1",
          "--out", str(tmp_path / "loud")])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("  [")]
    assert any("nominal fit (" in ln for ln in lines) and any("configured start: training cost" in ln for ln in lines)
    assert any("iteration 0:" in ln and "refitting T1h" in ln for ln in lines)
    assert any("refit with T1h: validation score" in ln for ln in lines)
    assert any(ln.split("] ", 1)[1].startswith("iteration 0: ") and ("accepted" in ln or "no candidate" in ln
                                                                      or "ambiguous" in ln) for ln in lines)
    main(["discover", str(cfg), "--library", "T1h", "--workers", "1", "--max-additions", "1", "--quiet",
          "--out", str(tmp_path / "quiet")])
    assert "  [" not in capsys.readouterr().err


@pytest.mark.slow  # a fresh interpreter and a few seconds of refits
def test_ctrl_c_during_the_refits_stops_the_workers_without_their_tracebacks(tmp_path):
    """Ctrl-C in a terminal signals the whole process group. The workers leave SIGINT to the main process, which
    stops them without waiting for their refits: exit 130, status interrupted, no traceback, no worker left.
    (Under CVODES an interrupt inside a worker's solver callback made CasADi print the call's arguments,
    thousands of numbers; a CVODES refit is too slow for this test, which runs RK4.)"""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import yaml

    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    doc = yaml.safe_load(cfg.read_text())
    doc["data"] = {k: ([str(cfg.parent / e) for e in v] if k in ("train", "validation") else v)
                   for k, v in doc["data"].items()}
    doc["estimation"]["multistart"] = 40  # every refit solves from 40 starts: the pool is busy for a while
    path = tmp_path / "slow.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "trms_id.cli", "discover", str(path), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    err = ""
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:  # wait for the first refit to end
            line = proc.stderr.readline()
            err += line
            if "refit with" in line:
                break
        os.killpg(proc.pid, signal.SIGINT)  # one worker idle (its refit just ended), one busy
        _, rest = proc.communicate(timeout=60)
        err += rest
    finally:  # never leave the session behind (its own process group: a failed test would orphan it)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
    left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert left == [], left


def test_the_final_models_fit_problems_are_discovers_warnings():
    """A verdict does not make an undetermined parameter combination go away: the final fit's diagnostic
    problems are returned for status.json's warnings and the terminal (they were in report.md only)."""
    from types import SimpleNamespace

    from trms_id.cli.discover import final_fit_problems

    diag = SimpleNamespace(problems=["J, k are confounded: δJ/J + δk/k is not determined"])
    res = SimpleNamespace(final_result=SimpleNamespace(diagnostics=diag))
    assert final_fit_problems(res) == ["final model's fit: J, k are confounded: δJ/J + δk/k is not determined"]
    assert final_fit_problems(SimpleNamespace(final_result=None)) == []
    assert final_fit_problems(SimpleNamespace(final_result=SimpleNamespace(diagnostics=None))) == []


def test_nominal_that_does_not_converge_is_its_own_verdict(tmp_path):
    """A nominal fit stopped at the iteration limit (continuation and multistart too) reads nominal_failed, exit 1,
    with the skipped steps listed — never found or nothing_missing."""
    from dataclasses import replace

    from trms_id.discovery import discover
    from trms_id.reporting.discovery_report import write_discovery

    sc, opt = _yaw_case(workers=1)
    est = replace(estimation_options(), max_iter=1)
    res = discover(sc.spec, sc.parameters, sc.splits, est, opt)
    assert res.verdict == "nominal_failed" and res.exit_code == 1 and res.found == ()
    routes = [r.route for r in res.nominal_routes]
    assert routes[0].startswith("configured start") and any("continuation" in r for r in routes)
    assert any("multistart" in r for r in routes) and not any(r.success for r in res.nominal_routes)
    assert {s.step for s in res.steps if s.status == "skipped"} >= {"residual force", "refits"}
    d = write_discovery(tmp_path, res, plots=False)
    report = (tmp_path / "report.md").read_text()
    assert d["verdict"] == "nominal_failed" and "nominal fit failed" in report.split("\n")[2]
    assert "found" not in d["headline"] and "nothing missing" not in report


def test_no_applicable_candidate_is_not_nothing_missing():
    from trms_id.discovery import discover

    sc, opt = _yaw_case(library=(), workers=1)
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt)
    assert res.iterations[0].detection.detected
    assert res.verdict == "no_candidates" and res.exit_code == 0 and "no candidates" in res.headline


def test_numerical_failures_are_steps_not_tracebacks(monkeypatch):
    """An SVD that does not converge in the residual-force step and refits that raise: the run completes, the
    failed steps are recorded with their reasons, the ranking falls back on the output-space score, and a run
    in which every refit failed reads ``failed``."""
    import trms_id.analysis.force as force
    import trms_id.discovery.refit as refit
    from trms_id.discovery import discover

    def bad_svd(*a, **k):
        raise np.linalg.LinAlgError("SVD did not converge")

    monkeypatch.setattr(force, "_tikhonov", bad_svd)
    real = refit.estimate

    def failing_estimate(model, *a, **k):
        if "k3_cable" in model.parameters.names or len(model.parameters) > len(NOMINAL.build().parameters):
            raise RuntimeError("refit diverged (injected)")
        return real(model, *a, **k)

    monkeypatch.setattr(refit, "estimate", failing_estimate)
    sc, opt = _yaw_case(workers=1, max_additions=1)
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt)
    failed = {s.step: s.reason for s in res.steps if s.status == "failed"}
    assert "SVD did not converge" in failed["residual force"]
    it = res.iterations[0]
    assert it.force is None and it.candidates and all(c.ranked_by == "output score" for c in it.candidates)
    assert it.refits and all(r.error and "injected" in r.error for r in it.refits)
    assert res.verdict == "failed" and res.exit_code == 1 and res.found == ()


def test_force_success_is_computed():
    """χ²/sample near 1 at the nominal truth: success; initial states far off: the disturbance cannot reproduce the
    outputs, success False with the reason; a non-finite nominal: ForceError, not a LinAlgError."""
    from trms_id.analysis.force import ForceError, extract_force

    sc = make_scenario(None, seed=0, control="white")
    m = NOMINAL.build()
    pv = sc.parameters.values
    exps = sc.splits["train"][:1]
    x0 = [np.array([exps[0].x0.get(s, 0.0) for s in m.state_names])]
    ok = extract_force(m, pv, exps, x0, {"alpha_h": 1e-3}, interval=10)
    assert ok.success and ok.failure == "" and 0.5 < ok.chi2_per_sample < 2.0
    # the noise level stated 100× too small (the rotor-arm case of issue 13: χ²/sample = 1.8e6 read success):
    # an interval-constant force cannot fit white noise, so the discrepancy target is out of reach
    bad = extract_force(m, pv, exps, x0, {"alpha_h": 1e-5}, interval=10)
    assert not bad.success and "χ²/sample" in bad.failure and bad.chi2_per_sample > 2.0
    assert bad.to_dict()["success"] is False
    with pytest.raises(ForceError, match="not finite"):  # a diverged nominal state: caught before any SVD
        extract_force(m, pv, exps, [np.full(m.nx, np.nan)], {"alpha_h": 1e-3}, interval=10)


def test_residual_force_on_a_first_order_state():
    """A two-tank process (levels are first-order storages, no rate state): ŵ enters the measured level's own
    balance equation and recovers an injected constant inflow bias on it."""
    from trms_id.analysis.force import extract_force
    from trms_id.data.synthetic import make_synthetic
    from trms_id.estimation import Experiment
    from trms_id.models.registry import build_model

    nominal = build_model("rig.tanks")
    entry = {"kind": "forcing.bias", "bound": 100.0, "scale": 0.1, "role": "storage", "state": "h2"}
    truth = build_model("rig.tanks", effects=[entry])
    bias = 2e-4  # m/s
    ds = make_synthetic(truth, inputs={"u": {"type": "square", "amplitude": 1.5, "offset": 5.0, "frequency": 0.01}},
                        true_params={"bias_h2": bias}, x0={"h1": 0.2, "h2": 0.2},
                        noise={"h2": {"sigma": 1e-4}}, seed=1, duration=200.0, dt=0.5)
    e = Experiment("tanks", ds.t, ds.columns(("u",)), ds.columns(("h2",)), ("h2",), {"h1": 0.2, "h2": 0.2}, ())
    f = extract_force(nominal, nominal.parameters.values, [e], [np.array([0.2, 0.2])], {"h2": 1e-4}, interval=10)
    assert f.dofs == (("h2", 1, 1),)  # the level's own equation (first order), not a rate state
    w = f.fits[0].w[:, 0]
    assert f.success and abs(np.mean(w[5:]) - bias) < 0.2 * bias, (np.mean(w), bias)


def test_null_refit_exposes_an_escape_from_a_bad_nominal():
    """A nominal stopped before it moved (0 iterations, 3× off) against a refit that runs to convergence: the decoy bias D1h
    "improves" training and validation, but the nominal restarted from the decoy's optimum without the decoy
    (the null refit) reaches the same — the nominal improved, which is never a discovery."""
    from dataclasses import replace

    from trms_id.discovery import DiscoveryOptions
    from trms_id.discovery.acceptance import Baseline
    from trms_id.discovery.loop import _null_refits, _refit
    from trms_id.discovery.ranking import Candidate
    from trms_id.discovery.refit import FitJob, FitRunner, run_fit_job

    sc = make_scenario(None, seed=0, control="white")
    est = estimation_options()
    sig = {"alpha_h": 1e-3}
    far = sc.parameters
    for p in sc.parameters.free():
        far = far.updated(p.name, value=float(np.clip(3.0 * p.value, p.lower, p.upper)))
    stopped = run_fit_job(FitJob("nominal", NOMINAL, far, {k: tuple(v) for k, v in sc.splits.items()},
                                 replace(est, max_iter=0), sig))
    assert stopped.result is not None and not stopped.result.success
    base = Baseline(NOMINAL, NOMINAL.build(), stopped.result, stopped.evaluation, stopped.tests, "nominal fit", sig)
    from trms_id.effects import TRMS_EFFECTS

    eff = TRMS_EFFECTS["D1h"]
    new = [p.name for p in NOMINAL.with_added(eff.spec()).build().parameters if p.name not in sc.parameters.names]
    cand = Candidate(eff, {}, tuple(new), (0.0,), 0.1, 1.0, 0.01, True, np.zeros(0))
    opt = DiscoveryOptions(workers=1)
    splits = {k: tuple(v) for k, v in sc.splits.items()}
    with FitRunner(1) as runner:
        (r,) = _refit([cand], base, splits, est, sig, opt, runner, 1)
        assert r.val_after < r.val_before  # the converged refit is better than the stopped nominal ...
        forced = replace(r, accepted=True, passed_rules=True, reasons=())  # ... suppose it passed every rule
        (r2,), better = _null_refits([forced], base, splits, est, sig, opt, runner)
    assert better is not None and r2.null is not None and r2.null.improved_nominal
    assert not r2.accepted and any("the nominal improved" in x for x in r2.reasons), r2.reasons


@pytest.mark.slow
def test_queued_null_refits_give_the_outcome_of_waiting_for_them():
    """The loop queues a passing candidate's null refit while other refits run (FitRunner.submit): the judged
    refit is the one the batch-then-null order gives, the queued job is not run twice, and a queued null refit
    that is no longer needed is dropped. The stopped-nominal case of the test above: its null refit improves."""
    from dataclasses import replace

    from trms_id.discovery import DiscoveryOptions
    from trms_id.discovery.acceptance import Baseline
    from trms_id.discovery.loop import _null_job, _null_refits, _refit
    from trms_id.discovery.ranking import Candidate
    from trms_id.discovery.refit import FitJob, FitRunner, run_fit_job
    from trms_id.effects import TRMS_EFFECTS

    sc = make_scenario(None, seed=0, control="white")
    est = estimation_options()
    sig = {"alpha_h": 1e-3}
    far = sc.parameters
    for p in sc.parameters.free():
        far = far.updated(p.name, value=float(np.clip(3.0 * p.value, p.lower, p.upper)))
    splits = {k: tuple(v) for k, v in sc.splits.items()}
    stopped = run_fit_job(FitJob("nominal", NOMINAL, far, splits, replace(est, max_iter=0), sig))
    base = Baseline(NOMINAL, NOMINAL.build(), stopped.result, stopped.evaluation, stopped.tests, "nominal fit", sig)
    eff = TRMS_EFFECTS["D1h"]
    new = [p.name for p in NOMINAL.with_added(eff.spec()).build().parameters if p.name not in sc.parameters.names]
    cand = Candidate(eff, {}, tuple(new), (0.0,), 0.1, 1.0, 0.01, True, np.zeros(0))
    opt = DiscoveryOptions(workers=2)
    with FitRunner(1) as serial:
        (r,) = _refit([cand], base, splits, est, sig, opt, serial, 1)
        forced = replace(r, accepted=True, passed_rules=True, reasons=())
        (ref,), ref_better = _null_refits([forced], base, splits, est, sig, opt, serial)
    with FitRunner(2) as runner:
        assert runner.parallel
        queued = {cand.effect.name: runner.submit([_null_job(base, forced, splits, est, sig, opt)])[0],
                  "not needed": runner.submit([_null_job(base, forced, splits, est, sig, opt)])[0]}
        ran = runner.jobs_run
        (got,), better = _null_refits([forced], base, splits, est, sig, opt, runner, queued)
        assert runner.jobs_run == ran  # the queued null refit was used, not run again
    assert (better is None) == (ref_better is None) and better is not None
    assert float(better[0].result.cost) == pytest.approx(float(ref_better[0].result.cost), rel=1e-9)
    assert got.accepted == ref.accepted and got.reasons == ref.reasons
    assert got.null.cost == pytest.approx(ref.null.cost, rel=1e-9) and got.null.improved_nominal


@pytest.mark.slow
def test_parallel_loop_gives_the_serial_outcome_with_a_deferred_multistart():
    """With two workers the loop queues the suspect nominal's multistart next to the first iteration and null
    refits next to the other refits; verdict, routes, ranking and refits are those of the serial loop. The
    nominal is made suspect by an upper bound on the cable stiffness below its fitted value (at a bound)."""
    from dataclasses import replace

    from trms_id.discovery import discover

    sc = make_scenario("T2", 10.0, seed=0)
    start = sc.parameters.updated("k_cable", upper=1e-3, value=5e-4)
    runs = {}
    for workers in (1, 2):
        opts = replace(discovery_options(), workers=workers, max_additions=1, library=("T2", "T1h", "D1h"), top_k=2)
        runs[workers] = discover(sc.spec, start, sc.splits, estimation_options(), opts)
    serial, parallel = runs[1], runs[2]
    assert any(b["name"] == "k_cable" for b in serial.at_bounds), serial.at_bounds
    assert [r.route for r in serial.nominal_routes] == [r.route for r in parallel.nominal_routes]
    assert any("multistart" in r.route for r in parallel.nominal_routes)
    for a, b in zip(serial.nominal_routes, parallel.nominal_routes):
        assert a.used == b.used and a.cost == pytest.approx(b.cost, rel=1e-8)
    assert (parallel.verdict, parallel.found) == (serial.verdict, serial.found)
    assert [c.effect.name for c in parallel.first_ranking] == [c.effect.name for c in serial.first_ranking]
    for i_s, i_p in zip(serial.iterations, parallel.iterations):
        assert [(r.candidate.effect.name, r.accepted, r.reasons) for r in i_s.refits] == \
            [(r.candidate.effect.name, r.accepted, r.reasons) for r in i_p.refits]
        assert [r.null is None for r in i_s.refits] == [r.null is None for r in i_p.refits]


def _cand(name, score, r2, decoy=False):
    from trms_id.discovery.ranking import Candidate

    eff = SimpleNamespace(name=name, decoy=decoy, title=name, site="yaw", partners={})
    return Candidate(eff, {}, ("p",), (0.0,), r2, 1.0, 0.01, True, np.zeros(0), score=score)


def test_ranking_combines_both_scores_and_refits_both_top_lists():
    """The order is by the better of the two ranks; the refit set is the union of both top-k lists (the truth the
    output-space score ranks 5th at an absorbing nominal but the force fit ranks 1st is refitted), widened by
    top-k more when the nominal has parameters at bounds; a decoy in the set brings the best physical effect."""
    from trms_id.discovery import DiscoveryOptions
    from trms_id.discovery.ranking import _combined_order, refit_order

    cands = [_cand("A", 100, 0.001), _cand("B", 90, 0.002), _cand("C", 80, 0.003), _cand("D", 70, 0.0005),
             _cand("truth", 60, 0.058), _cand("F", 50, 0.0001), _cand("G", 40, 0.0002)]
    ranked = _combined_order(cands)
    names = [c.effect.name for c in ranked]
    assert names[:4] == ["A", "truth", "B", "C"]  # best rank 1 for A (score) and truth (force); sums 5 < 6
    assert {c.effect.name: (c.rank_score, c.rank_force) for c in ranked}["truth"] == (5, 1)
    opt = DiscoveryOptions(top_k=2, max_refits=8)
    first, rest = refit_order(ranked, opt, at_bounds=False)
    assert {c.effect.name for c in first} == {"A", "B", "truth", "C"}  # top-2 by score ∪ top-2 by force
    first_b, _ = refit_order(ranked, opt, at_bounds=True)
    assert len(first_b) == 6 and {c.effect.name for c in first} < {c.effect.name for c in first_b}
    capped, _ = refit_order(ranked, DiscoveryOptions(top_k=2, max_refits=3), at_bounds=True)
    assert len(capped) == 3
    decoys = [_cand("D1", 100, 0.1, decoy=True), _cand("D2", 90, 0.09, decoy=True), _cand("phys", 10, 0.001)]
    first_d, _ = refit_order(_combined_order(decoys), DiscoveryOptions(top_k=1), at_bounds=False)
    assert [c.effect.name for c in first_d] == ["D1", "phys"]


def test_the_final_order_puts_the_chosen_then_passing_refits_first_and_keeps_failed_refits_in_pre_refit_order():
    """A refit that failed the rules is no evidence for the order: the candidate absorbing a structural mismatch
    (lowest validation error, rules failed) stays at its pre-refit place behind every passing refit; passing
    refits are ordered by validation error, the chosen one leads, and nothing is lost or duplicated."""
    from trms_id.discovery.loop import _final_order

    cands = [_cand(n, 100 - i, 0.01) for i, n in enumerate("ABCDEFG")]

    def refit(name, val, passed, result=True):
        return SimpleNamespace(candidate=SimpleNamespace(effect=SimpleNamespace(name=name)), val_after=val,
                               passed_rules=passed, result=object() if result else None)

    refits = [refit("A", 0.90, False), refit("B", 1.00, True), refit("D", 0.95, True), refit("E", 0.50, False),
              refit("F", 0.10, True, result=False)]
    names = [c.effect.name for c in _final_order(cands, refits)]
    assert names == ["D", "B", "A", "C", "E", "F", "G"]
    chosen = refits[1]
    assert [c.effect.name for c in _final_order(cands, refits, chosen)] == ["B", "D", "A", "C", "E", "F", "G"]
    assert [c.effect.name for c in _final_order(cands, [])] == list("ABCDEFG")


def test_the_cli_refits_as_many_candidates_as_the_library_default():
    """`trms-id discover --top-k/--max-additions` not given: the config's discovery section or DiscoveryOptions
    decide; the defaults the help states (literals, so that --help does not import CasADi) are DiscoveryOptions'."""
    from trms_id.cli.main import _parser
    from trms_id.discovery import DiscoveryOptions

    args = _parser().parse_args(["discover", "config.yaml"])
    assert args.top_k is None and args.max_additions is None
    sub = next(a for a in _parser()._subparsers._group_actions[0].choices["discover"]._actions
               if a.dest == "top_k")
    assert sub.help.endswith(f"discovery.top_k, {DiscoveryOptions.top_k})")
    sub = next(a for a in _parser()._subparsers._group_actions[0].choices["discover"]._actions
               if a.dest == "max_additions")
    assert sub.help.endswith(f"discovery.max_additions, {DiscoveryOptions.max_additions})")


def test_verdict_vocabulary_is_the_one_source():
    """Every verdict has a headline, a meaning and the exit code the README documents; unknown codes fail."""
    from trms_id.discovery.verdicts import VERDICTS, headline, plain, verdict

    assert set(VERDICTS) == {"found", "ambiguous", "nothing_missing", "unexplained", "no_candidates",
                             "nominal_failed", "failed"}
    assert {c for c, v in VERDICTS.items() if v.exit_code == 1} == {"nominal_failed", "failed"}
    assert all(v.exit_code == 0 for c, v in VERDICTS.items() if c not in ("nominal_failed", "failed"))
    assert plain(headline("found", ("T2",))) == "found: T2"
    assert "G2, RB" in headline("ambiguous", (), ("G2", "RB"), "flip it")
    assert "nothing is reported as discovered" in headline("unexplained")
    with pytest.raises(KeyError, match="unknown discovery verdict"):
        verdict("maybe")


def test_an_effect_accepted_at_two_grid_points_is_named_with_each_shape():
    """A friction added again at a narrower width in a later iteration is not headlined as the same name twice."""
    from trms_id.discovery.verdicts import accepted_labels, headline, plain

    labels = accepted_labels(("coulomb@w2", "T2", "coulomb@w2"), ({"width": 0.2894}, {}, {"width": 0.08683}))
    assert labels == ("coulomb@w2 (width 0.289)", "T2", "coulomb@w2 (width 0.0868)")
    assert plain(headline("found", labels)) == "found: coulomb@w2 (width 0.289), T2, coulomb@w2 (width 0.0868)"
    assert accepted_labels(("T1h", "T2"), ({"width": 0.01}, {})) == ("T1h", "T2")  # one each: the names alone


def test_discover_command_prints_the_verdict_it_writes(tmp_path, capsys):
    """The CLI prints the same headline discovery.json and status.json carry, and exits with the verdict's code;
    an impossible option is exit 2 naming it, before anything runs."""
    from pathlib import Path

    from trms_id.cli.main import main

    cfg = str(Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml")
    rc = main(["discover", cfg, "--out", str(tmp_path / "d"), "--library", "T1h", "--workers", "1",
               "--max-additions", "1"])
    out = capsys.readouterr().out
    d = json.loads((tmp_path / "d" / "discovery.json").read_text())
    status = json.loads((tmp_path / "d" / "status.json").read_text())
    assert rc == d["exit_code"] == 0 and status["status"] == "converged"
    assert f"verdict: {d['verdict']} — {d['headline']}" in out and d["headline"] in status["message"]
    assert d["performance"]["ratio_to_nominal_fit"] > 1 and d["performance"]["peak_memory_mb"]["process"] > 0
    assert main(["discover", cfg, "--out", str(tmp_path / "e"), "--workers", "0"]) == 2
    assert "--workers: must be a positive integer" in capsys.readouterr().err and not (tmp_path / "e").exists()


def test_nominal_fit_that_raises_still_gives_a_report(monkeypatch, tmp_path):
    """Even an exception inside the nominal fit is a result: nominal_failed with the reason, a full report."""
    import trms_id.discovery.refit as refit
    from trms_id.discovery import discover
    from trms_id.reporting.discovery_report import write_discovery

    def boom(*a, **k):
        raise FloatingPointError("NaN in the shooting constraints (injected)")

    monkeypatch.setattr(refit, "estimate", boom)
    sc, opt = _yaw_case(workers=1)
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), opt)
    assert res.verdict == "nominal_failed" and "injected" in res.detail and res.nominal_result is None
    d = write_discovery(tmp_path, res, plots=True)
    assert d["exit_code"] == 1 and d["nominal_routes"][0]["error"].startswith("FloatingPointError")
    assert "nominal fit failed" in (tmp_path / "report.md").read_text()


def test_effects_outside_the_extracted_force_equations_are_ranked_by_the_output_score():
    """Only the measured vessel's equation has an extracted force; the pump feeds the unmeasured upper vessel
    and a sensor offset acts on no equation. Their force-space columns are identically zero, which is no
    evidence either way: they must still be scored in output space, not dropped as "already in the model"
    (the pump saturation was never tried before this was fixed)."""
    from benchmarks.discovery import generic
    from benchmarks.discovery.harness import Case
    from trms_id.discovery import discover
    from trms_id.effects.library import library_for
    from trms_id.effects.scales import signal_scales

    spec, P, splits, est, truth = generic.vessels_case(Case("generic", "vessels", "pump_saturation", 10.0, 0))
    res = discover(spec, P, splits, est, generic.discovery_options())
    bare = spec.build()
    e0 = splits["train"][0]
    library = library_for(bare, spec, scales=signal_scales(bare, e0.t, u=e0.u, y=e0.y, outputs=e0.outputs))
    ranked = {c.effect.name: c for c in res.first_ranking}
    assert set(ranked) == {e.name for e in library}
    for name in ("saturation@pump", "delay@pump", "offset@level"):
        assert np.isfinite(ranked[name].score) and ranked[name].score > 0
        assert not np.isfinite(ranked[name].partial_r2)  # no force evidence, and none invented
    assert res.verdict == "found" and res.found == ("saturation@pump",)
    level = res.accepted[0].candidate.shape["level"]  # the grid point chosen (the grid is sized from the data)
    assert abs(level - truth["u_max"]) < 0.1 * truth["u_max"]


def test_friction_on_a_mass_no_sensor_sees_is_found_from_a_mixed_output(tmp_path):
    """Two carts, only their separation measured: Coulomb friction on the second cart acts in an equation no
    residual force is extracted for, through an output that measures no single state. Data from the project's
    simulator with the effect added (truth fc = 2.0 N/kg); discover names it and recovers it."""
    from trms_id.discovery import DiscoveryOptions, discover
    from trms_id.estimation import EstimationOptions, Experiment
    from trms_id.integrators import IntegratorOptions
    from trms_id.models.registry import ModelSpec, load_system_file
    from trms_id.simulation import simulate
    from test_roles import TWO_MASS

    path = tmp_path / "two_mass.py"
    path.write_text(TWO_MASS)
    spec = ModelSpec(load_system_file(path))
    truth = spec.with_added({"kind": "friction.coulomb", "role": "velocity", "state": "v2"}).build()
    values = {"k": 50.0, "c": 1.0, "fc_v2": 2.0}
    t = np.arange(1500) * 0.01
    sigma = 1e-3

    def record(name, seed):
        rng = np.random.default_rng(seed)
        u = np.repeat(rng.uniform(-20.0, 20.0, 30), 50)[: t.size]
        y = simulate(truth, t, u[:, None], values, {}, IntegratorOptions("rk4", substeps=4))["gap"]
        y = y + sigma * np.random.default_rng(100 + seed).standard_normal(t.size)
        return Experiment(name, t, u[:, None], y[:, None], ("gap",), {}, ())

    splits = {"train": [record("train1", 1), record("train2", 2)], "validation": [record("val", 3)]}
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions("rk4", substeps=2),
                            noise_sigma={"gap": sigma}, max_iter=200)
    res = discover(spec, spec.build().parameters, splits, est, DiscoveryOptions(workers=1))
    assert res.verdict == "found" and res.found == ("coulomb@v2",)
    fitted = res.accepted[0].result.parameters
    assert abs(fitted["fc_v2"].value - 2.0) < 0.05 * 2.0
    assert abs(fitted["k"].value - 50.0) < 0.01 * 50.0


def test_an_overflow_between_grid_levels_is_found_alone_with_its_level_fitted():
    """Two tanks, the lower level measured, a weir in the lower tank at a crest between the library's grid
    levels (truth H = 0.16 m, k = 0.02 1/s, from the project's simulator). The score picks the nearest grid
    level; the refit fits the level itself, so the overflow alone explains the data — before the refit freed
    the level, a crest between grid points left a residual that a second, wrong addition took."""
    from trms_id.discovery import DiscoveryOptions, discover
    from trms_id.estimation import EstimationOptions, Experiment
    from trms_id.integrators import IntegratorOptions
    from trms_id.models.registry import ModelSpec
    from trms_id.simulation import simulate

    spec = ModelSpec("rig.tanks")
    truth = spec.with_added({"kind": "storage.overflow", "role": "storage", "state": "h2", "level": 0.16,
                             "width": 0.001}).build()
    values = {"k_p": 0.0045, "c1": 0.05, "c2": 0.05, "k_over_h2": 0.02}
    t = np.arange(0.0, 600.0, 1.0)
    sigma = 1e-3

    def record(name, seed):
        rng = np.random.default_rng(seed)
        u = np.repeat(rng.uniform(1.0, 8.0, 10), 60)[: t.size]
        x = simulate(truth, t, u[:, None], values, {"h1": 0.1, "h2": 0.1}, IntegratorOptions("rk4", substeps=4))
        y = x["h2"] + sigma * np.random.default_rng(100 + seed).standard_normal(t.size)
        return Experiment(name, t, u[:, None], y[:, None], ("h2",), {"h1": 0.1, "h2": float(y[0])}, ("h2",))

    splits = {"train": [record("train1", 1), record("train2", 2)], "validation": [record("val", 3)]}
    peak = max(float(np.max(e.y)) for e in splits["train"])
    assert peak > 0.2  # the weir is passed: the data carry the effect
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions("rk4", substeps=2),
                            noise_sigma={"h2": sigma}, max_iter=200)
    res = discover(spec, spec.build().parameters, splits, est, DiscoveryOptions(workers=1))
    assert res.verdict == "found" and res.found == ("overflow@h2",), (res.verdict, res.found)
    fitted = res.accepted[0].result.parameters
    assert abs(fitted["H_over_h2"].value - 0.16) < 0.05 * 0.16
    assert abs(fitted["k_over_h2"].value - 0.02) < 0.1 * 0.02


def test_a_refined_shape_parameter_is_held_to_the_amplitudes_interval_rule():
    """The interval rule: every parameter the refit adds, a refined shape (an overflow level) as well as an
    amplitude, needs its whole 95 % interval strictly inside its bounds. A looser rule for refined shapes
    (finite interval, interior estimate) let a poorly pinned overflow level pass beside a level offset."""
    from types import SimpleNamespace

    from trms_id.discovery.acceptance import params_admissible
    from trms_id.estimation.result import ParameterEstimate

    def est(name, value, lower, upper, interval):
        return ParameterEstimate(name, value, value, "-", lower, upper, None if interval is None else 1.0,
                                 interval, False)

    amp = est("k_over", 0.27, 0.0, 1.0, (0.21, 0.33))
    level = est("H_over", 0.29, 0.0, 0.45, (0.2, 0.38))
    assert params_admissible(SimpleNamespace(estimates=[amp, level]), ["k_over", "H_over"])
    loose = SimpleNamespace(estimates=[amp, est("H_over", 0.29, 0.0, 0.45, (0.12, 0.45))])
    assert not params_admissible(loose, ["k_over", "H_over"])  # the level's interval reaches its upper bound
    assert params_admissible(loose, ["k_over"])  # only the named parameters are checked
    unknown = SimpleNamespace(estimates=[amp, est("H_over", 0.29, 0.0, 0.45, None)])
    assert not params_admissible(unknown, ["k_over", "H_over"])  # not identifiable
    infinite = SimpleNamespace(estimates=[amp, est("H_over", 0.29, 0.0, 0.45, (float("-inf"), 0.3))])
    assert not params_admissible(infinite, ["k_over", "H_over"])
    weak = SimpleNamespace(estimates=[est("k_over", 0.05, 0.0, 1.0, (0.0, 0.11)), level])
    assert not params_admissible(weak, ["k_over", "H_over"])  # the amplitude's interval reaches zero
    assert not params_admissible(SimpleNamespace(estimates=[amp]), ["k_over", "H_over"])  # missing estimate


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [d["num_threads"] for d in threadpool_info() if d.get("user_api") == "blas"]


def test_refit_workers_and_the_loop_run_one_blas_thread_while_the_pool_shares_the_cores():
    """Threaded BLAS in the main process and in two refit workers on two cores waits for time slices (one Burg AR
    fit of the LR test: 1 s instead of 1 ms on the EMPS record). While the pool is used, every process runs one
    BLAS thread; a serial loop leaves the caller's setting alone."""
    from threadpoolctl import threadpool_limits

    from trms_id.discovery.refit import FitRunner, single_blas_thread

    with threadpool_limits(2):
        before = _blas_threads()
        assert before and max(before) == 2  # the test means something only with a threaded BLAS
        with FitRunner(2) as runner, single_blas_thread(runner.parallel):
            assert set(_blas_threads()) == {1}
            runner.submit([])  # queues nothing but starts the pool
            assert set(runner._pool.submit(_blas_threads).result()) == {1}  # a worker of the loop's own pool
        assert _blas_threads() == before
        with FitRunner(1) as runner, single_blas_thread(runner.parallel):
            assert _blas_threads() == before


def test_only_physical_bounds_decide_a_scored_candidates_sign():
    """A scored estimate beyond a bound that only limits the scored form (a delay longer than its grid point) keeps
    the candidate admissible and is scored clipped; below the physical lower bound it is inadmissible."""
    from trms_id.analysis.score import Sensitivities, score_test

    rng = np.random.default_rng(3)
    J0, c = rng.normal(size=(400, 2)), rng.normal(size=(400, 1))
    lo, hi = np.array([0.0]), np.array([1.0])
    for beta, phys, admissible in ((2.5, hi, False), (2.5, np.array([np.inf]), True), (-2.5, np.array([np.inf]), False),
                                   (0.5, hi, True)):
        sens = Sensitivities(c[:, 0] * beta + 0.01 * rng.normal(size=400), J0, c)
        st = score_test(sens, lo, hi, physical_upper=phys)
        assert st.admissible is admissible, (beta, phys)
        assert lo[0] <= st.beta[0] <= hi[0]  # always scored inside the scored bounds
        assert st.beta[0] == pytest.approx(float(np.clip(beta, 0.0, 1.0)), abs=0.02)
    from trms_id.discovery.ranking import _physical_upper
    from trms_id.effects import generic as g

    one = np.array([1.0])
    for eff in (g.input_delay("u"), g.input_lag("u"), g.input_saturation("u")):  # refitted as the shape itself
        assert np.isinf(_physical_upper(eff, one)).all(), eff.name
    for eff in (g.overflow("h"), g.coulomb_friction("v"), g.input_deadzone("u")):  # their bounds are physics
        assert (_physical_upper(eff, one) == one).all(), eff.name


def test_previous_takes_names_shapes_and_an_earlier_run(tmp_path):
    """``--previous`` items: a name, a name with its shape, or an earlier run's folder (or discovery.json), whose
    accepted effects keep their shapes; a folder that is not a run, or a malformed shape, is a config error."""
    import json

    from trms_id.cli.discover import previous_additions
    from trms_id.errors import ConfigError

    run = tmp_path / "earlier"
    run.mkdir()
    (run / "discovery.json").write_text(json.dumps({"accepted": [
        {"name": "T1h", "shape": {"width": 0.01}}, {"name": "T2", "shape": {}}]}))
    assert previous_additions(["T1h"]) == ("T1h",)
    assert previous_additions(["delay@u:delay=0.06,exact=true,form=x,width=1e-3"]) == (
        ("delay@u", {"delay": 0.06, "exact": True, "form": "x", "width": 0.001}),)
    assert previous_additions([str(run)]) == (("T1h", {"width": 0.01}), "T2")
    assert previous_additions([str(run / "discovery.json"), "D1h"]) == (("T1h", {"width": 0.01}), "T2", "D1h")
    with pytest.raises(ConfigError, match="not an earlier discover run"):
        previous_additions([str(tmp_path / "nowhere") + "/"])
    (tmp_path / "other.json").write_text(json.dumps({"verdict": "found"}))
    with pytest.raises(ConfigError, match="has no 'accepted' list"):
        previous_additions([str(tmp_path / "other.json")])
    (tmp_path / "unnamed.json").write_text(json.dumps({"accepted": [{"shape": {"width": 0.01}}]}))
    with pytest.raises(ConfigError, match="has no 'accepted' list of named effects"):
        previous_additions([str(tmp_path / "unnamed.json")])
    with pytest.raises(ConfigError, match="expected NAME:KEY=VALUE"):
        previous_additions(["T1h:width"])


def test_a_rerun_from_an_earlier_run_folder_keeps_the_shape_it_was_accepted_at(tmp_path, capsys):
    """An earlier run whose discovery.json accepted Coulomb friction at width 0.03 (the grid's last point): given
    as --previous, the rerun seeds that term at width 0.03, where the bare name seeds the term's own default
    width; a folder that is not a run exits 2 naming it, and writes no run folder."""
    import json
    from pathlib import Path

    from trms_id.cli.main import main

    cfg = Path(__file__).resolve().parents[1] / "configs" / "discover_yaw.yaml"
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "discovery.json").write_text(json.dumps({"accepted": [{"name": "T1h", "shape": {"width": 0.03}}]}))
    common = ["--library", "T1h", "--workers", "1", "--max-additions", "1", "--quiet"]
    widths = {}
    for label, prev in (("folder", str(earlier)), ("name", "T1h")):
        assert main(["discover", str(cfg), *common, "--previous", prev, "--out", str(tmp_path / label)]) == 0
        doc = json.loads((tmp_path / label / "discovery.json").read_text())
        assert doc["initial_additions"] == ["T1h"]
        widths[label] = [a.get("width") for a in doc["nominal_model"]["add"] if a["kind"] == "friction.coulomb"]
    assert widths == {"folder": [0.03], "name": [None]}  # None: the term's own default width
    capsys.readouterr()
    assert main(["discover", str(cfg), *common, "--previous", str(tmp_path / "nowhere") + "/",
                 "--out", str(tmp_path / "third")]) == 2
    assert "not an earlier discover run" in capsys.readouterr().err and not (tmp_path / "third").exists()
