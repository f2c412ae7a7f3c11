"""Level and power of discover's likelihood-ratio test on coloured residuals (issue 13 item 2).

    nice -n 5 python benchmarks/discovery_level.py --workers 1   # full: 500 nulls per target row; writes .json/.md
    python benchmarks/discovery_level.py --quick --workers 1     # CI: the full run's first 10 nulls per target row
                                                                  # and 5 + 3 power runs on white noise
    python benchmarks/discovery_level.py --runs 200 --workers 2 --out /tmp/level

Each Monte-Carlo run is a real nested pair of fits with the project's estimator
(``trms_id.estimation.estimate``, multiple shooting, IPOPT) on one 750-sample record:

* **case** — ``trms.horizontal`` (1-DOF yaw, 50 Hz, 15 s), viscous yaw friction, the tail input a 5 V sine at
  0.2 Hz; free: k_fhp, b_h, k_cable and the initial yaw angle (the discovery benchmark's nominal structure);
* **null** — the data come from the nominal model; the alternative adds the odd cubic cable torque k₃·α_h³
  (``cable.cubic``, k₃ free in ±1, two-sided, so the white-noise reference χ²₁ is exact, not the
  ½χ²₀ + ½χ²₁ of a one-sided bound that would make any test look conservative);
* **power** — the truth contains the cubic cable at strength s = RMS(y_with − y_without)/σ = 3 (σ = 1e-3 rad,
  on the clean record), the same k₃ in every noise row;
* **noise rows** (σ = 1e-3 rad, ``trms_id.data.noise``): white σ; AR(1) σ, φ = 0.9; 0.5σ white + AR(1) σ,
  φ = 0.9; 0.5σ white + AR(1) σ, φ = 0.995 (correlation time 200 samples, a quarter of the record); slow drift
  = σ white + a sine of amplitude 2σ and period 60 s (four record lengths) with a random phase; random walk =
  σ white + a random walk of 2σ over the record.

The nominal is fitted from the truth (the loop's "nominal at its best"); the alternative from the nominal's
optimum with k₃ = 0. When the alternative gains anything that could be significant (white LR p < α) the
nominal is refitted from the alternative's optimum with k₃ removed and the better nominal kept, so that an
escape from a local optimum is not counted against the statistic (every statistic below is at most the
white LR). Each run stores both training residuals; every statistic of the tables is computed from the same
stored runs, so the sensitivity table compares methods on identical fits. The level is the rejection rate at
nominal α = 1 % with a Clopper–Pearson 95 % interval; the target is ≤ 2 % in every row.
The Ljung–Box part reports, per row, how often the LR test rejects and how often it rejects *and* the
Ljung–Box Q of the training residual falls (the veto rule of discover before issue 13), plus a real input
delay (truth: a 2-sample, 0.04 s transport delay of the tail input, s = 2.7; candidate: the first-order
thrust lag with τ = 0.04 s, its lever κ ∈ [0, 1] m free).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # two worker processes on two cores: one BLAS thread each
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from scipy import stats

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:  # this checkout's trms_id, not whichever one is installed
    sys.path.insert(0, str(ROOT))

SIGMA = 1e-3  # rad, the noise scale of every row (the undeclared-effect benchmark's default)
DT = 0.02  # s
N = 750  # samples
ALPHA = 0.01
STRENGTH = 3.0
STRONG = 10.0  # a strong effect: a statistic whose variance comes from the null residual must not lose it
INPUT = {"type": "sine", "amplitude": 5.0, "frequency": 0.2}
FIXED = ("J_tr", "B_tr", "k_th", "k_fhn")
DELAY_SAMPLES = 2  # truth of the Ljung–Box case: 0.04 s tail-input delay (s = 2.7 on the clean record)

#: noise rows: name -> (trms_id.data.noise settings of alpha_h, description)
ROWS: dict[str, tuple[dict, str]] = {
    "white": ({"sigma": SIGMA}, "white, σ"),
    "ar1_0.9": ({"ar1_sigma": SIGMA, "ar1_phi": 0.9}, "AR(1) φ = 0.9, σ"),
    "mix_0.9": ({"sigma": 0.5 * SIGMA, "ar1_sigma": SIGMA, "ar1_phi": 0.9}, "0.5σ white + AR(1) φ = 0.9, σ"),
    "mix_0.995": ({"sigma": 0.5 * SIGMA, "ar1_sigma": SIGMA, "ar1_phi": 0.995},
                  "0.5σ white + AR(1) φ = 0.995, σ"),
    "drift": ({"sigma": SIGMA, "drift_amplitude": 2 * SIGMA, "drift_period": 60.0},
              "σ white + sine drift 2σ, period 60 s, random phase"),
    "walk": ({"sigma": SIGMA, "walk_sigma": 2 * SIGMA / math.sqrt(N * DT)},
             "σ white + random walk (2σ RMS step over the record)"),
}
TARGET_ROWS = ("white", "ar1_0.9", "mix_0.995", "drift")  # the issue's target rows (≤ 2 % each)

#: runs per (row, kind). The four target rows keep ≥ 500 nulls; on this 2-core machine shared with other jobs
#: (≈ 1 s per nested pair of fits, one worker) the non-target rows, the power rows and the delay case are cut to fit
#: ~70 min (they were 500 / 150 / 30 / 100 in the plan).
FULL = {"null": 500, "power": 100, "strong": 30, "delay": 50}
FULL_OTHER_ROWS = {"null": 100, "power": 30, "strong": 10}  # mix_0.9 and walk: not target rows
#: --quick (CI, < 2 min): the first seeds of the full run, so every p-value must equal the committed one.
QUICK = {"null": 10, "power": 5, "strong": 3, "delay": 0}
QUICK_ROWS = TARGET_ROWS  # --quick: the target rows' nulls, power on white only
#: seed bases per kind. The statistic was designed on development runs with seeds 1000+ (null), 5000+ (power),
#: 7000+ (strong), 9000+ (delay); the committed numbers use these fresh seeds, never looked at before.
SEEDS = {"null": 21000, "power": 25000, "strong": 27000, "delay": 29000}
ADJUSTED = ALPHA / 20  # a family of 20 scored columns (discover scores 17–37 on the TRMS/gyro cases)
#: the held-out record of a run: the run's seed plus this (noise independent of the training record's)
VALIDATION_SEED_OFFSET = 500_000
MIN_IMPROVEMENT = 0.05  # discover's rule (b): the held-out score must drop by 5 % (DiscoveryOptions.min_improvement)


# --- one Monte-Carlo run (worker side) -------------------------------------------------------------

_CACHE: dict[str, Any] = {}


def _setup() -> dict:
    """Models, parameter sets and options, built once per worker process."""
    if _CACHE:
        return _CACHE
    from trms_id.analysis.discovery import ModelSpec
    from trms_id.data.inputs import generate
    from trms_id.estimation import EstimationOptions
    from trms_id.integrators import IntegratorOptions

    integ = IntegratorOptions(method="rk4", substeps=2)
    nominal = ModelSpec("trms.horizontal", terms={"friction_yaw": {"kind": "viscous", "b": 0.01}})
    cubic = nominal.with_added({"kind": "cable.cubic", "at": "cable"})
    lag = nominal.with_added({"kind": "delay.thrust_lag", "at": "yaw", "tau": DELAY_SAMPLES * DT})
    m0, m_cubic, m_lag = nominal.build(), cubic.build(), lag.build()
    P0 = m0.parameters
    for n in FIXED:
        P0 = P0.updated(n, vary=False)
    t = np.arange(N) * DT
    u = generate(INPUT, t, "u_h")
    est = EstimationOptions(shooting_interval=10, integrator=integ, noise_sigma={"alpha_h": SIGMA}, max_iter=100,
                            threads=1)
    _CACHE.update(integ=integ, m0=m0, alts={"cubic": m_cubic, "lag": m_lag}, P0=P0, t=t, u=u, est=est)
    _CACHE["k3"] = _size_cubic(STRENGTH)
    _CACHE["k3_strong"] = _size_cubic(STRONG)
    return _CACHE


def _synthetic(model, params: Mapping[str, float], delay: int = 0, noise: Mapping | None = None,
               seed: int = 0) -> np.ndarray:
    """The measured yaw angle from ``make_synthetic`` (the tail input delayed by ``delay`` samples in the truth)."""
    from trms_id.data.synthetic import make_synthetic

    c = _CACHE
    u = np.r_[np.zeros(delay), c["u"][: N - delay]] if delay else c["u"]
    ds = make_synthetic(model, inputs={"u_h": u}, true_params=dict(params), noise=None if noise is None else
                        {"alpha_h": dict(noise)}, seed=seed, duration=c["t"][-1], dt=DT, integrator=c["integ"])
    y = np.asarray(ds["alpha_h"], dtype=float)
    if y.size != N:
        raise RuntimeError(f"make_synthetic returned {y.size} samples, expected {N}")
    return y


def _size_cubic(s: float) -> float:
    """k₃ giving strength s on the clean record (secant steps on log k₃)."""
    c = _CACHE
    base = _synthetic(c["m0"], {})
    k3 = 1e-4
    for _ in range(8):
        si = float(np.sqrt(np.mean((_synthetic(c["alts"]["cubic"], {"k3_cable": k3}) - base) ** 2)) / SIGMA)
        if abs(si / s - 1.0) < 1e-3:
            break
        k3 *= s / si
    return float(k3)


def _params_for(model, start, extra: Mapping[str, float]):
    P = model.parameters
    for p in start:
        if p.name in P:
            P = P.updated(p.name, value=p.value, vary=p.vary)
    for name, v in extra.items():
        P = P.updated(name, value=v)
    return P


def _residual(model, res, exp) -> np.ndarray:
    from trms_id.estimation import free_run

    try:
        sim = free_run(model, exp, res.parameters, dict(res.experiments[0].x0), _CACHE["integ"])
        return (exp.y[:, 0] - np.asarray(sim["alpha_h"])) / SIGMA
    except Exception:  # noqa: BLE001 — a diverging free run is an infinitely bad fit, recorded as NaN
        return np.full(exp.y.shape[0], np.nan)


def run_one(job: tuple[str, str, int]) -> dict:
    """One nested pair of fits: job = (noise row, kind ∈ null|power|delay, seed) → residuals and fit facts."""
    from trms_id.analysis.residuals import residual_tests
    from trms_id.estimation import Experiment, estimate

    row, kind, seed = job
    c = _setup()
    t0 = time.perf_counter()
    m0 = c["m0"]
    truth, params, delay, alt = {"null": (m0, {}, 0, "cubic"),
                                 "power": (c["alts"]["cubic"], {"k3_cable": c["k3"]}, 0, "cubic"),
                                 "strong": (c["alts"]["cubic"], {"k3_cable": c["k3_strong"]}, 0, "cubic"),
                                 "delay": (m0, {}, DELAY_SAMPLES, "lag")}[kind]
    yn = _synthetic(truth, params, delay, ROWS[row][0], seed)
    exp = Experiment("train", c["t"], c["u"][:, None], yn[:, None], ("alpha_h",),
                     {"alpha_h": float(yn[0]), "omega_h": 0.0, "omega_t": 0.0}, ("alpha_h",))
    r0 = estimate(m0, [exp], c["P0"], c["est"])
    ma = c["alts"][alt]
    new = [p.name for p in ma.parameters if p.name not in m0.parameters]
    r1 = estimate(ma, [exp], _params_for(ma, r0.parameters, {n: 0.0 for n in new}), c["est"])
    e0, e1 = _residual(m0, r0, exp), _residual(ma, r1, exp)
    null_refit = False
    rss0, rss1 = float(np.sum(e0 ** 2)), float(np.sum(e1 ** 2))
    if math.isfinite(rss1) and rss1 > 0 and (not math.isfinite(rss0)
                                             or stats.chi2.sf(N * math.log(rss0 / rss1), len(new)) < ALPHA):
        # The nominal refitted from the alternative's optimum without the effect: the best nominal by any route.
        x0 = {k: v for k, v in r1.experiments[0].x0.items() if k in m0.state_names}
        exp_b = Experiment("train", exp.t, exp.u, exp.y, exp.outputs, x0, ("alpha_h",))
        rb = estimate(m0, [exp_b], _params_for(m0, r1.parameters, {}), c["est"])
        eb = _residual(m0, rb, exp_b)
        if np.all(np.isfinite(eb)) and float(np.sum(eb ** 2)) < rss0 * (1 - 1e-9):
            e0, r0, null_refit = eb, rb, True
    q = [float(residual_tests(e * SIGMA).ljung_box_q) if np.all(np.isfinite(e)) else math.inf for e in (e0, e1)]
    # discover's held-out rule on a second record of the same experiment (independent noise, the same truth),
    # scored the way discover scores it: free run with the held-out initial state fitted (evaluate_splits)
    yv = _synthetic(truth, params, delay, ROWS[row][0], seed + VALIDATION_SEED_OFFSET)
    exp_v = Experiment("validation", c["t"], c["u"][:, None], yv[:, None], ("alpha_h",),
                       {"alpha_h": float(yv[0]), "omega_h": 0.0, "omega_t": 0.0}, ("alpha_h",))
    (v0, ev0), (v1, ev1) = _heldout_score(m0, r0, exp_v), _heldout_score(ma, r1, exp_v)
    return {"row": row, "kind": kind, "seed": seed, "e0": e0.astype(np.float64), "e1": e1.astype(np.float64),
            "df": len(new), "success0": bool(r0.success), "success1": bool(r1.success), "null_refit": null_refit,
            "effect": float(r1.parameters[new[0]].value), "q0": q[0], "q1": q[1], "v0": v0, "v1": v1,
            "ev0": ev0, "ev1": ev1,
            "wall": time.perf_counter() - t0}


def _heldout_score(model, res, exp) -> tuple[float, np.ndarray]:
    """(Σ MSE/σ², residual/σ) of the free run on a held-out record, initial state fitted (discover's validation
    score and the residual it is computed from)."""
    from trms_id.discovery.evaluation import evaluate_splits, normalised_residuals

    nan = np.full(exp.y.shape[0], np.nan)
    try:
        ev = evaluate_splits(model, res.parameters, {"validation": [exp]}, None, _CACHE["est"])
        v = float(ev.score("validation", {"alpha_h": SIGMA}))
        e = normalised_residuals(ev, "validation", {"alpha_h": SIGMA})[exp.name][:, 0]
    except Exception:  # noqa: BLE001 — a held-out run that cannot be evaluated is infinitely bad
        return math.inf, nan
    return (v, e.astype(np.float64)) if math.isfinite(v) else (math.inf, nan)


# --- statistics on stored runs ---------------------------------------------------------------------

def _lag1_statistic(e0: np.ndarray, e1: np.ndarray) -> float:
    """discover's LR statistic before issue 13: N·(1 − ρ₁)/(1 + ρ₁)·log(RSS₀/RSS₁), ρ₁ clipped to [0, 0.99]."""
    x = e1 - e1.mean()
    rho = float(np.clip(np.dot(x[:-1], x[1:]) / np.dot(x, x), 0.0, 0.99))
    return x.size * (1 - rho) / (1 + rho) * math.log(np.sum(e0 ** 2) / np.sum(e1 ** 2))


