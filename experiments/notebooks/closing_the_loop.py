# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Closing the loop: finding an effect the model does not declare
#
# Synthetic yaw records of the 1-DOF horizontal TRMS (`trms.horizontal`, 50 Hz, σ = 1 mrad) are generated
# with a **cubic cable torque** k₃·α_h³ (effect T2 of the effect library) that the nominal model lacks: the
# nominal structure has only the linear cable and viscous yaw friction. The scenario is the one of the
# discovery benchmark (`benchmarks/discovery/selfgen.py`, `make_scenario`; run by `benchmarks/discovery/run.py`),
# sized so that the missing torque moves the yaw by 10 σ RMS.
#
# The loop (`trms_id.discovery.discover`): nominal fit → residual tests → residual force
# (an interval-constant disturbance fitted by regularised multiple shooting) → candidate effects ranked
# against that force → top candidates re-embedded in the physical model and refitted → accepted only if the
# validation error drops, a likelihood-ratio test is significant, the effect parameter has a finite interval
# inside its bounds and the residuals get whiter. Selection uses validation data only; the test record is
# held out for the before/after numbers below.
#
# **Quick mode** (`TRMS_ID_QUICK=1`): 8 s records instead of 15 s, two candidates refitted, one addition.

# %%
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # headless when run as a script (CI); inline figures in Jupyter
import matplotlib.pyplot as plt
import numpy as np

import trms_id
from benchmarks.discovery.selfgen import SIGMA, discovery_options, estimation_options, make_scenario
from trms_id.discovery import discover
from trms_id.analysis.residuals import autocorrelation
from trms_id.estimation import Experiment
from trms_id.reporting.tables import markdown_table

QUICK = os.environ.get("TRMS_ID_QUICK", "").strip() not in ("", "0")
ROOT = Path(trms_id.__file__).resolve().parent.parent
WORK = Path(tempfile.mkdtemp(prefix="trms_nb_loop_"))
FIGURES = WORK / "figures" if QUICK else ROOT / "experiments" / "notebooks" / "figures"
FIGURES.mkdir(parents=True, exist_ok=True)
RECORD = 8.0 if QUICK else None  # s kept of every record (None: the whole 15 s)
print(f"quick mode: {QUICK}; figures in {FIGURES}")

# %% [markdown]
# ## The data and the undeclared effect

# %%
scenario = make_scenario("T2", strength=10.0, seed=0)
k3_true = scenario.truth["theta"]
print(f"scenario {scenario.name}: true k3 = {k3_true:.4g} N·m/rad³ (undeclared); noise σ = {SIGMA:g} rad")
print("nominal structure:", scenario.spec.to_dict())


def shorten(exp: Experiment, duration: float | None) -> Experiment:
    """The first ``duration`` seconds of an experiment (all of it for None)."""
    if duration is None:
        return exp
    n = int(round(duration / (exp.t[1] - exp.t[0]))) + 1
    return Experiment(exp.name, exp.t[:n], exp.u[:n], exp.y[:n], exp.outputs, dict(exp.x0), exp.x0_free)


splits = {split: [shorten(e, RECORD) for e in exps] for split, exps in scenario.splits.items()}
fig, axes = plt.subplots(2, 1, figsize=(9, 4.5), sharex=True, layout="constrained")
for split, exps in splits.items():
    for e in exps:
        axes[0].plot(e.t, e.u[:, 0], lw=0.8, label=f"{split}: {e.name}")
        axes[1].plot(e.t, e.y[:, 0], lw=0.8)
axes[0].set_ylabel("u_h [V]")
axes[1].set_ylabel("α_h [rad]")
axes[1].set_xlabel("t [s]")
axes[0].legend(fontsize="x-small", ncol=4)
for ax in axes:
    ax.grid(alpha=0.3)
fig.savefig(FIGURES / "loop_data.png", dpi=80)

# %% [markdown]
# ## Run the discovery loop

# %%
options = discovery_options()
if QUICK:
    options = replace(options, top_k=2, max_additions=1)
result = discover(scenario.spec, scenario.parameters, splits, estimation_options(), options)
print(f"verdict: {result.verdict}; found: {', '.join(result.found) or 'nothing'}; "
      f"{result.wall_time:.1f} s, {len(result.iterations)} iteration(s)")
first = result.iterations[0]

