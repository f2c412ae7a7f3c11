"""Run-folder output of a discovery run: discovery.json, report.md, figures and the augmented fit config."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..analysis.statistics import format_p
from ..discovery import SPLITS, DiscoveryResult
from ..discovery.ranking import force_target, weak_blocks
from ..discovery.verdicts import accepted_labels, plain, verdict as verdict_of


def _safe(v):
    if isinstance(v, dict):
        return {str(k): _safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_safe(x) for x in v]
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return _safe(v.tolist())
    return v


def _split_table(ev) -> dict:
    if ev is None:
        return {}
    return {s: {"mse": ev.mse(s), "nrmse": ev.nrmse(s)} for s in SPLITS if ev.records.get(s)}


def discovery_dict(res: DiscoveryResult) -> dict:
    """The JSON-safe content of ``discovery.json`` (schema of issue 5, extended by issue 13)."""
    first_it = next((it for it in res.iterations if it.candidates and not it.restarted), None)
    refit_by_name = {r.candidate.effect.name: r for r in (first_it.refits if first_it else ())}
    candidates = []
    for rank, c in enumerate(res.first_ranking, 1):
        d = c.to_dict()
        d["rank"] = rank
        r = refit_by_name.get(c.effect.name)
        if r is not None:
            d["heldout_delta_score"] = r.val_after - r.val_before
            d["heldout_mse_after"] = r.evaluation.mse("validation") if r.evaluation is not None else None
            d["heldout_mse_before"] = res.before.mse("validation")
            d["lr_p_adjusted"] = r.lr_p_adjusted
            d["accepted"] = r.accepted
            d["reasons"] = list(r.reasons)
            # what the refit fitted: with a delay, a lag or an overflow level that is the shape itself, which the
            # scored grid point (the shape column) is not
            d["refit_values"] = {e["name"]: e["value"] for e in r.effect_estimates()}
        d["confusable_partners"] = [n for n, _ in c.confusable] + [
            n for n in c.effect.partners if n not in {m for m, _ in c.confusable}]
        candidates.append(d)
    accepted = []
    labels = accepted_labels(res.found, [r.candidate.shape for r in res.accepted])
    for r, label in zip(res.accepted, labels):
        eff = r.candidate.effect
        accepted.append({"name": eff.name, "label": label, "title": eff.title, "equation": eff.equation, "site": eff.site,
                         "term": r.candidate.entry(), "shape": dict(r.candidate.shape or {}), "sign": eff.sign, "parameters": r.effect_estimates(),
                         "val_drop": r.val_drop, "lr_p_adjusted": r.lr_p_adjusted,
                         "kpss_ratio": r.wander if math.isfinite(r.wander) else None,
                         "kpss_series": r.wander_series or None})

    def params(result):
        if result is None:
            return {}
        return {e.name: {"value": e.value, "stderr": e.stderr,
                         "interval95": None if e.interval95 is None else list(e.interval95), "unit": e.unit,
                         "at_bound": e.at_bound} for e in result.estimates}

    v = verdict_of(res.verdict)
    first = res.iterations[0] if res.iterations else None
    return _safe({
        "verdict": res.verdict,
        "headline": plain(res.headline),
        "verdict_meaning": v.meaning,
        "exit_code": v.exit_code,
        "found": list(res.found),
        "ambiguous": list(res.ambiguous),
        "separating_experiment": res.separating,
        "unexplained_residual_structure": res.unexplained,
        "top_candidate": res.top_candidate,
        "noise_sigma": dict(res.sigma), "noise_sigma_source": res.sigma_source,
        "nominal_model": res.nominal_spec.to_dict(), "final_model": res.final_spec.to_dict(),
        "before": _split_table(res.before), "after": _split_table(res.after),
        "candidates": candidates,
        "accepted": accepted,
        "initial_additions": list(res.initial),
        "dropped": [d.to_dict() for d in res.dropped],
        "retests": [r.to_dict() for it in res.iterations for r in it.retests],
        "nominal_parameters": {"before": params(res.nominal_result), "after": params(res.final_result),
                               "not_determined": {"before": _undetermined(res.nominal_result),
                                                  "after": _undetermined(res.final_result)}},
        "residual_tests": {"before": {k: v.to_dict() for k, v in (first.tests.items() if first else {})},
                           "after": {k: v.to_dict() for k, v in res.final_tests.items()}},
        "iterations": [it.to_dict() for it in res.iterations],
        "steps": [s.to_dict() for s in res.steps],
        "nominal_routes": [r.to_dict() for r in res.nominal_routes],
        "integrator_substeps": res.substeps,
        "integrator_step_note": res.step_note or None,
        "nominal_parameters_at_bounds": list(res.at_bounds),
        "nominal_improvements": list(res.improvements),
        "rule_failures": list(res.rule_failures),
        "nominal_diagnosis": None if res.diagnosis is None else res.diagnosis.to_dict(),
        "options": res.options.to_dict(),
        "wall_time": res.wall_time,
        "performance": {"wall_time": res.wall_time, "nominal_fit_time": res.nominal_fit_time,
                        "ratio_to_nominal_fit": res.speed_ratio, "peak_memory_mb": dict(res.peak_memory_mb),
                        "workers": res.options.workers},
    })


def _fmt(v: Any, spec: str = ".4g") -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and math.isnan(v):
        return "—"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


def report_markdown(res: DiscoveryResult, d: Mapping | None = None, title: str = "Discovery") -> str:
    """``report.md``: verdict, error before/after, ranked candidates, accepted effects, residual tests."""
    d = d or discovery_dict(res)
    lines = [f"# {title}", ""]
    lines.append(f"Verdict: {res.headline}.")
    lines += ["", f"({verdict_of(res.verdict).meaning}.)"]
    evidence = [b for b in res.at_bounds if not b.get("held")]
    held = [b for b in res.at_bounds if b.get("held")]
    if evidence:
        lines += ["", "Nominal parameters at a bound (a sign that the nominal absorbs a missing effect): "
                  + ", ".join(f"{b['name']} = {_fmt(b['value'])} {b['unit']} ({b['bound']} bound)"
                              for b in evidence) + "."]
    if held:
        lines += ["", "Nominal parameters at the bound discover held them at (a mode at one integration step; "
                  "no sign of a missing effect: the data do not resolve it further): "
                  + ", ".join(f"{b['name']} = {_fmt(b['value'])} {b['unit']} ({b['bound']} bound)"
                              for b in held) + "."]
    if res.step_note and res.verdict != "nominal_failed":  # a failed nominal quotes it in its reason
        lines += ["", f"Integration step: {res.step_note}."]
    if res.diagnosis is not None:
        lines += ["", "## Why the nominal fit fails", "",
                  "Read from the stopped fit's training free runs — evidence of where the model cannot follow the "
                  "data, not a discovery (no effect is blamed on a nominal that is not at an optimum):", ""]
        lines += [f"- {s}." for s in res.diagnosis.sentences()]
    for note in res.improvements:
        lines += ["", f"The nominal improved — {note}. Every gain is measured against the best nominal."]
    for note in res.rule_failures:
        lines += ["", f"Rule failure: {note}."]
    failed = [s for s in res.steps if s.status != "ok"]
    if failed:
        lines += ["", "## Steps that failed or were skipped", ""]
        for s in failed:
            where = "nominal" if s.iteration < 0 else f"iteration {s.iteration}"
            lines.append(f"- {s.step} ({where}): **{s.status}** — {s.reason or 'no reason given'}")
    lines += ["", f"Noise σ: {', '.join(f'{k} = {v:.3g}' for k, v in res.sigma.items())} ({res.sigma_source}).", ""]
    lines += ["## Free-run error before and after", "",
              "| split | output | MSE before | MSE after | NRMSE before | NRMSE after |", "|---|---|---|---|---|---|"]
    for s in SPLITS:
        b, a = d["before"].get(s), d["after"].get(s)
        if not b:
            continue
        for o in b["mse"]:
            lines.append(f"| {s} | {o} | {_fmt(b['mse'][o])} | {_fmt(a['mse'].get(o))} | {_fmt(b['nrmse'][o])} | "
                         f"{_fmt(a['nrmse'].get(o))} |")
    lines += ["", "Selection used the validation split only; the test split is reported, never used to decide.", ""]
    lines += ["## Nominal fit", "", "| route | cost | converged | status | wall time s | used |", "|---|---|---|---|---|---|"]
    for r in d["nominal_routes"]:
        lines.append(f"| {r['route']} | {_fmt(r['cost'])} | {'yes' if r['success'] else 'no'} | {r['status']} | "
                     f"{_fmt(r['wall_time'], '.1f')} | {'yes' if r['used'] else ''} |")
    lines += ["", "## Ranked candidates (first iteration from the best nominal)", "",
              "Two pieces of evidence: the output-space score (LM) statistic (AD sensitivities ∂y/∂ξ at ξ = 0, nominal "
              "parameter and initial-state columns projected out; its p-value assumes white residuals and is for "
              "ranking only) and the force-space partial R² of the residual force, with each candidate's rank by each "
              "[in brackets]. The refit set is the union of both top lists (widened when nominal parameters sit at "
              "bounds). The chosen candidate is listed first, then the refits that passed every acceptance rule by "
              "their validation error after the refit, then every other candidate (refits that failed a rule "
              "included) by the better of its two ranks.", "",
              "The shape is the grid point the candidate was scored at; the refit's values follow the arrow (where "
              "the refit fits the shape itself — a delay, a lag, an overflow level — they are the estimate).", "",
              "| rank | effect | shape scored → refit | score (LM) [rank] | p (χ²) | partial R² (force) [rank] | "
              "val score after − before (< 0: better) | "
              "LR p (adj.) | accepted | confusable |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c in d["candidates"]:
        fits = (" → " + ", ".join(f"{k} = {_fmt(v)}" for k, v in c["refit_values"].items())
                if c.get("refit_values") else "")
        lines.append(f"| {c['rank']} | {c['name']} {c['title']} | {c['shape'] or '—'}{fits} | {_fmt(c.get('score'))} "
                     f"[{_fmt(c.get('rank_score'))}] | {format_p(c.get('score_p_value'))} | {_fmt(c['partial_r2'])} "
                     f"[{_fmt(c.get('rank_force'))}] | {_fmt(c.get('heldout_delta_score'))} | "
                     f"{format_p(c.get('lr_p_adjusted'))} | "
                     f"{'yes' if c.get('accepted') else ('no' if 'accepted' in c else 'not refitted')} | "
                     f"{', '.join(c['confusable_partners']) or '—'} |")
    lines.append("")
    for it in res.iterations:
        for r in it.refits:
            if r.reasons:
                lines.append(f"- iteration {it.index}, {r.candidate.effect.name} rejected: {'; '.join(r.reasons)}")
    lines += ["", "## Accepted effects", ""]
    if not d["accepted"]:
        lines.append("None.")
    for a in d["accepted"]:
        lines.append(f"### {a['label']}: {a['title']}")
        term = a.get("term") or {}
        target = term.get("state") or term.get("input") or term.get("output")
        # site effects (the TRMS, the gyro) name their site; role effects name the role and signal they bind to
        where = f"at site `{a['site']}`" if a.get("site") else f"as a {term.get('role', 'role')} term on `{target}`"
        lines.append(f"- equation: `{a['equation']}`, enters {where}: `{a['term']}`")
        lines.append(f"- validation error drop {100 * a['val_drop']:.1f} %, LR test p = {format_p(a['lr_p_adjusted'])}")
        if a.get("kpss_ratio") is not None:
            # reported (a veto only with stationarity_veto): a gain over a wandering residual may be spurious
            still = (" — the residual still wanders like a random walk there; a gain over it may be a spurious "
                     "regression" if a["kpss_ratio"] >= 1 else "")
            lines.append(f"- training residual after the refit: largest KPSS statistic {a['kpss_ratio']:.2g}× its 1 % "
                         f"critical value (on {a['kpss_series']}; ≥ 1 rejects stationarity){still}")
        for p in a["parameters"]:
            iv = p.get("interval95")
            lines.append(f"- {p['name']} = {_fmt(p['value'])} {p['unit']}, 95 % CI "
                         f"{'[' + _fmt(iv[0]) + ', ' + _fmt(iv[1]) + ']' if iv else 'n/a'} (sign: {a['sign']})")
    retests = d.get("retests") or []
    if d.get("initial_additions") or retests:
        lines += ["", "## Earlier additions re-tested after each acceptance", ""]
        if d.get("initial_additions"):
            lines.append(f"Seeded from an earlier run: {', '.join(d['initial_additions'])}.")
            lines.append("")
        if retests:
            lines += ["An earlier addition is kept only if the likelihood-ratio test of the model without it (same "
                      "effective-sample correction and Bonferroni as acceptance) and the validation rule still pass.",
                      "", "| iteration | effect | LR statistic | p (adj.) | validation drop | kept | why dropped |",
                      "|---|---|---|---|---|---|---|"]
            for r in retests:
                lines.append(f"| {r['iteration']} | {r['name']} | {_fmt(r['lr_stat'])} | {format_p(r['lr_p_adjusted'])} | "
                             f"{100 * r['val_drop']:.1f} % | {'yes' if r['kept'] else '**dropped**'} | "
                             f"{'; '.join(r['reasons']) or '—'} |")
        if d.get("dropped"):
            lines += ["", "Dropped: " + ", ".join(f"{x['name']} (iteration {x['iteration']}, LR = {_fmt(x['lr_stat'])}, "
                                                  f"p = {format_p(x['lr_p_adjusted'])})" for x in d["dropped"]) + "."]
    lines += ["", "## Nominal parameters before and after", "", "| parameter | before | after | unit |", "|---|---|---|---|"]
    pb, pa = d["nominal_parameters"]["before"], d["nominal_parameters"]["after"]
    for name, v in pb.items():
        lines.append(f"| {name} | {_fmt(v['value'])} | {_fmt(pa.get(name, {}).get('value'))} | {v['unit']} |")
    nd = d["nominal_parameters"].get("not_determined") or {}
    before, after = list(nd.get("before") or ()), list(nd.get("after") or ())
    notes = [(m, "before and after" if m in after else "before") for m in before]
    notes += [(m, "after") for m in after if m not in before]
    for msg, when in notes:
        lines.append(f"\n**Not determined by the data ({when}):** {msg.rstrip('.')}. The outputs (and so the verdict) "
                     "hardly change along that combination: read the parameters in it off this table only together.")
    lines += ["", "## Residual tests (training, free run)", "",
              "| residual | Ljung–Box Q before | p before | Q after | p after | ACF outside band before/after |",
              "|---|---|---|---|---|---|"]
    rb, ra = d["residual_tests"]["before"], d["residual_tests"]["after"]
    for k, v in rb.items():
        w = ra.get(k, {})
        lines.append(f"| {k} | {_fmt(v['ljung_box_q'])} | {_fmt(v['ljung_box_p'])} | {_fmt(w.get('ljung_box_q'))} | "
                     f"{_fmt(w.get('ljung_box_p'))} | {v['acf_outside']}/{w.get('acf_outside', '—')} |")
    force_it = next((it for it in res.iterations if it.force is not None), None)
    if force_it is not None:
        f = force_it.force
        lines += ["", f"Residual force: λ = {f.lam:.3g} (discrepancy principle, χ²/sample = {f.chi2_per_sample:.3f}), "
                      f"{f.solves} evaluations, {f.wall_time:.1f} s, success: {'yes' if f.success else 'no'}."]
    perf = d["performance"]
    mem = perf.get("peak_memory_mb") or {}
    lines += ["", f"Wall time {res.wall_time:.1f} s = {_fmt(perf.get('ratio_to_nominal_fit'), '.2f')} × the nominal "
                  f"fit ({_fmt(perf.get('nominal_fit_time'), '.1f')} s), {perf['workers']} refit worker(s); peak memory "
                  f"{_fmt(mem.get('process'), '.0f')} MiB (this process), {_fmt(mem.get('largest_worker'), '.0f')} MiB "
                  "(largest worker).", ""]
    return "\n".join(lines)


def plot_force(res: DiscoveryResult, ax=None):
    """ŵ against the key state of the accepted (or top) effect, with the fitted term overlaid; returns the Figure."""
    import matplotlib.pyplot as plt

    it = next((i for i in res.iterations if i.force is not None), None)
    if it is None:
        return None
    force = it.force
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    else:
        fig = ax.figure
    cand = res.accepted[0].candidate if res.accepted else (it.candidates[0] if it.candidates else None)
    _, ang, rate = force.dofs[0]
    key = rate
    if cand is not None and cand.effect.term.get("kind", "").split(".")[0] in ("cable", "stopper"):
        key = ang
    win = res.options.weak_window
    nd = len(force.dofs)
    xstate = np.concatenate([np.repeat(f.x[: f.w.shape[0] * f.interval].reshape(f.w.shape[0], f.interval, -1)
                                       .mean(axis=1)[:, key:key + 1], nd, axis=1).ravel() for f in force.fits])
    xs = weak_blocks(force, xstate, win).reshape(-1, nd)[:, 0]
    ws = weak_blocks(force, force_target(force), win).reshape(-1, nd)[:, 0] * force.w_scale[0]
    ax.plot(xs, ws, ".", ms=4, alpha=0.7, label=f"residual force ŵ ({win}-interval means)")
    if cand is not None and cand.column.size == ws.size * nd:
        term = cand.column.reshape(-1, nd)[:, 0] * force.w_scale[0]
        order = np.argsort(xs)
        ax.plot(xs[order], term[order], "-", lw=1.5, label=f"{cand.effect.name} term (projected regression)")
    ax.set_xlabel(res.nominal_model.state_names[key])
    ax.set_ylabel(f"ŵ on {res.nominal_model.state_names[rate]} [{res.nominal_model.states[rate].unit}/s]")
    ax.legend(fontsize=8)
    return fig


def plot_before_after(res: DiscoveryResult, split: str = "test"):
    """Measured output and the free runs before and after, for every experiment of ``split``."""
    import matplotlib.pyplot as plt

    recs_b = res.before.records.get(split, {}) if res.before is not None else {}
    if not recs_b or res.after is None or split not in res.after.records:
        return None
    names = list(recs_b)
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.4 * len(names)), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        b = recs_b[name]
        a = res.after.records[split][name]
        for j, o in enumerate(b["outputs"]):
            ax.plot(b["t"], b["y"][:, j], "k.", ms=2, label=f"{o} measured")
            ax.plot(b["t"], b["y_sim"][:, j], "-", lw=1, label="before")
            ax.plot(a["t"], a["y_sim"][:, j], "--", lw=1, label="after")
        ax.set_title(f"{split}: {name}", fontsize=9)
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def _undetermined(result) -> list[str]:
    """Messages of the fit's judgement about parameter combinations the data do not (or barely) determine."""
    diag = getattr(result, "diagnostics", None)
    return [f.message for f in (diag.findings if diag is not None else ())
            if f.kind in ("rank_deficient", "poorly_identifiable")]


def write_discovery(folder: Path, res: DiscoveryResult, *, augmented_config: Mapping | None = None,
                    title: str = "Discovery", plots: bool = True) -> dict:
    """Write discovery.json, report.md, figures/ and (if given) augmented.yaml into ``folder``; returns the dict."""
    import yaml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    d = discovery_dict(res)
    (folder / "discovery.json").write_text(json.dumps(d, indent=2, ensure_ascii=False), encoding="utf-8")
    (folder / "report.md").write_text(report_markdown(res, d, title), encoding="utf-8")
    if augmented_config is not None:
        (folder / "augmented.yaml").write_text(yaml.safe_dump(_safe(dict(augmented_config)), sort_keys=False,
                                                              allow_unicode=True), encoding="utf-8")
    if plots:
        import matplotlib.pyplot as plt

        figs = folder / "figures"
        figs.mkdir(exist_ok=True)
        for name, fig in (("residual_force.png", plot_force(res)),
                          ("before_after_test.png", plot_before_after(res, "test")),
                          ("before_after_validation.png", plot_before_after(res, "validation"))):
            if fig is not None:
                fig.savefig(figs / name, dpi=110)
                plt.close(fig)
    return d