def p_value(run: Mapping, config: Mapping[str, Any]) -> float:
    """p-value of one stored run under one statistic configuration (``{"lag1": True}`` or lr_test options)."""
    from trms_id.analysis.statistics import lr_test

    e0, e1 = run["e0"], run["e1"]
    if not (np.all(np.isfinite(e0)) and np.all(np.isfinite(e1))):
        return 1.0 if not np.all(np.isfinite(e1)) else 0.0
    if config.get("lag1"):
        s = _lag1_statistic(e0, e1)
        return float(stats.chi2.sf(s, run["df"])) if s > 0 else 1.0
    return lr_test({"train": e0}, {"train": e1}, run["df"], **config).p


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def heldout_drop(run: Mapping) -> float:
    """Relative drop of the held-out score from the nominal to the alternative (discover's rule (b))."""
    v0, v1 = run.get("v0", math.inf), run.get("v1", math.inf)
    if not (math.isfinite(v0) and v0 > 0 and math.isfinite(v1)):
        return -math.inf if not math.isfinite(v1) else 0.0
    return 1.0 - v1 / v0


def heldout_lr_p(run: Mapping) -> float:
    """p-value of the default LR statistic on the held-out residuals (nominal vs alternative, nothing refitted):
    one-sided by construction (a held-out residual sum that grows gives statistic ≤ 0, p = 1)."""
    from trms_id.analysis.statistics import lr_test

    e0, e1 = run.get("ev0"), run.get("ev1")
    if e0 is None or not np.all(np.isfinite(e1)):
        return 1.0
    if not np.all(np.isfinite(e0)):
        return 0.0
    return lr_test({"v": e0}, {"v": e1}, run["df"], **default_config()).p


