"""Self-generated suite (issue 5): data from the fitted model family itself, with one effect the fit does not declare.

The data come from the same model code, parameter defaults and noise model that discovery fits, so this suite
checks the loop's mechanics, not its generalisation (that is the ``mismatch`` and ``generic`` suites' job).
Three families, each with train = two experiments, validation = one, test = one, all seeded:

* 1-DOF horizontal TRMS (``trms.horizontal``, yaw, 50 Hz, 15 s records) with viscous-only yaw friction as
  the nominal structure (T1h, T2, T5h, T6h, T7h; :func:`make_scenario`, :func:`run_case`);
* 2-DOF TRMS (``trms.newton``) without the gyroscopic torque and the rotor → beam couplings (T3, T4;
  :func:`two_dof_case`);
* MEMS rate gyro (``gyro.nonlinear``, ideal drive, θ_x measured) without couplings (G1, G2, G3;
  :func:`gyro_case`).

Effects are sized by the strength s = RMS(y_with − y_without)/σ on one training input (clean), by scaling the
effect parameter. Negative controls (``CONTROLS``): white noise, encoder quantisation, AR(1) noise, a
declared parameter perturbed within its bounds, sample-time jitter. :func:`cases` and :func:`run` are the
harness interface (``python benchmarks/discovery/run.py --suite selfgen``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.data.inputs import generate
from trms_id.integrators import IntegratorOptions
from trms_id.data.noise import corrupt
from trms_id.simulation import simulate
try:
    from trms_id.discovery import DiscoveryOptions, ModelSpec, evaluate_splits
except ImportError:  # main before issue 13 (the baseline row): the loop lived in trms_id.analysis.discovery
    from trms_id.analysis.discovery import DiscoveryOptions, ModelSpec, evaluate_splits

from .common import loop_options
from .harness import Case, default_thresholds, outcome_fields

SIGMA = 1e-3  # rad, encoder-class noise on α_h (default of the benchmark, not a rig value)
DT = 0.02  # s
DURATION = 15.0  # s
INTEG = IntegratorOptions(method="rk4", substeps=2)
NOMINAL = ModelSpec("trms.horizontal", terms={"friction_yaw": {"kind": "viscous", "b": 0.01}})
FIXED = ("J_tr", "B_tr", "k_th", "k_fhn")
LIBRARY = ("T1h", "T5h", "T6h", "T7h", "D1h", "D2h", "T2")
INPUTS = {
    "train": ({"type": "sine", "amplitude": 5.0, "frequency": 0.2}, {"type": "square", "amplitude": 4.0, "frequency": 0.1}),
    "validation": ({"type": "sine", "amplitude": 4.5, "frequency": 0.3},),
    "test": ({"type": "square", "amplitude": 5.0, "frequency": 0.15},),
}
EFFECTS = ("T1h", "T2", "T5h", "T6h", "T7h")
CONTROLS = ("white", "quantisation", "ar1", "perturbed", "jitter")

# effect -> (truth term builder, initial parameter guess, oracle description)
_K_FHP = 1.84e-6  # Rahideh Table 2 k_fhp (N·s²), the nominal model's default


@dataclass
class Scenario:
    """One benchmark case: nominal spec and parameters, data splits, truth and the oracle structure."""

    name: str
    effect: str | None
    strength: float
    seed: int
    spec: ModelSpec
    parameters: Any
    splits: dict
    oracle_spec: ModelSpec
    oracle_parameters: Any
    oracle_splits: dict
    truth: dict = field(default_factory=dict)


def _nominal_params(model, symmetric_thrust: bool = False):
    P = model.parameters
    for n in FIXED:
        P = P.updated(n, vary=False)
    if symmetric_thrust:
        P = P.updated("k_fhn", value=P["k_fhp"].value, vary=False)
    return P


def _u(spec: Mapping, t: np.ndarray) -> np.ndarray:
    return generate(spec, t, "u_h")


def _simulate(model, t, u, params: Mapping[str, float], delay_samples: int = 0) -> np.ndarray:
    ud = np.r_[np.zeros(delay_samples), u[: u.size - delay_samples]] if delay_samples else u
    sim = simulate(model, t, ud[:, None], params, None, INTEG)
    return sim["alpha_h"]


def _truth(effect: str | None, theta: float):
    """(truth model, parameter overrides, delay samples, oracle spec, symmetric-thrust nominal)."""
    if effect == "T1h":
        e = {"kind": "friction.coulomb", "at": "yaw", "viscous": False, "fc": theta}
        return NOMINAL.with_added(e), {}, 0, NOMINAL.with_added({**e, "fc": 0.0}), False
    if effect == "T2":
        e = {"kind": "cable.cubic", "at": "cable", "k3": theta}
        return NOMINAL.with_added(e), {}, 0, NOMINAL.with_added({**e, "k3": 0.0}), False
    if effect == "T7h":
        e = {"kind": "stopper.soft", "at": "yaw", "limit": 0.25, "k": theta}
        return NOMINAL.with_added(e), {}, 0, NOMINAL.with_added({**e, "k": 0.0}), False
    if effect == "T6h":
        return NOMINAL, {"k_fhn": max(_K_FHP - theta, 0.0)}, 0, NOMINAL, True
    if effect == "T5h":
        return NOMINAL, {}, int(round(theta)), NOMINAL, False
    return NOMINAL, {}, 0, NOMINAL, False


_THETA0 = {"T1h": 1e-3, "T2": 1e-3, "T7h": 1e-2, "T6h": 5e-7, "T5h": 2.0}


def _strength(effect: str, theta: float, t: np.ndarray, u: np.ndarray, base: np.ndarray) -> float:
    tspec, over, d, _, sym = _truth(effect, theta)
    m = tspec.build()
    p = dict(over)
    if sym and "k_fhn" not in p:
        p["k_fhn"] = _K_FHP
    y = _simulate(m, t, u, p, d)
    return float(np.sqrt(np.mean((y - base) ** 2)) / SIGMA)


def size_effect(effect: str, s: float) -> float:
    """Effect parameter giving strength ``s`` on the first training input (secant steps on log θ)."""
    t = np.arange(0.0, DURATION + 1e-9, DT)
    u = _u(INPUTS["train"][0], t)
    _, _, _, _, sym = _truth(effect, 0.0)
    base_params = {"k_fhn": _K_FHP} if sym else {}
    base = _simulate(NOMINAL.build(), t, u, base_params)
    if effect == "T5h":  # integer delays in samples: take the closest
        cands = [(abs(_strength(effect, d, t, u, base) - s), d) for d in range(1, 15)]
        return float(min(cands)[1])
    theta = _THETA0[effect]
    for _ in range(6):
        si = _strength(effect, theta, t, u, base)
        if si <= 0:
            theta *= 10
            continue
        if abs(si / s - 1) < 0.03:
            break
        theta *= (s / si) ** (1.0 if effect != "T6h" else 0.9)
        if effect == "T6h":
            theta = min(theta, 0.95 * _K_FHP)
    return float(theta)


def make_scenario(effect: str | None, strength: float = 10.0, seed: int = 0, control: str | None = None,
                  extra_truth: Sequence[Mapping[str, Any]] = ()) -> Scenario:
    """Build the data and the nominal/oracle structures of one case (``effect`` or a negative ``control``).

    ``extra_truth``: further ``add`` entries (with their values) present in the truth besides ``effect`` —
    for cases with two undeclared effects; they are in neither the nominal nor the oracle structure.
    """
    theta = size_effect(effect, strength) if effect else 0.0
    tspec, over, delay, oracle_spec, sym = _truth(effect, theta)
    for entry in extra_truth:
        tspec = tspec.with_added(entry)
    truth_model = tspec.build()
    nominal = NOMINAL.build()
    truth_params = dict(over)
    if sym and "k_fhn" not in truth_params:
        truth_params["k_fhn"] = _K_FHP
    if control == "perturbed":
        truth_params["k_cable"] = 1.3 * nominal.parameters["k_cable"].value
    rng = np.random.default_rng(seed)
    splits: dict = {}
    oracle_splits: dict = {}
    t = np.arange(0.0, DURATION + 1e-9, DT)
    k = 0
    for split, specs in INPUTS.items():
        splits[split], oracle_splits[split] = [], []
        for spec in specs:
            k += 1
            u = _u(spec, t)
            if control == "jitter":
                # sample-time jitter: simulate 10× finer, read each sample up to ±1 fine step (±2 ms) off the grid
                tf = np.arange(0.0, DURATION + 1e-9, DT / 10)
                uf = np.repeat(u, 10)[: tf.size]
                yf = simulate(truth_model, tf, uf[:, None], truth_params, None,
                              IntegratorOptions(method="rk4", substeps=1))["alpha_h"]
                idx = np.clip(np.arange(t.size) * 10 + rng.integers(-1, 2, t.size), 0, tf.size - 1)
                y = yf[idx]
            else:
                y = _simulate(truth_model, t, u, truth_params, delay)
            noise = {"alpha_h": {"sigma": SIGMA}}
            if control == "quantisation":
                noise = {"alpha_h": {"sigma": SIGMA, "counts_per_rev": 4096}}
            if control == "ar1":
                noise = {"alpha_h": {"sigma": SIGMA * 0.5, "ar1_sigma": SIGMA, "ar1_phi": 0.9}}
            yn = corrupt({"alpha_h": y}, noise, int(seed * 100 + k), DT)["alpha_h"]
            name = f"{split}{len(splits[split])}"
            x0 = {"alpha_h": float(yn[0]), "omega_h": 0.0, "omega_t": 0.0}
            splits[split].append(Experiment(name, t, u[:, None], yn[:, None], ("alpha_h",), x0, ("alpha_h",)))
            uo = np.r_[np.zeros(delay), u[: u.size - delay]] if delay else u
            oracle_splits[split].append(Experiment(name, t, uo[:, None], yn[:, None], ("alpha_h",), x0, ("alpha_h",)))
    P = _nominal_params(nominal, symmetric_thrust=sym)
    oracle_model = oracle_spec.build()
    PO = oracle_model.parameters
    for p in P:
        PO = PO.updated(p.name, value=p.value, vary=p.vary)
    if effect == "T6h":
        PO = PO.updated("k_fhn", vary=True)
    new = [p.name for p in oracle_model.parameters if p.name not in nominal.parameters]
    for n in new:
        PO = PO.updated(n, value=max(theta * 0.5, PO[n].lower), vary=True, scale=max(abs(theta), 1e-12))
    name = f"{effect or control}-s{strength:g}-seed{seed}" if effect else f"{control}-seed{seed}"
    return Scenario(name, effect, strength if effect else 0.0, seed, NOMINAL, P, splits, oracle_spec, PO,
                    oracle_splits, {"theta": theta, "params": truth_params, "delay_samples": delay})


def estimation_options() -> EstimationOptions:
    return EstimationOptions(shooting_interval=10, integrator=INTEG, noise_sigma={"alpha_h": SIGMA}, max_iter=100)


def discovery_options() -> DiscoveryOptions:
    return loop_options(library=LIBRARY, max_additions=2, top_k=3)


def oracle_refit(sc: Scenario) -> dict:
    """The true structure refit: its free-run MSE per split (the achievable 'after')."""
    m = sc.oracle_spec.build()
    res = estimate(m, sc.oracle_splits["train"], sc.oracle_parameters, estimation_options())
    ev = evaluate_splits(m, res.parameters, sc.oracle_splits, res, estimation_options())
    return {"mse": {s: ev.mse(s) for s in ("train", "validation", "test")}, "result": res,
            "score_test": ev.score("test", {"alpha_h": SIGMA})}


def run_case(sc: Scenario, *, return_result: bool = False):
    """Discovery on one scenario plus the oracle; a JSON-safe record of the outcome (and the DiscoveryResult if
    ``return_result``)."""
    try:
        from trms_id.discovery import discover
    except ImportError:  # main before issue 13 (baseline row)
        from trms_id.analysis.discovery import discover

    t0 = time.perf_counter()
    res = discover(sc.spec, sc.parameters, sc.splits, estimation_options(), discovery_options())
    wall = time.perf_counter() - t0
    ora = oracle_refit(sc) if sc.effect else None
    sig = {"alpha_h": SIGMA}
    before, after = res.before.score("test", sig), res.after.score("test", sig)
    rec = {"name": sc.name, "effect": sc.effect, "strength": sc.strength, "seed": sc.seed,
           "theta_true": sc.truth["theta"], "verdict": res.verdict, "found": list(res.found),
           "ambiguous": list(res.ambiguous), "top1": res.top_candidate,
           "top1_correct": sc.effect is not None and res.top_candidate == sc.effect,
           "correct": list(res.found[:1]) == [sc.effect] if sc.effect else not res.found,
           "dropped": [d.name for d in res.dropped],
           "rank_true": None, "test_score_before": before, "test_score_after": after,
           "test_mse_before": res.before.mse("test").get("alpha_h"), "test_mse_after": res.after.mse("test").get("alpha_h"),
           "wall_time": wall, "solver_success": bool(res.final_result.success and res.nominal_result.success)}
    if res.first_ranking and sc.effect:
        names = [c.effect.name for c in res.first_ranking]
        rec["rank_true"] = names.index(sc.effect) + 1 if sc.effect in names else None
    if ora is not None:
        rec["test_mse_oracle"] = ora["mse"]["test"].get("alpha_h")
        rec["test_score_oracle"] = ora["score_test"]
        rec.update(_oracle_fields(before, after, ora["score_test"], res.after.mse("test"), ora["mse"]["test"]))
        if res.accepted and res.accepted[0].candidate.effect.name == sc.effect:
            est = res.accepted[0].effect_estimates()
            truth = sc.truth["theta"]
            if est and sc.effect in ("T1h", "T2", "T7h"):
                rec["effect_estimate"] = est[0]["value"]
                rec["param_rel_error"] = abs(est[0]["value"] - truth) / abs(truth)
    return (rec, res) if return_result else rec


# --- common record fields and the summary ---------------------------------------------------------------

def _oracle_fields(before: float, after: float, oracle: float, mse_after: Mapping[str, float],
                   mse_oracle: Mapping[str, float]) -> dict:
    """Fraction of the achievable improvement and after/oracle ratios (scores Σ MSE/σ²; MSE per output)."""
    den = before - oracle
    return {"test_score_oracle": oracle, "test_mse_oracle_per_output": dict(mse_oracle),
            "achieved_fraction": (before - after) / den if den > 0 else None,
            "after_oracle_ratio": after / oracle if oracle > 0 else None,
            "after_oracle_ratio_per_output": {o: mse_after[o] / v for o, v in mse_oracle.items() if v > 0}}


def _discovery_fields(res, effect: str | None, correct_names: Sequence[str], sigma: Mapping[str, float]) -> dict:
    """Outcome fields shared by the 2-DOF and gyro records."""
    cands = res.first_ranking
    names = [c.effect.name for c in cands]
    return {"verdict": res.verdict, "found": list(res.found), "ambiguous": list(res.ambiguous),
            "separating": res.separating, "top1": res.top_candidate,
            "top1_correct": effect is not None and res.top_candidate in correct_names,
            "rank_true": min((names.index(n) + 1 for n in correct_names if n in names), default=None),
            "ranking": [(c.effect.name, c.score) for c in cands],
            "dropped": [d.name for d in res.dropped],
            "test_score_before": res.before.score("test", sigma), "test_score_after": res.after.score("test", sigma),
            "test_mse_before": res.before.mse("test"), "test_mse_after": res.after.mse("test"),
            "refits": [{"name": r.candidate.effect.name, "accepted": r.accepted, "val_after": r.val_after,
                        "reasons": list(r.reasons)} for r in (res.iterations[0].refits if res.iterations else ())],
            "solver_success": bool(res.final_result.success and res.nominal_result.success)}


def _oracle(spec: ModelSpec, P, splits, est: EstimationOptions, sigma: Mapping[str, float]) -> dict:
    m = spec.build()
    res = estimate(m, splits["train"], P, est)
    ev = evaluate_splits(m, res.parameters, splits, res, est)
    return {"score": ev.score("test", sigma), "mse": ev.mse("test"), "result": res}


# --- 2-DOF TRMS (trms.newton): T3 gyroscopic torque on pitch, T4 main-rotor reaction on yaw -------------

TWO_DOF_SIGMA = 1e-3  # rad on both angles (benchmark default, not a rig value)
TWO_DOF_DT, TWO_DOF_DURATION = 0.02, 10.0  # s
TWO_DOF_INTEG = IntegratorOptions(method="rk4", substeps=2)
TWO_DOF_TERMS = {"gyroscopic": None, "coupling_main_yaw": None, "coupling_tail_pitch": None,
                 "friction_pitch": {"kind": "viscous", "b": 0.01}, "friction_yaw": {"kind": "viscous", "b": 0.01}}
TWO_DOF_NOMINAL = ModelSpec("trms.newton", terms=TWO_DOF_TERMS)
TWO_DOF_FREE = ("b_v", "b_h", "k_cable", "k_fvp", "k_fhp")
# Library names that count as the injected effect (T4 of discovery.md §2 is drag and/or spin-up reaction; the
# truth here is the spin-up (momentum) form, library entry T4i).
TWO_DOF_CORRECT = {"T3": ("T3",), "T4": ("T4i", "T4")}
TWO_DOF_LIBRARY = ("T3", "D3", "T4", "T4i", "T1h", "T1v", "T2")
# (u_v: type, amplitude V, frequency Hz, offset V), (u_h: ...)
TWO_DOF_INPUTS = {
    "train": [(("sine", 1.5, 0.2, 4.0), ("sine", 3.0, 0.15, 0.0)), (("square", 1.0, 0.1, 4.5), ("sine", 2.5, 0.3, 0.0))],
    "validation": [(("sine", 1.2, 0.25, 4.2), ("square", 2.0, 0.2, 0.0))],
    "test": [(("square", 1.2, 0.15, 4.0), ("sine", 3.0, 0.1, 0.0))]}
# effect -> (slot of trms.newton, term, truth parameter, first guess of its value)
TWO_DOF_TRUTH = {"T3": ("gyroscopic", {"kind": "on"}, "k_g", 0.05),
                 "T4": ("coupling_main_yaw", {"kind": "momentum"}, "k_m", 4e-6)}
TWO_DOF_OUTPUTS = ("alpha_v", "alpha_h")


def _two_dof_u(spec, t: np.ndarray) -> np.ndarray:
    a, b = spec
    uv = generate({"type": a[0], "amplitude": a[1], "frequency": a[2], "offset": a[3]}, t, "u_v")
    uh = generate({"type": b[0], "amplitude": b[1], "frequency": b[2], "offset": b[3]}, t, "u_h")
    return np.column_stack([uv, uh])


def _two_dof_y(model, t, U, p, integ: IntegratorOptions = TWO_DOF_INTEG) -> np.ndarray:
    sim = simulate(model, t, U, p, {"alpha_v": -0.5}, integ)
    return np.column_stack([sim[o] for o in TWO_DOF_OUTPUTS])


def _two_dof_truth_spec(effect: str) -> ModelSpec:
    slot, term, _, _ = TWO_DOF_TRUTH[effect]
    return ModelSpec("trms.newton", terms={**TWO_DOF_TERMS, slot: term})


def two_dof_size(effect: str, s: float) -> float:
    """Truth parameter giving s = max over outputs RMS(y_with − y_without)/σ on the first training input."""
    _, _, name, theta = TWO_DOF_TRUTH[effect]
    t = np.arange(0.0, TWO_DOF_DURATION + 1e-9, TWO_DOF_DT)
    U = _two_dof_u(TWO_DOF_INPUTS["train"][0], t)
    base = _two_dof_y(TWO_DOF_NOMINAL.build(), t, U, {})
    truth = _two_dof_truth_spec(effect).build()
    return _scale_to_strength(
        lambda th: float(np.max(np.sqrt(np.mean((_two_dof_y(truth, t, U, {name: th}) - base) ** 2, axis=0)))
                         / TWO_DOF_SIGMA), theta, s)


def _scale_to_strength(strength_of: Callable[[float], float], theta: float, s: float) -> float:
    """θ with ``strength_of(θ)`` within 3 % of ``s``: secant steps on log θ (strength is close to linear in θ)."""
    for _ in range(4):
        si = strength_of(theta)
        if abs(si / s - 1) < 0.03:
            break
        theta *= s / si
    return theta


def two_dof_scenario(effect: str | None, strength: float = 10.0, seed: int = 0, control: str | None = None,
                     duration: float = TWO_DOF_DURATION):
    """(nominal parameters, splits, truth parameters, θ) of one 2-DOF case (``effect`` or a negative ``control``)."""
    if effect is not None:
        _, _, name, _ = TWO_DOF_TRUTH[effect]
        theta = two_dof_size(effect, strength)
        mt = _two_dof_truth_spec(effect).build()
        ptrue = {name: theta}
    else:
        theta, mt, ptrue = 0.0, TWO_DOF_NOMINAL.build(), {}
        if control == "perturbed":  # a declared, free parameter away from its start value, within bounds
            ptrue = {"k_cable": 1.3 * mt.parameters["k_cable"].value}
    t = np.arange(0.0, duration + 1e-9, TWO_DOF_DT)
    rng = np.random.default_rng(seed)
    noise = {"sigma": TWO_DOF_SIGMA}
    if control == "quantisation":
        noise = {"sigma": TWO_DOF_SIGMA, "counts_per_rev": 4096}
    elif control == "ar1":
        noise = {"sigma": 0.5 * TWO_DOF_SIGMA, "ar1_sigma": TWO_DOF_SIGMA, "ar1_phi": 0.9}
    splits, k = {}, 0
    for split, lst in TWO_DOF_INPUTS.items():
        splits[split] = []
        for spec in lst:
            k += 1
            U = _two_dof_u(spec, t)
            if control == "jitter":
                # sample-time jitter: simulate 10× finer, read each sample up to ±1 fine step (±2 ms) off the grid
                tf = np.arange(0.0, duration + 1e-9, TWO_DOF_DT / 10)
                Uf = np.repeat(U, 10, axis=0)[: tf.size]
                yf = _two_dof_y(mt, tf, Uf, ptrue, IntegratorOptions(method="rk4", substeps=1))
                y = yf[np.clip(np.arange(t.size) * 10 + rng.integers(-1, 2, t.size), 0, tf.size - 1)]
            else:
                y = _two_dof_y(mt, t, U, ptrue)
            yn = corrupt({"a": y[:, 0], "b": y[:, 1]}, {"a": noise, "b": noise}, seed * 100 + k, TWO_DOF_DT)
            Y = np.column_stack([yn["a"], yn["b"]])
            splits[split].append(Experiment(f"{split}{k}", t, U, Y, TWO_DOF_OUTPUTS,
                                            {"alpha_v": float(Y[0, 0]), "alpha_h": float(Y[0, 1])}, TWO_DOF_OUTPUTS))
    P = TWO_DOF_NOMINAL.build().parameters
    for p in P:
        if p.vary and p.name not in TWO_DOF_FREE:
            P = P.updated(p.name, vary=False)
    return P, splits, ptrue, theta


def two_dof_estimation() -> EstimationOptions:
    return EstimationOptions(shooting_interval=10, integrator=TWO_DOF_INTEG,
                             noise_sigma={o: TWO_DOF_SIGMA for o in TWO_DOF_OUTPUTS}, max_iter=100)



def _timed_discovery(nominal, P, splits, est: EstimationOptions, library, effect: str | None, control: str | None,
                     strength: float, seed: int, theta: float, correct_names) -> tuple[Any, dict]:
    """One discovery run (one added effect at most, top 3 refitted) and the start of its benchmark record."""
    try:
        from trms_id.discovery import discover
    except ImportError:  # main before issue 13 (baseline row)
        from trms_id.analysis.discovery import discover

    t0 = time.perf_counter()
    res = discover(nominal, P, splits, est, loop_options(library=library, max_additions=1, top_k=3))
    wall = time.perf_counter() - t0
    rec = {"name": f"{effect}-s{strength:g}-seed{seed}" if effect else f"{control}-seed{seed}", "effect": effect,
           "control": control, "strength": strength if effect else 0.0, "seed": seed, "theta_true": theta,
           **_discovery_fields(res, effect, correct_names, dict(est.noise_sigma)), "wall_time": wall}
    return res, rec

def two_dof_case(effect: str | None, strength: float = 10.0, seed: int = 0, control: str | None = None, *,
                 oracle: bool = True, duration: float = TWO_DOF_DURATION, return_result: bool = False):
    """Discovery (and the oracle refit of the true structure) on one 2-DOF case; a JSON-safe record (and the
    DiscoveryResult if ``return_result``)."""
    P, splits, ptrue, theta = two_dof_scenario(effect, strength, seed, control, duration)
    est = two_dof_estimation()
    sigma = dict(est.noise_sigma)
    correct_names = TWO_DOF_CORRECT.get(effect, ())
    res, rec = _timed_discovery(TWO_DOF_NOMINAL, P, splits, est, TWO_DOF_LIBRARY, effect, control, strength, seed,
                                theta, correct_names)
    rec["correct"] = (bool(res.found) and res.found[0] in correct_names) if effect else not res.found
    rec["effect_estimate"] = None
    if effect is not None:
        slot, _, name, _ = TWO_DOF_TRUTH[effect]
        rec["truth_parameter"] = name
        if rec["correct"]:
            e = res.accepted[0].effect_estimates()
            rec["effect_estimate"] = e[0]["value"] if e else None
            if rec["effect_estimate"] is not None:
                rec["param_rel_error"] = abs(rec["effect_estimate"] - theta) / abs(theta)
        if oracle:
            spec = _two_dof_truth_spec(effect)
            _add_oracle(rec, spec, P, name, theta, splits, est, sigma)
    return (rec, res) if return_result else rec


# --- MEMS rate gyro (gyro.nonlinear): G1 quadrature, G2 zero-rate output, G3 Euler term -------------------

GYRO_W = 2 * np.pi * 1e4  # rad/s, the model's default natural frequencies (models.md §4 typical magnitude)
GYRO_T = 1.0 / GYRO_W  # s, the model's time scale: the data grid is in units of T
GYRO_SIGMA = 1e-7  # rad on θ_x (benchmark default)
GYRO_NOMINAL = ModelSpec("gyro.nonlinear", options={"time_scale": GYRO_T, "drive": "ideal"})
GYRO_BASE = {"Q_x": 50.0, "Q_y": 50.0}  # benchmark default (lower than the model's 1e3: short sense transient)
GYRO_FREE = ("omega_xn", "Q_x", "J_zz")
GYRO_INTEG = IntegratorOptions(method="rk4", substeps=4)
GYRO_LIBRARY = ("G1", "G2", "G3", "G4", "RB", "DG1")
GYRO_TRUTH = {"G1": ({"kind": "gyro_coupling.stiffness_z", "at": "sense_x"}, 4e-6),
              "G2": ({"kind": "gyro_coupling.damping_z", "at": "sense_x"}, 0.2),
              "G3": ({"kind": "gyro_extra.product", "factors": ("rate_dot_y", "theta_z"), "name": "gamma_euler",
                      "unit": "1/s²·s", "scale": 1.0, "at": "sense_x"}, 1.0)}
# G2 and a platform-rate offset RB add the same −c·θ̇_z to the sense equation on every record of one mounting.
GYRO_CORRECT = {"G1": ("G1",), "G2": ("G2", "RB"), "G3": ("G3",)}
GYRO_SPLITS = {"train": (0, 1), "validation": (2,), "test": (3,)}
GYRO_PERIODS, GYRO_SAMPLES_PER_PERIOD = 40, 20


def gyro_time(periods: int = GYRO_PERIODS, per_period: int = GYRO_SAMPLES_PER_PERIOD) -> np.ndarray:
    """Sample times in units of T (drive period 2π)."""
    return np.arange(0, periods * 2 * np.pi + 1e-9, 2 * np.pi / per_period)


def gyro_inputs(kind: int, t: np.ndarray, t_end: float | None = None) -> np.ndarray:
    """Platform rate Ω_y (rad/s) of record ``kind`` and Ω̇_y (rad/s², physical time) on the grid t (units of T)."""
    te = float(t[-1]) if t_end is None else t_end
    wy = {0: 10 + 0 * t, 1: 10 + 5 * np.sin(2 * np.pi * t / te), 2: 8 + 0 * t,
          3: 12 - 4 * np.sin(2 * np.pi * t / te)}[kind]
    dwy = {0: 0 * t, 1: 5 * 2 * np.pi / te * np.cos(2 * np.pi * t / te), 2: 0 * t,
           3: -4 * 2 * np.pi / te * np.cos(2 * np.pi * t / te)}[kind] / GYRO_T
    z = 0 * t
    return np.column_stack([z, wy, z, z, dwy, z])  # rate_x, rate_y, rate_z, rate_dot_x, rate_dot_y, rate_dot_z


def _gyro_sim(model, t, U, p, integ: IntegratorOptions = GYRO_INTEG) -> np.ndarray:
    return simulate(model, t, U, {**GYRO_BASE, **p}, {}, integ)["theta_x"]


def _gyro_param(effect: str) -> str:
    m = GYRO_NOMINAL.build()
    mt = GYRO_NOMINAL.with_added(GYRO_TRUTH[effect][0]).build()
    return [p.name for p in mt.parameters if p.name not in m.parameters.names][0]


def gyro_size(effect: str, s: float, t: np.ndarray) -> float:
    """Truth parameter giving s = RMS(θ_x,with − θ_x,without)/σ on the changing-rate training record."""
    term, theta = GYRO_TRUTH[effect]
    name = _gyro_param(effect)
    mt = GYRO_NOMINAL.with_added(term).build()
    U1 = gyro_inputs(1, t)
    y0 = _gyro_sim(GYRO_NOMINAL.build(), t, U1, {})
    return _scale_to_strength(
        lambda th: float(np.sqrt(np.mean((_gyro_sim(mt, t, U1, {name: th}) - y0) ** 2)) / GYRO_SIGMA), theta, s)


def gyro_scenario(effect: str | None, strength: float = 10.0, seed: int = 0, control: str | None = None,
                  periods: int = GYRO_PERIODS):
    """(nominal parameters, splits, truth parameters, θ, truth parameter name) of one gyro case."""
    t = gyro_time(periods)
    if effect is not None:
        name = _gyro_param(effect)
        theta = gyro_size(effect, strength, t)
        mt = GYRO_NOMINAL.with_added(GYRO_TRUTH[effect][0]).build()
        ptrue = {name: theta}
    else:
        name, theta, mt, ptrue = None, 0.0, GYRO_NOMINAL.build(), {}
        if control == "perturbed":  # a declared, free parameter away from its start value, within bounds
            ptrue = {"Q_x": 1.2 * GYRO_BASE["Q_x"]}
    rng = np.random.default_rng(seed)
    dt = float(t[1] - t[0])
    noise = {"sigma": GYRO_SIGMA}
    if control == "quantisation":  # read-out ADC step 1.5 σ (the ratio of the TRMS encoder case)
        noise = {"sigma": GYRO_SIGMA, "quant_step": 1.5 * GYRO_SIGMA}
    elif control == "ar1":
        noise = {"sigma": 0.5 * GYRO_SIGMA, "ar1_sigma": GYRO_SIGMA, "ar1_phi": 0.9}
    splits = {}
    for split, kinds in GYRO_SPLITS.items():
        splits[split] = []
        for kind in kinds:
            U = gyro_inputs(kind, t)
            if control == "jitter":  # read each sample up to ±1/10 sample step off the grid
                tf = np.arange(0, t[-1] + 1e-9, dt / 10)
                yf = _gyro_sim(mt, tf, gyro_inputs(kind, tf, float(t[-1])), ptrue, IntegratorOptions(method="rk4"))
                y = yf[np.clip(np.arange(t.size) * 10 + rng.integers(-1, 2, t.size), 0, tf.size - 1)]
            else:
                y = _gyro_sim(mt, t, U, ptrue)
            yn = corrupt({"theta_x": y}, {"theta_x": noise}, seed * 100 + kind + 1, dt)["theta_x"]
            splits[split].append(Experiment(f"{split}{kind}", t, U, yn[:, None], ("theta_x",), {}, "none"))
    P = GYRO_NOMINAL.build().parameters.with_values(GYRO_BASE)
    for p in P:
        if p.vary and p.name not in GYRO_FREE:
            P = P.updated(p.name, vary=False)
    return P, splits, ptrue, theta, name


def gyro_estimation() -> EstimationOptions:
    return EstimationOptions(shooting_interval=10, integrator=GYRO_INTEG, noise_sigma={"theta_x": GYRO_SIGMA},
                             max_iter=100)


def gyro_case(effect: str | None, strength: float = 10.0, seed: int = 0, control: str | None = None, *,
              oracle: bool = True, periods: int = GYRO_PERIODS, return_result: bool = False):
    """Discovery (and the oracle refit) on one gyro case; a JSON-safe record (and the DiscoveryResult if
    ``return_result``).

    ``correct`` for G2 is ``ambiguous`` with exactly {G2, RB} named (discovery.md §2: at constant platform rate,
    and on every record of one mounting, the damping coupling is a rate bias)."""
    P, splits, ptrue, theta, name = gyro_scenario(effect, strength, seed, control, periods)
    est = gyro_estimation()
    sigma = dict(est.noise_sigma)
    correct_names = GYRO_CORRECT.get(effect, ())
    res, rec = _timed_discovery(GYRO_NOMINAL, P, splits, est, GYRO_LIBRARY, effect, control, strength, seed, theta,
                                correct_names)
    rec.update(parameter=name, effect_estimate=None)
    if effect == "G2":
        rec["correct"] = res.verdict == "ambiguous" and set(res.ambiguous) == {"G2", "RB"}
    elif effect is not None:
        rec["correct"] = res.verdict == "found" and list(res.found[:1]) == [effect]
    else:
        rec["correct"] = not res.found
    if effect is not None and res.accepted and list(res.found[:1]) == [effect]:
        e = res.accepted[0].effect_estimates()
        rec["effect_estimate"] = e[0]["value"] if e else None
        if rec["effect_estimate"] is not None:
            rec["param_rel_error"] = abs(rec["effect_estimate"] - theta) / abs(theta)
    if effect is not None and oracle:
        _add_oracle(rec, GYRO_NOMINAL.with_added(GYRO_TRUTH[effect][0]), P, name, theta, splits, est, sigma)
    return (rec, res) if return_result else rec


def _add_oracle(rec: dict, spec, P, name: str, theta: float, splits, est: EstimationOptions, sigma) -> None:
    """Refit the true structure ``spec`` (nominal values of ``P``, the effect parameter started at θ/2) into ``rec``."""
    PO = spec.build().parameters
    for p in P:
        PO = PO.updated(p.name, value=p.value, vary=p.vary)
    PO = PO.updated(name, value=0.5 * theta, vary=True, scale=abs(theta))
    ora = _oracle(spec, PO, splits, est, sigma)
    rec.update(_oracle_fields(rec["test_score_before"], rec["test_score_after"], ora["score"],
                              rec["test_mse_after"], ora["mse"]))


# --- harness interface ---------------------------------------------------------------------------------------

TITLE = "Self-generated suite: data from the fitted model family (trms.horizontal, trms.newton, gyro.nonlinear)"
FAMILIES = {"yaw": "1-DOF horizontal TRMS, viscous-only yaw friction nominal (15 s, 50 Hz, σ = 1 mrad)",
            "2dof": "2-DOF TRMS without gyroscopic torque and rotor couplings (10 s, 50 Hz, σ = 1 mrad)",
            "gyro": "MEMS gyro, ideal drive, no couplings (40 drive periods, σ = 1e-7 rad)"}
NOTES = ("Data from the same model code, defaults and noise model that the loop fits: a check of the loop's "
         "mechanics, not of generalisation.",
         "Controls (null cases, the noise column): white noise, encoder quantisation, 0.5 white + AR(1) φ = 0.9, a "
         "declared parameter perturbed within bounds, sample-time jitter.",
         "T4 counts T4i or T4 (the truth is the spin-up form); G2 is correct only as `ambiguous {G2, RB}` "
         "(structurally identical on these data).")
_EFFECTS = {"yaw": EFFECTS, "2dof": tuple(TWO_DOF_TRUTH), "gyro": tuple(GYRO_TRUTH)}


def cases(seeds: int = 3, quick: bool = False) -> list[Case]:
    """Every (family, effect, strength, seed) case and the five controls per family and seed.

    ``quick``: seed 0, s = 10, the first effect of each family and the white control of the yaw family.
    """
    if quick:
        out = [Case("selfgen", f, eff[0], 10.0, 0) for f, eff in _EFFECTS.items()]
        return out + [Case("selfgen", "yaw", None, 0.0, 0, "white")]
    out = []
    for seed in range(seeds):
        for fam, effs in _EFFECTS.items():
            out += [Case("selfgen", fam, e, s, seed) for s in (3.0, 10.0) for e in effs]
            out += [Case("selfgen", fam, None, 0.0, seed, c) for c in CONTROLS]
    return out


def run(case: Case) -> dict:
    """One self-generated case: the family's own record plus the harness fields."""
    control = case.noise if case.is_null else None
    if case.family == "yaw":
        rec, res = run_case(make_scenario(case.effect, case.strength or 10.0, seed=case.seed, control=control),
                            return_result=True)
        names, amb = ((case.effect,) if case.effect else ()), ()
    elif case.family == "2dof":
        rec, res = two_dof_case(case.effect, case.strength or 10.0, case.seed, control, return_result=True)
        names, amb = TWO_DOF_CORRECT.get(case.effect, ()), ()
    elif case.family == "gyro":
        rec, res = gyro_case(case.effect, case.strength or 10.0, case.seed, control, return_result=True)
        names = GYRO_CORRECT.get(case.effect, ())
        amb = ("G2", "RB") if case.effect == "G2" else ()
    else:
        raise ValueError(f"selfgen: unknown family {case.family!r} (families: {', '.join(FAMILIES)})")
    keep = {k: v for k, v in rec.items() if k not in ("name", "effect", "strength", "seed", "control")}
    return {**keep, **outcome_fields(res, case, names, ambiguous_ok=amb)}


def thresholds() -> dict:
    """Decision thresholds of this suite (the loop's defaults; each family fixes its library and additions)."""
    return default_thresholds()