# %% [markdown]
# ## The residual before: not white
#
# Free-run residual of the nominal fit on the training records, its autocorrelation against the 99 %
# whiteness band, and the p-values of the residual tests (autocorrelation band count, Ljung–Box,
# cross-correlation with the input, noise floor). The nominal fit is the best the declared structure can
# do, and the structure in its residual is what the loop has to explain.

# %%
rows = []
for key, tests in first.tests.items():
    p = tests.p_values
    rows.append([key, tests.mse, tests.ljung_box_q, *(p.get(k, float("nan")) for k in
                                                     ("acf_band", "ljung_box", "xcorr[u_h]", "noise_floor"))])
print(markdown_table(["residual", "MSE (rad²)", "Ljung–Box Q", "p acf", "p Ljung–Box", "p xcorr(u_h)",
                      "p noise floor"], rows))
print("detection:", first.detection)

train = result.before.records["train"]
fig, axes = plt.subplots(len(train), 2, figsize=(11, 2.6 * len(train)), squeeze=False, layout="constrained")
for i, (name, rec) in enumerate(train.items()):
    e = (rec["y"] - rec["y_sim"])[:, 0]
    after = result.after.records["train"][name]
    axes[i, 0].plot(rec["t"], e, lw=0.7, color="C3", label="nominal")
    axes[i, 0].plot(after["t"], (after["y"] - after["y_sim"])[:, 0], lw=0.7, color="C2", label="after discovery")
    axes[i, 0].set_ylabel(f"{name}: residual [rad]")
    axes[i, 0].legend(fontsize="x-small")
    lags = options.lags
    band = first.tests[f"{name}/alpha_h"].band
    axes[i, 1].stem(np.arange(lags + 1), autocorrelation(e, lags), basefmt=" ")
    axes[i, 1].axhspan(-band, band, color="0.85")
    axes[i, 1].set_ylabel("autocorrelation (nominal)")
    for ax in axes[i]:
        ax.grid(alpha=0.3)
axes[-1, 0].set_xlabel("t [s]")
axes[-1, 1].set_xlabel("lag [samples]")
fig.savefig(FIGURES / "loop_residual_before.png", dpi=80)

# %% [markdown]
# ## Residual force against the state
#
# The residual force is the interval-constant disturbance ŵ (rad/s², added to the yaw acceleration) that
# makes the nominal model reproduce the data. Plotted against the smoothed yaw angle it shows the shape of
# what is missing — here an odd, cubic-looking dependence on α_h and none on the rate. The curve is the
# accepted term itself: the yaw acceleration of the final model minus that of the same model with the new
# effect parameter set to zero, evaluated at the same states. The nominal fit has already bent its linear
# cable stiffness towards the missing cubic, so ŵ is the cubic *minus* that compensation; at 10 σ the force
# is weak next to its noise, which is why the ranking also uses an output-space score statistic.

# %%
force = first.force
if force is None:
    print("no residual force: the nominal residuals passed every test")
else:
    model0 = result.nominal_model
    ia, ir = force.dofs[0][1], force.dofs[0][2]
    ang, rate, w = [], [], []
    for fit in force.fits:
        M = fit.interval
        mid = np.arange(fit.w.shape[0]) * M + M // 2
        ang.append(fit.x[mid, ia])
        rate.append(fit.x[mid, ir])
        w.append(fit.w[:, 0])
    ang, rate, w = map(np.concatenate, (ang, rate, w))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), layout="constrained")
    axes[0].scatter(ang, w, s=6, alpha=0.6, label="residual force ŵ")
    axes[1].scatter(rate, w, s=6, alpha=0.6)
    # per-interval ŵ carries the noise the regularisation lets through: bin means with standard errors show
    # the systematic part
    for ax, s in ((axes[0], ang), (axes[1], rate)):
        edges = np.quantile(s, np.linspace(0, 1, 9))
        idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, 7)
        mids = [s[idx == k].mean() for k in range(8)]
        means = [w[idx == k].mean() for k in range(8)]
        sems = [w[idx == k].std(ddof=1) / np.sqrt(max((idx == k).sum(), 1)) for k in range(8)]
        ax.errorbar(mids, means, yerr=sems, fmt="o-", color="k", ms=4, lw=1, label="bin mean ± s.e.")
    if result.accepted:
        acc = result.accepted[0]
        fm, P1 = result.final_model, result.final_result.parameters
        p_on = P1.values
        p_off = P1.with_values({n: 0.0 for n in acc.candidate.parameters}).values
        fit = force.fits[0]
        X = fit.x.T
        U = fit.u.T
        Z = np.zeros((fm.nz, X.shape[1]))
        f = fm.f_ode.map(X.shape[1])
        rhs_state = fm.state_names.index(model0.state_names[ir])
        term = (np.array(f(X, Z, U, np.tile(p_on[:, None], X.shape[1])))
                - np.array(f(X, Z, U, np.tile(p_off[:, None], X.shape[1]))))[rhs_state]
        order = np.argsort(fit.x[:, ia])
        axes[0].plot(fit.x[order, ia], term[order], color="C3", lw=2,
                     label=f"accepted term {acc.candidate.effect.name}")
    axes[0].set_xlabel("α_h [rad]")
    axes[1].set_xlabel("Ω_h [rad/s]")
    axes[0].set_ylabel("yaw acceleration [rad/s²]")
    axes[0].legend(fontsize="small")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.savefig(FIGURES / "loop_force_vs_state.png", dpi=80)
    print(f"regularisation λ = {force.lam:.3g}, χ²/sample of the disturbed fit {force.chi2_per_sample:.3g}")