#: decision variants evaluated on the same runs: label -> (run, training LR p) -> the decision's p-value
DECISIONS: tuple[tuple[str, Any], ...] = (
    ("LR test and held-out drop ≥ 5 % (discover)", lambda r, p: decision_p(r, p)),
    ("LR test and held-out drop ≥ 2 %", lambda r, p: p if heldout_drop(r) >= 0.02 else 1.0),
    ("LR test and any held-out drop", lambda r, p: p if heldout_drop(r) > 0.0 else 1.0),
    ("LR test and held-out LR test", lambda r, p: max(p, heldout_lr_p(r))),
    ("held-out LR test alone", lambda r, p: heldout_lr_p(r)),
    ("LR test, held-out LR test and held-out drop ≥ 2 %",
     lambda r, p: max(p, heldout_lr_p(r)) if heldout_drop(r) >= 0.02 else 1.0),
)


def decision_p(run: Mapping, p: float) -> float:
    """The LR p-value where the held-out rule also passes, 1 where it fails: a rejection of this at level a is
    discover's acceptance of the effect at level a (rules (b) and (c); the alternative's parameter interval,
    rule (d), is not modelled here, so the decision's level is at most this)."""
    return p if heldout_drop(run) >= MIN_IMPROVEMENT else 1.0


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact two-sided binomial interval of a proportion k/n."""
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def rate(ps: list[float], alpha: float = ALPHA) -> dict:
    k, n = int(sum(p < alpha for p in ps)), len(ps)
    lo, hi = clopper_pearson(k, n)
    return {"rejections": k, "runs": n, "rate": k / n if n else float("nan"), "ci95": [lo, hi]}


def default_config() -> dict:
    from trms_id.analysis.statistics import AcceptanceThresholds

    return AcceptanceThresholds().lr_options()


#: sensitivity table: label -> lr_test options (or the pre-issue-13 lag-1 statistic)
SENSITIVITY: tuple[tuple[str, dict], ...] = (
    ("lag-1 AR(1) ESS, χ² (before issue 13)", {"lag1": True}),
    ("no correction (white), χ²", {"basis": "alternative", "method": "newey_west", "bandwidth_rule": 0,
                                  "reference": "chi2"}),
    ("alternative · prewhiten AR(AIC), F (default)", {"basis": "alternative", "method": "prewhiten"}),
    ("alternative · prewhiten AR(AIC), χ²", {"basis": "alternative", "method": "prewhiten", "reference": "chi2"}),
    ("alternative · prewhiten AR(1), F", {"basis": "alternative", "method": "prewhiten", "order": 1}),
    ("alternative · prewhiten AR(3), F", {"basis": "alternative", "method": "prewhiten", "order": 3}),
    ("alternative · prewhiten AR(10), F", {"basis": "alternative", "method": "prewhiten", "order": 10}),
    ("alternative · Newey–West, NW94 bandwidth, F", {"basis": "alternative", "method": "newey_west",
                                                     "bandwidth_rule": "nw1994"}),
    ("alternative · Newey–West, Andrews bandwidth, F", {"basis": "alternative", "method": "newey_west"}),
    ("alternative · Newey–West, L = 75 (N/10), F", {"basis": "alternative", "method": "newey_west",
                                                    "bandwidth_rule": 75}),
    ("alternative · batch means, 5 batches, F", {"basis": "alternative", "method": "batch_means", "batches": 5}),
    ("alternative · batch means, 10 batches, F", {"basis": "alternative", "method": "batch_means", "batches": 10}),
    ("alternative · batch means, 30 batches, F", {"basis": "alternative", "method": "batch_means", "batches": 30}),
    ("restored at q(1 %) · prewhiten AR(AIC), F", {"basis": "restored", "restore_alpha": 1e-2}),
    ("restored at q(0.1 %) · prewhiten AR(AIC), F", {"basis": "restored", "restore_alpha": 1e-3}),
    ("null residual · prewhiten AR(AIC), F", {"basis": "null", "method": "prewhiten"}),
    ("score · prewhiten AR(AIC), F", {"basis": "score", "method": "prewhiten"}),
    ("score · batch means, 5 batches, F", {"basis": "score", "method": "batch_means", "batches": 5}),
    ("direction · AR(AIC) spectrum along the fitted change, F", {"basis": "direction"}),
    ("direction · AR(AIC) spectrum along the fitted change, χ²", {"basis": "direction", "reference": "chi2"}),
    ("direction · AR(3) spectrum along the fitted change, F", {"basis": "direction", "order": 3}),
    ("direction · AR(10) spectrum along the fitted change, F", {"basis": "direction", "order": 10}),
)


def evaluate(runs: list[dict], sensitivity: bool = True) -> dict:
    """Level, power, sensitivity and Ljung–Box tables from stored runs."""
    by: dict[tuple[str, str], list[dict]] = {}
    for r in runs:
        by.setdefault((r["row"], r["kind"]), []).append(r)
    for v in by.values():
        v.sort(key=lambda r: r["seed"])
    cfg = default_config()
    out: dict[str, Any] = {"default": cfg, "level": {}, "power": {}, "power_strong": {}, "delay": {}, "ljung_box": {},
                           "sensitivity": {}, "fits": {}}
    for (row, kind), rs in sorted(by.items()):
        ps = [p_value(r, cfg) for r in rs]
        rej = [p < ALPHA for p in ps]
        veto = [a and r["q1"] < r["q0"] for a, r in zip(rej, rs)]
        key = {"null": "level", "power": "power", "strong": "power_strong", "delay": "delay"}[kind]
        out.setdefault(key, {})[row] = {**rate(ps), "adjusted": rate(ps, ADJUSTED),
                                        "first_seeds": _first_seeds(rs, ps)}
        if all("v0" in r for r in rs):
            dp = [decision_p(r, p) for r, p in zip(rs, ps)]
            out.setdefault("decision", {}).setdefault(key, {})[row] = {
                **rate(dp), "adjusted": rate(dp, ADJUSTED),
                "heldout_passes": int(sum(heldout_drop(r) >= MIN_IMPROVEMENT for r in rs)),
                "first_seeds": {"p": [float(x) for x in dp[:QUICK[kind]]],
                                "v0": [_finite_or_none(r["v0"]) for r in rs[:QUICK[kind]]],
                                "v1": [_finite_or_none(r["v1"]) for r in rs[:QUICK[kind]]]}}
            if sensitivity and kind in ("null", "power", "strong") and all("ev0" in r for r in rs):
                for label, rule in DECISIONS:
                    out.setdefault("decision_sensitivity", {}).setdefault(label, {})[f"{row}/{kind}"] = \
                        rate([rule(r, p) for r, p in zip(rs, ps)])
        if kind == "null":
            out.setdefault("n_eff", {})[row] = {"estimated_median": _median_n_eff(rs, cfg),
                                                "true": true_n_eff(ROWS[row][0])}
        out["ljung_box"][f"{row}/{kind}"] = {"lr_rejects": int(sum(rej)), "lr_and_q_falls": int(sum(veto)),
                                             "q_falls": int(sum(r["q1"] < r["q0"] for r in rs)), "runs": len(rs)}
        out["fits"][f"{row}/{kind}"] = {
            "runs": len(rs), "nominal_failed": int(sum(not r["success0"] for r in rs)),
            "alternative_failed": int(sum(not r["success1"] for r in rs)),
            "null_refit_better": int(sum(r["null_refit"] for r in rs)),
            "wall_time_mean_s": float(np.mean([r["wall"] for r in rs]))}
        if sensitivity and kind in ("null", "power", "strong"):
            for label, c in SENSITIVITY:
                out["sensitivity"].setdefault(label, {"options": c})[f"{row}/{kind}"] = rate([p_value(r, c) for r in rs])
    return out


def true_n_eff(noise: Mapping[str, float]) -> float | None:
    """N·γ(0)/σ²_LR of a stationary white + AR(1) row (None for the drift rows, which have no long-run variance)."""
    if noise.get("drift_amplitude") or noise.get("walk_sigma"):
        return None
    w, a, phi = noise.get("sigma", 0.0) ** 2, noise.get("ar1_sigma", 0.0) ** 2, noise.get("ar1_phi", 0.0)
    return float(N * (w + a) / (w + a * (1 + phi) / (1 - phi)))


def _median_n_eff(rs: list[dict], cfg: Mapping[str, Any]) -> float | None:
    """Median effective sample size the default statistic estimated on these runs."""
    from trms_id.analysis.statistics import lr_test

    vals = [lr_test({"train": r["e0"]}, {"train": r["e1"]}, r["df"], **cfg).n_eff for r in rs
            if np.all(np.isfinite(r["e0"])) and np.all(np.isfinite(r["e1"]))]
    return float(np.median(vals)) if vals else None


def _first_seeds(rs: list[dict], ps: list[float]) -> dict:
    """The first QUICK seeds of a case (what --quick reruns): their seeds, white LR and default p-values, so that
    CI can check the rerun run by run, not only by count."""
    n = min(QUICK[rs[0]["kind"]] if rs else 0, len(rs))
    return {"runs": n, "rejections": int(sum(p < ALPHA for p in ps[:n])), "seeds": [int(r["seed"]) for r in rs[:n]],
            "p": [float(p) for p in ps[:n]], "lr_white": [_lr_white(r) for r in rs[:n]]}


def _lr_white(run: Mapping) -> float | None:
    """N·log(RSS₀/RSS₁) of a stored run (None when a fit diverged): a fingerprint of the two fits themselves."""
    rss0, rss1 = float(np.sum(run["e0"] ** 2)), float(np.sum(run["e1"] ** 2))
    if not (math.isfinite(rss0) and math.isfinite(rss1) and rss0 > 0 and rss1 > 0):
        return None
    return float(run["e0"].size * math.log(rss0 / rss1))


# --- driver ----------------------------------------------------------------------------------------

def jobs(counts: Mapping[str, int], quick: bool = False,
         other: Mapping[str, int] | None = None) -> list[tuple[str, str, int]]:
    """The Monte-Carlo jobs (row, kind, seed), target-row nulls first and interleaved across rows, so that a run
    cut short still has equal counts on every target row; ``other`` overrides the counts of non-target rows."""
    other = counts if other is None else other
    rows = [r for r in ROWS if not quick or r in QUICK_ROWS]
    out = [(row, "null", SEEDS["null"] + i) for i in range(counts["null"]) for row in TARGET_ROWS if row in rows]
    for row in TARGET_ROWS:
        for kind in ("power", "strong"):
            if quick and row != "white":
                continue
            out += [(row, kind, SEEDS[kind] + i) for i in range(counts[kind])]
    for row in ("white", "mix_0.9"):
        if row in rows:
            out += [(row, "delay", SEEDS["delay"] + i) for i in range(counts["delay"])]
    for row in rows:
        if row not in TARGET_ROWS:
            out += [(row, kind, SEEDS[kind] + i) for kind in ("null", "power", "strong") for i in range(other[kind])]
    return out


def run_all(job_list, workers: int, cache: Path | None) -> list[dict]:
    done: dict[tuple, dict] = {}
    if cache is not None and cache.exists():
        with np.load(cache, allow_pickle=True) as z:
            for r in z["runs"]:
                done[(r["row"], r["kind"], r["seed"])] = r
    todo = [j for j in job_list if j not in done]
    t0 = time.perf_counter()
    if todo:
        print(f"[level] {len(todo)} runs to do ({len(done)} cached), {workers} workers", flush=True)
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for i, r in enumerate(pool.map(run_one, todo, chunksize=4)):
                done[(r["row"], r["kind"], r["seed"])] = r
                if (i + 1) % 100 == 0 or i + 1 == len(todo):
                    print(f"[level] {i + 1}/{len(todo)} runs, {time.perf_counter() - t0:.0f} s", flush=True)
                    if cache is not None:
                        _save(cache, done)
    return [done[j] for j in job_list]


def _save(path: Path, done: Mapping) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arr = np.empty(len(done), dtype=object)
    arr[:] = list(done.values())
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, runs=arr)
    tmp.replace(path)


def _meta(args, wall: float, fit_time: float) -> dict:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                text=True, check=False).stdout.strip()
    except OSError:
        commit = ""
    from trms_id.analysis.statistics import AcceptanceThresholds

    cmd = "python benchmarks/discovery_level.py" + (" --quick" if args.quick else "") + f" --workers {args.workers}"
    return {"command": cmd, "cached_only": bool(getattr(args, "cached_only", False)),
            "quick": bool(args.quick), "commit": commit, "date": time.strftime("%Y-%m-%d"),
            "python": platform.python_version(), "cpu_count": os.cpu_count(), "workers": args.workers,
            "wall_time_s": wall, "fit_time_s": fit_time, "alpha": ALPHA, "adjusted": ADJUSTED, "strength": STRENGTH, "strong": STRONG,
            "sigma": SIGMA, "samples": N, "seeds": SEEDS,
            "rows": {k: {"noise": v[0], "description": v[1]} for k, v in ROWS.items()},
            "thresholds": AcceptanceThresholds().to_dict(), "k3_power": _setup()["k3"],
            "k3_strong": _setup()["k3_strong"]}


def _pct(r: Mapping | None, ci: bool = True) -> str:
    if not r:
        return "—"
    lo, hi = r["ci95"]
    band = f" [{100 * lo:.1f}, {100 * hi:.1f}]" if ci else ""
    return f"{100 * r['rate']:.1f} %{band} ({r['rejections']}/{r['runs']})"


def _basis_note(ev: Mapping) -> str:
    """Why the default basis is the alternative's residual, with this run's numbers for the two other bases."""
    def _neff(row: str, which: str) -> str:
        v = ev.get("n_eff", {}).get(row, {}).get(which)
        return "—" if v is None else f"{v:.3g}"

    def cells(label: str, kind: str) -> str:
        d = next((v for k, v in ev["sensitivity"].items() if k.startswith(label)), {})
        return ", ".join(f"{row} {100 * d[f'{row}/{kind}']['rate']:.1f} %" for row in TARGET_ROWS
                         if f"{row}/{kind}" in d)

    return ("**Basis.** κ is estimated from the augmented fit's residual (`basis='alternative'`). The residual of "
            "the nominal (`null`) or the alternative's with the fitted change restored at critical size (`restored`) "
            "contains the tested direction; for a slow direction κ then grows with the effect, the statistic is "
            "bounded whatever the effect size, and these bases cannot reject a strong slow effect on coloured noise "
            "(`tests/test_statistics.py`: 0 of 24 at β/se ≈ 11 on AR(1) 0.9, where the default rejects 24 of 24). "
            "Their low level on slow noise is that incapacity, not calibration. Here: level of `restored at q(1 %)` "
            f"{cells('restored at q(1 %)', 'null')}; its power at s = 10 {cells('restored at q(1 %)', 'strong')} "
            f"(default: {cells('alternative · prewhiten AR(AIC), F (default)', 'strong')}). The default was chosen "
            "on plain regressions and development seeds (1000+, 5000+, 7000+), before these seeds were evaluated."
            "\n\n**Direction** (`basis='direction'`, added after the default was fixed): κ from the AR model of the "
            "alternative's residual, its spectrum weighed by the fitted change's spectrum instead of taken at "
            "frequency zero (the exact Wald variance for one linear parameter). On plain regressions with a change "
            "at 0.6 Hz it gains power on AR(1) noise (`tests/test_statistics.py`); here the fitted change of the "
            "cubic cable also absorbs slow noise, and the level is "
            f"{cells('direction · AR(AIC) spectrum along the fitted change, F', 'null')} "
            f"(default: {cells('alternative · prewhiten AR(AIC), F (default)', 'null')}). Both bases estimate the "
            "noise from a residual the nominal's slow parameters and the effect have already cleaned of the slow "
            f"component (effective sample size on mix_0.995: median {_neff('mix_0.995', 'estimated_median')} "
            f"estimated, {_neff('mix_0.995', 'true')} true; ar1_0.9: {_neff('ar1_0.9', 'estimated_median')} against "
            f"{_neff('ar1_0.9', 'true')}), so neither can see the noise the effect absorbed; the direction basis "
            "stays an option, not the default.")


def _decision_section(ev: Mapping, m: Mapping) -> list[str]:
    """The level and power of discover's acceptance: the LR test above and the held-out rule together."""
    dec = ev["decision"]
    lv = dec.get("level", {})
    missed = [r for r in TARGET_ROWS if r in lv and lv[r]["rate"] > 0.02]
    out = ["", "## Discover's decision: the LR test and the held-out rule", "",
           "discover accepts an effect only when the LR test rejects *and* the validation score (Σ MSE/σ² of the "
           f"free run, held-out initial state fitted) drops by ≥ {100 * MIN_IMPROVEMENT:.0f} % (rule (b)). Each run "
           "here also has a held-out record: the same experiment with independent noise (seed + "
           f"{VALIDATION_SEED_OFFSET}), scored for the nominal and the alternative with "
           "`trms_id.discovery.evaluation.evaluate_splits`, discover's own evaluation. The held-out noise is not "
           "absorbed by the training fit, so a fitted change that only follows the training record's slow noise "
           "rarely carries over. Not modelled: rule (d) (the effect parameter's interval inside its bounds), so the "
           "decision's level is at most the figure below.", "",
           "**Target ≤ 2 % at nominal 1 % for discover's decision: "
           + ("MISSED in " + ", ".join(missed) if missed else "met in every target row") + "**; "
           "the LR test alone: see the table above.", "",
           "| noise | LR alone, level at 1 % | decision, level at 1 % | held-out rule passes (nulls) | "
           "decision power s = 3, at 1 % | at α/20 | decision power s = 10, at 1 % | at α/20 |",
           "|---|---|---|---|---|---|---|---|"]
    for row, info in m["rows"].items():
        d = lv.get(row)
        pw, st = dec.get("power", {}).get(row), dec.get("power_strong", {}).get(row)
        mark = (" ✔" if d["rate"] <= 0.02 else " ✘") if d else ""
        passes = f"{d['heldout_passes']}/{d['runs']}" if d else "—"
        out.append(f"| {info['description']} | {_pct(ev['level'].get(row), False)} | "
                   f"{_pct(d) + mark if d else '—'} | {passes} | {_pct(pw, False)} | "
                   f"{_pct(pw and pw['adjusted'], False)} | {_pct(st, False)} | {_pct(st and st['adjusted'], False)} |")
    sens = ev.get("decision_sensitivity", {})
    if sens:
        cols = list(m["rows"])
        out += ["", "Decision variants on the same runs (the held-out LR test is the default statistic on the two "
                "held-out residuals, nothing refitted; one-sided: a held-out error that grows never rejects). Cells: "
                "level at 1 % / power at s = 3 / power at s = 10, in %.", "",
                "| decision | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
        for label, d in sens.items():
            cells = []
            for c in cols:
                parts = [d.get(f"{c}/{k}") for k in ("null", "power", "strong")]
                cells.append(" / ".join("—" if x is None else f"{100 * x['rate']:.1f}" for x in parts))
            out.append(f"| {label} | " + " | ".join(cells) + " |")
    dl = dec.get("delay", {})
    if dl:
        out += ["", "Real input delay (2 samples, s = 2.7), discover's decision at 1 %: "
                + "; ".join(f"{row}: {_pct(r, False)}" for row, r in dl.items()) + "."]
    return out


def to_markdown(res: dict) -> str:
    m, ev = res["meta"], res["results"]
    opts = ", ".join(f"{k}={v!r}" for k, v in ev["default"].items())
    lines = ["# Level of discover's likelihood-ratio test on coloured residuals (issue 13 item 2)", "",
             f"`{m['command']}` (run under `nice -n 5`) — commit {m['commit']}, {m['date']}, {m['workers']} worker(s) "
             f"on a {m['cpu_count']}-core machine shared with other jobs; fits {m['fit_time_s'] / 60:.1f} min "
             f"(sum of per-run times), this invocation {m['wall_time_s'] / 60:.1f} min (`--cache FILE` resumes "
             f"stored fits). N = {m['samples']} samples per run, one nested pair of fits per run, "
             f"nominal α = {100 * m['alpha']:.0f} %; α/20 = {100 * m['adjusted']:.2f} % is the level after "
             "Bonferroni over 20 scored columns. Statistic: "
             f"`lr_test(..., {opts})`. Cells: rate [Clopper–Pearson 95 %] (rejections/runs).", "",
             "| noise | level at 1 % (target ≤ 2 %) | power s = 3, at 1 % | at α/20 | power s = 10, at 1 % | at α/20 |",
             "|---|---|---|---|---|---|"]
    missed = [r for r in TARGET_ROWS if r in ev["level"] and ev["level"][r]["rate"] > 0.02]
    short = [r for r in TARGET_ROWS if r not in ev["level"] or ev["level"][r]["runs"] < 500]
    absent = [r for r in TARGET_ROWS if r not in ev["level"]]
    verdict = ("**Target ≤ 2 % at nominal 1 %: " + ("MISSED in " + ", ".join(missed) if missed else
                                                   "not measured in " + ", ".join(absent) if absent else
                                                   "met in every target row") + "**"
               + (f" (fewer than 500 runs in {', '.join(short)}: not the issue's ≥ 500)." if short else
                  " (≥ 500 runs in each target row)."))
    lines[-2:-2] = [verdict, "",
                    "Runs actually evaluated, per case: "
                    + ", ".join(f"{k} {v['runs']}" for k, v in ev["fits"].items()) + ". "
                    "To fit ~70 min of one worker on this machine the full command was cut from the first plan "
                    "(500 nulls in every row, 150 power, 30 strong, 100 delay runs) to: "
                    f"{FULL['null']} nulls, {FULL['power']} power and {FULL['strong']} strong runs in each target row; "
                    f"{FULL_OTHER_ROWS['null']} nulls, {FULL_OTHER_ROWS['power']} power and "
                    f"{FULL_OTHER_ROWS['strong']} strong runs in the non-target rows (0.5σ white + AR(1) 0.9, random "
                    f"walk); {FULL['delay']} delay runs per row"
                    + (". **This file was evaluated from the runs stored when the run was stopped (`--cached-only`): "
                       "the counts above are the real ones.**" if m.get("cached_only") else "."), ""]
    for row, info in m["rows"].items():
        lv = ev["level"].get(row)
        pw, st = ev["power"].get(row), ev["power_strong"].get(row)
        mark = (" ✔" if lv["rate"] <= 0.02 else " ✘") if lv else ""
        lines.append(f"| {info['description']} | {_pct(lv) + mark if lv else '—'} | {_pct(pw, False)} | "
                     f"{_pct(pw and pw['adjusted'], False)} | {_pct(st, False)} | {_pct(st and st['adjusted'], False)} |")
    if ev.get("decision"):
        lines += _decision_section(ev, m)
    if ev["sensitivity"]:
        cols = list(m["rows"])
        lines += ["", "## Sensitivity: level / power by basis, estimator and tuning", "",
                  "The same stored fits for every line. Cells: level at 1 % / power at s = 3 / power at s = 10, "
                  "in %.", "", "| statistic | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
        for label, d in ev["sensitivity"].items():
            cells = []
            for c in cols:
                parts = [d.get(f"{c}/{k}") for k in ("null", "power", "strong")]
                cells.append(" / ".join("—" if x is None else f"{100 * x['rate']:.1f}" for x in parts))
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    if ev["sensitivity"]:
        lines += ["", _basis_note(ev)]
    lines += ["", "## Ljung–Box Q as a veto", "",
              "Per case: LR rejections at 1 % with the default statistic, how many of them also lower the training "
              "residual's Ljung–Box Q (25 lags) — all that the old veto (refuse unless Q falls) would have let "
              "through — and how often Q falls at all.", "",
              "| case | runs | LR rejects | … and Q falls (veto passes) | vetoed | Q falls (all runs) |",
              "|---|---|---|---|---|---|"]
    for k, v in ev["ljung_box"].items():
        lines.append(f"| {k} | {v['runs']} | {v['lr_rejects']} | {v['lr_and_q_falls']} | "
                     f"{v['lr_rejects'] - v['lr_and_q_falls']} | {v['q_falls']} |")
    if ev.get("delay"):
        lines += ["", "Real input delay (2 samples, s = 2.7), default statistic: "
                  + "; ".join(f"{row}: LR rejects {_pct(r, False)}" for row, r in ev["delay"].items()) + "."]
    lines += ["", "## Fits", "", "| case | runs | nominal failed | alternative failed | null refit better | "
              "mean s/run |", "|---|---|---|---|---|---|"]
    for k, v in ev["fits"].items():
        lines.append(f"| {k} | {v['runs']} | {v['nominal_failed']} | {v['alternative_failed']} | "
                     f"{v['null_refit_better']} | {v['wall_time_mean_s']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the full run's first seeds: 10 nulls per target row, "
                    "5 power and 3 strong runs on white noise (CI)")
    ap.add_argument("--runs", type=int, default=None, help="null runs per row (power runs: 2/5 of it)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (≤ 2 on the CI machine)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: benchmarks/, quick: benchmarks/quick/)")
    ap.add_argument("--cache", type=Path, default=None, help="stored runs (.npz) to resume from and add to")
    ap.add_argument("--no-sensitivity", action="store_true", help="only the default statistic")
    ap.add_argument("--cached-only", action="store_true",
                    help="evaluate only the runs already stored in --cache (a run stopped early; real counts)")
    args = ap.parse_args(argv)
    counts = dict(QUICK if args.quick else FULL)
    if args.runs is not None:
        counts = {"null": args.runs, "power": max(1, (3 * args.runs) // 10), "strong": max(1, args.runs // 16),
                  "delay": args.runs // 5}
    out = args.out or (HERE / "quick" if args.quick else HERE)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    other = None if args.quick or args.runs is not None else FULL_OTHER_ROWS
    job_list = jobs(counts, args.quick, other)
    if args.cached_only:
        if args.cache is None or not args.cache.exists():
            ap.error("--cached-only needs an existing --cache file")
        with np.load(args.cache, allow_pickle=True) as z:
            stored = {(r["row"], r["kind"], r["seed"]) for r in z["runs"]}
        job_list = [j for j in job_list if j in stored]
    runs = run_all(job_list, args.workers, args.cache)
    res = {"meta": None, "results": evaluate(runs, sensitivity=not args.no_sensitivity)}
    res["meta"] = _meta(args, time.perf_counter() - t0, float(sum(r["wall"] for r in runs)))
    (out / "discovery_level.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "discovery_level.md").write_text(to_markdown(res))
    print(to_markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