# %% [markdown]
# ## The candidates and the discovered term
#
# Candidates are ranked by how much of the projected residual force (and of the output-space score) each
# library effect explains; the top ones are refitted as physics, and the acceptance rules decide.

# %%
rows = [[c.effect.name, c.effect.title, "decoy" if c.effect.decoy else "", c.partial_r2, c.score]
        for c in first.candidates]
print(markdown_table(["effect", "description", "", "partial R² (force)", "score statistic"], rows))
rows = [[r.candidate.effect.name, "yes" if r.accepted else "no", f"{100 * r.val_drop:.1f} %", r.lr_p_adjusted,
         "; ".join(r.reasons) or "—"] for r in first.refits]
print(markdown_table(["refitted", "accepted", "validation drop", "LR p (Bonferroni)", "why not"], rows))
for acc in result.accepted:
    for est in acc.effect_estimates():
        lo, hi = est["interval95"] or (float("nan"), float("nan"))
        print(f"discovered {acc.candidate.effect.name}: {est['name']} = {est['value']:.4g} ± {est['stderr']:.2g} "
              f"{est['unit']} (95 % [{lo:.4g}, {hi:.4g}]); true value {k3_true:.4g}")
print("final structure:", result.final_spec.to_dict())

# %% [markdown]
# ## Before and after on held-out data
#
# Free-run MSE of the nominal and the augmented model on each split. The test record was never used for a
# decision; the noise floor is σ² = 1e-6 rad².

# %%
rows = []
for split in ("train", "validation", "test"):
    b, a = result.before.mse(split), result.after.mse(split)
    rows.append([split, b.get("alpha_h", float("nan")), a.get("alpha_h", float("nan"))])
print(markdown_table(["split", "MSE before (rad²)", "MSE after (rad²)"], rows))
print(f"noise floor σ² = {SIGMA ** 2:.3g} rad²")

test_name, rec_b = next(iter(result.before.records["test"].items()))
rec_a = result.after.records["test"][test_name]
fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True, layout="constrained")
axes[0].plot(rec_b["t"], rec_b["y"][:, 0], color="0.2", lw=1.2, label="measured (held out)")
axes[0].plot(rec_b["t"], rec_b["y_sim"][:, 0], color="C3", lw=0.9, label="nominal model")
axes[0].plot(rec_a["t"], rec_a["y_sim"][:, 0], color="C2", lw=0.9, ls="--", label="after discovery")
axes[0].set_ylabel("α_h [rad]")
axes[0].legend(fontsize="small")
axes[1].plot(rec_b["t"], (rec_b["y"] - rec_b["y_sim"])[:, 0], color="C3", lw=0.7, label="nominal")
axes[1].plot(rec_a["t"], (rec_a["y"] - rec_a["y_sim"])[:, 0], color="C2", lw=0.7, label="after")
axes[1].set_ylabel("residual [rad]")
axes[1].set_xlabel("t [s]")
for ax in axes:
    ax.grid(alpha=0.3)
fig.savefig(FIGURES / "loop_before_after.png", dpi=80)

# %% [markdown]
# With the full records (committed figures) the loop names T2 first, accepts it, recovers k₃ within a
# fraction of a percent and brings the held-out error down to the noise floor; the second iteration finds
# the residuals white and stops. Decoys (a constant bias torque, quadratic drag) and the physically
# confusable yaw stop (T7h) are refitted too and lose on validation error.
