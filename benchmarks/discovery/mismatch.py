"""Mismatch suite: data from independent simulators whose structure and parameters differ from the fitted models.

Families (``FAMILIES``):

* ``2dof`` — truth :class:`~benchmarks.discovery.simulators.TwoRotorRig` (DC-motor rotors with a compressing
  power interface V = U − c₃U³, thrust with a linear inflow term, parameters drawn off the defaults per seed);
  fitted ``trms.newton`` without gyroscopic torque and rotor couplings, viscous friction, the default DC-motor
  chain and quadratic thrust, with the rotor inertias, load coefficients, thrust coefficients, friction and
  cable stiffness free (started at the model defaults). Undeclared effects: yaw Coulomb–Stribeck friction (T1h
  or the role effect stribeck@omega_h), cubic cable (T2), a transport delay of the yaw input (T5h, the thrust-lag
  form, or the role effect delay@u_h), the main rotor's reaction torque on yaw (T4i or T4; the truth mixes
  spin-up and drag reaction).
* ``gyro`` — truth :class:`~benchmarks.discovery.simulators.RateGyro` (small-angle sense axis, drive with a small
  second harmonic, frequency split, Q, inertia ratio and drive amplitude drawn per seed); fitted
  ``gyro.nonlinear`` with an ideal drive at the (measured) drive frequency, ω_x, Q_x and J_zz free.
  Undeclared effects: quadrature stiffness (G1), damping coupling (correct verdict ``ambiguous {G2, RB}``:
  identical to a rate bias on these records).

Every case of one seed shares the rig, its parameters and its inputs (effect cases and null cases are paired);
inputs are drawn per seed (random steps and sines). Strength s = max over outputs of RMS(y_with − y_without)/σ on
the first training record (clean), set by scaling the effect's amplitude (secant steps). Null cases carry white,
coloured (0.5σ white + AR(1) φ = 0.995) or drift noise. Discovery runs with the tool's default options and its
default library for the model (``library_for``: everything that applies, site effects and role effects), so
nothing is chosen for this benchmark.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

try:
    from trms_id.discovery import DiscoveryOptions, ModelSpec, discover
except ImportError:  # main before issue 13 (the baseline row): the loop lived in trms_id.analysis.discovery
    from trms_id.analysis.discovery import DiscoveryOptions, ModelSpec, discover
from trms_id.estimation import EstimationOptions, Experiment
from trms_id.integrators import IntegratorOptions

from . import simulators as S
from .common import fix_all_but, loop_options, size_to_strength, stream
from .harness import Case, default_thresholds, outcome_fields

TITLE = "Mismatch suite: independent simulators (NumPy/SciPy) with structure and parameters off the fitted models"
FAMILIES = {
    "2dof": "TRMS-like 2-DOF rig (DC rotors with interface nonlinearity, thrust with inflow term) fitted by "
            "trms.newton (10 s records at 50 Hz, σ = 1 mrad, 2 train / 1 validation / 1 test)",
    "gyro": "vibratory rate gyro (small-angle sense axis, drive harmonic) fitted by gyro.nonlinear, ideal drive "
            "(40 drive periods, 20 samples per period, σ = 1e-7 rad, 2 train / 1 validation)",
}
#: effect label -> library effects that count as the injected effect
EFFECTS = {
    "2dof": {"yaw_coulomb": ("T1h", "stribeck@omega_h"), "cubic_cable": ("T2",),
             "yaw_input_delay": ("T5h", "delay@u_h"),
             "main_reaction_yaw": ("T4i", "T4")},
    "gyro": {"quadrature": ("G1",), "zero_rate_output": ("G2", "RB")},
}
#: effects whose correct verdict is an ambiguity between exactly these library effects
AMBIGUOUS_OK = {"zero_rate_output": ("G2", "RB")}
NOISES = ("white", "coloured", "drift")
STRENGTHS = (3.0, 10.0)
NOTES = (
    "Correct verdict: `found` with the injected effect first (T4: T4i or T4; zero-rate output: `ambiguous "
    "{G2, RB}`); null: `nothing_missing` (or `no_candidates`). `ambiguous` on a null is a false alarm.",
    "Top-1: the first candidate of the first iteration's ranking is one of the correct library effects.",
    "The fitted nominal cannot reproduce the truth exactly even without the effect (interface nonlinearity, "
    "inflow thrust term, drive harmonic): the null cases' training score before discovery (MSE/σ² per output, "
    "`train_score_before` in the records) shows that floor.",
)

SIGMA_2DOF = 1e-3  # rad on both angles (encoder-class; a benchmark choice)
DT_2DOF, DURATION_2DOF = 0.02, 10.0  # s
SIGMA_GYRO = 1e-7  # rad on θ_x
GYRO_PERIODS, GYRO_PER_PERIOD = 40, 20
OMEGA_0 = 2 * math.pi * 1e4  # rad/s, the time unit of the gyro records (the fitted model's default frequency)


def cases(seeds: int = 20, quick: bool = False) -> list[Case]:
    """Effect cases at s ∈ {3, 10} and null cases of each noise kind, ``seeds`` each, for both families.

    ``quick``: seed 0 only — at s = 10 one effect per family, and the white null of the 2-DOF family.
    """
    if quick:
        return [Case("mismatch", "2dof", "cubic_cable", 10.0, 0), Case("mismatch", "gyro", "quadrature", 10.0, 0),
                Case("mismatch", "2dof", None, 0.0, 0, "white")]
    out = []
    for seed in range(seeds):
        for fam, effs in EFFECTS.items():
            out += [Case("mismatch", fam, e, s, seed) for s in STRENGTHS for e in effs]
            out += [Case("mismatch", fam, None, 0.0, seed, n) for n in NOISES]
    return out


def thresholds() -> dict:
    return default_thresholds()


def discovery_options() -> DiscoveryOptions:
    """The tool's defaults (library: every effect that applies to the model); one refit worker, because the
    harness already runs one case per core."""
    return loop_options()


def run(case: Case) -> dict:
    """Build the case's data with the independent simulator, run discovery, return the record."""
    if case.family == "2dof":
        spec, P, splits, est, truth = two_rotor_case(case)
    elif case.family == "gyro":
        spec, P, splits, est, truth = gyro_case(case)
    else:
        raise ValueError(f"mismatch: unknown family {case.family!r} (families: {', '.join(FAMILIES)})")
    res = discover(spec, P, splits, est, discovery_options())
    names = EFFECTS[case.family].get(case.effect, ()) if case.effect else ()
    rec = outcome_fields(res, case, names, ambiguous_ok=AMBIGUOUS_OK.get(case.effect, ()))
    rec["truth"] = truth
    est_vals = rec.get("effect_estimates") or []
    if case.effect == "cubic_cable" and rec["correct"] and est_vals:
        rec["param_rel_error"] = abs(est_vals[0]["value"] - truth["k3"]) / truth["k3"]
    return rec


# --- 2-DOF rig ------------------------------------------------------------------------------------------------

TWO_DOF_TERMS = {"gyroscopic": None, "coupling_main_yaw": None, "coupling_tail_pitch": None,
                 "friction_pitch": {"kind": "viscous", "b": 0.01}, "friction_yaw": {"kind": "viscous", "b": 0.01}}
TWO_DOF_NOMINAL = ModelSpec("trms.newton", terms=TWO_DOF_TERMS)
TWO_DOF_FREE = ("J_mr", "k_tv", "J_tr", "k_th", "k_fvp", "k_fhp", "k_fhn", "b_v", "b_h", "k_cable")
TWO_DOF_OUTPUTS = ("alpha_v", "alpha_h")
# No test split: a benchmark case is judged by its verdict and ranking, which use training and validation data
# only, and every refit would pay for the test records' held-out initial-state fits.
TWO_DOF_RECORDS = {"train": ("steps", "sines"), "validation": ("steps",)}


def draw_rig(seed: int) -> S.TwoRotorRig:
    """The seed's rig: Rahideh-like rotors and beam with every identified quantity drawn off the defaults."""
    rng = stream(seed, "rig")
    lu = S.log_uniform
    main = S.Rotor(J=lu(rng, 1.272e-4, 1.25), B=lu(rng, 4.5e-5, 1.25), k_L=lu(rng, 8.7e-7, 1.25),
                   k_p=lu(rng, 1.62e-5, 1.25), k_n=1.08e-5)
    main = replace(main, k_lin=main.k_p * rng.uniform(0.0, 4.0), c3=rng.uniform(0.0, 1e-3))
    tail = S.Rotor(J=lu(rng, 2.48e-5, 1.25), B=lu(rng, 2.3e-5, 1.25), k_L=lu(rng, 3.6e-7, 1.25),
                   k_p=lu(rng, 1.84e-6, 1.25), k_n=lu(rng, 2.2e-7, 1.5))
    tail = replace(tail, k_lin=tail.k_p * rng.uniform(0.0, 4.0), c3=rng.uniform(0.0, 1e-3))
    return S.TwoRotorRig(main, tail, b_v=lu(rng, 0.01, 2.0), b_h=lu(rng, 0.006, 2.0), k_c=lu(rng, 2e-3, 1.5))


def _two_rotor_inputs(seed: int, t: np.ndarray) -> dict[str, list[np.ndarray]]:
    rng = stream(seed, "inputs-2dof")
    out: dict[str, list[np.ndarray]] = {}
    for split, kinds in TWO_DOF_RECORDS.items():
        out[split] = []
        for kind in kinds:
            if kind == "sines":
                uv = S.sine(t, rng.uniform(0.8, 1.5), rng.uniform(0.1, 0.3), rng.uniform(3.5, 4.5),
                            rng.uniform(0, 2 * np.pi))
                uh = S.sine(t, rng.uniform(1.5, 3.0), rng.uniform(0.1, 0.3), 0.0, rng.uniform(0, 2 * np.pi))
            else:
                uv = S.random_steps(t, rng, 2.5, 5.5, (1.0, 3.0))
                uh = S.random_steps(t, rng, -3.0, 3.0, (1.0, 3.0))
            out[split].append(np.column_stack([uv, uh]))
    return out


def _with_effect(rig: S.TwoRotorRig, effect: str | None, theta: float, seed: int) -> S.TwoRotorRig:
    """The rig with the undeclared effect at amplitude θ (shape drawn per seed)."""
    if effect is None:
        return rig
    rng = stream(seed, "shape", effect)
    if effect == "yaw_coulomb":
        return replace(rig, fc_h=theta, fs_ratio=rng.uniform(1.0, 1.5), omega_s=S.log_uniform(rng, 0.05, 2.0),
                       eps_h=S.log_uniform(rng, 0.008, 2.5))
    if effect == "cubic_cable":
        return replace(rig, k3=theta)
    if effect == "yaw_input_delay":
        return replace(rig, tau_t=theta)
    if effect == "main_reaction_yaw":
        return replace(rig, k_react=theta, drag_ratio=rng.uniform(0.0, 0.5))
    raise ValueError(f"mismatch 2dof: unknown effect {effect!r}")


_THETA0_2DOF = {"yaw_coulomb": 2e-4, "cubic_cable": 2e-3, "yaw_input_delay": 0.03, "main_reaction_yaw": 2e-5}


def two_rotor_case(case: Case):
    """(nominal spec, start parameters, splits, estimation options, truth) of one 2-DOF case."""
    t = np.arange(0.0, DURATION_2DOF + 1e-9, DT_2DOF)
    rig = draw_rig(case.seed)
    U = _two_rotor_inputs(case.seed, t)
    theta, s_real = 0.0, 0.0
    if case.effect is not None:
        base = rig.simulate(t, U["train"][0])

        def strength(th: float) -> float:
            y = _with_effect(rig, case.effect, th, case.seed).simulate(t, U["train"][0])
            return float(np.max(np.sqrt(np.mean((y - base) ** 2, axis=0))) / SIGMA_2DOF)

        theta, s_real = size_to_strength(strength, _THETA0_2DOF[case.effect], case.strength)
    truth_rig = _with_effect(rig, case.effect, theta, case.seed)
    splits: dict[str, list[Experiment]] = {}
    for split, Us in U.items():
        splits[split] = []
        for i, Ui in enumerate(Us):
            y = truth_rig.simulate(t, Ui)
            noise = case.noise if case.is_null else "white"
            rng = stream(case.seed, "noise", case.family, str(case.effect), noise, split, str(i))
            Y = np.column_stack([S.add_noise(y[:, j], SIGMA_2DOF, noise, rng) for j in range(2)])
            splits[split].append(Experiment(f"{split}{i}", t, Ui, Y, TWO_DOF_OUTPUTS,
                                            {"alpha_v": float(Y[0, 0]), "alpha_h": float(Y[0, 1])},
                                            TWO_DOF_OUTPUTS))
    P = fix_all_but(TWO_DOF_NOMINAL.build().parameters, TWO_DOF_FREE)
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions(method="rk4", substeps=2),
                            noise_sigma={o: SIGMA_2DOF for o in TWO_DOF_OUTPUTS}, max_iter=200, threads=1)
    truth = {"theta": theta, "strength_realised": s_real, **_rig_dict(truth_rig)}
    return TWO_DOF_NOMINAL, P, splits, est, truth


def _rig_dict(rig: S.TwoRotorRig) -> dict[str, Any]:
    d = {k: getattr(rig, k) for k in ("b_v", "b_h", "k_c", "fc_h", "fs_ratio", "omega_s", "eps_h", "k3", "tau_t",
                                      "k_react", "drag_ratio")}
    for name in ("main", "tail"):
        r = getattr(rig, name)
        d.update({f"{name}_{k}": getattr(r, k) for k in ("J", "B", "k_L", "k_p", "k_n", "k_lin", "c3")})
    return {k: float(v) for k, v in d.items()}


# --- rate gyro ----------------------------------------------------------------------------------------------------

GYRO_NOMINAL_OPTIONS = {"time_scale": 1.0 / OMEGA_0, "drive": "ideal"}
GYRO_NOMINAL = ModelSpec("gyro.nonlinear", options=GYRO_NOMINAL_OPTIONS)
GYRO_FREE = ("omega_xn", "Q_x", "J_zz")
GYRO_RECORDS = {"train": ("constant", "sine"), "validation": ("sine",)}


def draw_gyro(seed: int) -> S.RateGyro:
    rng = stream(seed, "gyro")
    wz = 1.0 + rng.uniform(-0.02, 0.02)  # drive frequency off the nominal 10 kHz
    return S.RateGyro(omega_x=wz * (1.0 + rng.uniform(-0.004, 0.004)), omega_z=wz, Q_x=rng.uniform(30.0, 80.0),
                      ratio=rng.uniform(1.7, 2.3), Z0=rng.uniform(0.8e-3, 1.2e-3), h2=rng.uniform(0.0, 0.01),
                      omega_0=OMEGA_0)


def _gyro_rates(seed: int, tau: np.ndarray) -> dict[str, list[tuple[Any, Any]]]:
    """Per record: (Ω_y(τ) rad/s, Ω̇_y(τ) rad/s²) callables of model time τ."""
    rng = stream(seed, "inputs-gyro")
    te = float(tau[-1])
    out: dict[str, list] = {}
    for split, kinds in GYRO_RECORDS.items():
        out[split] = []
        for kind in kinds:
            w0 = rng.uniform(5.0, 15.0) * rng.choice([-1.0, 1.0])
            if kind == "constant":
                out[split].append((lambda x, w0=w0: w0 + 0.0 * x, lambda x: 0.0 * x))
            else:
                a, f = rng.uniform(2.0, 5.0), rng.uniform(0.5, 1.5)
                out[split].append((lambda x, w0=w0, a=a, f=f: w0 + a * np.sin(2 * np.pi * f * x / te),
                                   lambda x, a=a, f=f: a * 2 * np.pi * f / te * np.cos(2 * np.pi * f * x / te)
                                   * OMEGA_0))
    return out


def _with_gyro_effect(g: S.RateGyro, effect: str | None, theta: float) -> S.RateGyro:
    if effect is None:
        return g
    field = {"quadrature": "kappa", "zero_rate_output": "nu"}[effect]
    return replace(g, **{field: theta})


_THETA0_GYRO = {"quadrature": 4e-6, "zero_rate_output": 0.2}


def gyro_case(case: Case):
    """(nominal spec, start parameters, splits, estimation options, truth) of one gyro case."""
    tau = np.arange(0, GYRO_PERIODS * 2 * np.pi + 1e-9, 2 * np.pi / GYRO_PER_PERIOD)
    g = draw_gyro(case.seed)
    rates = _gyro_rates(case.seed, tau)
    theta, s_real = 0.0, 0.0
    if case.effect is not None:
        r0, rd0 = rates["train"][1]  # the changing-rate record: every effect shows on it
        base = g.simulate(tau, r0, rd0)

        def strength(th: float) -> float:
            y = _with_gyro_effect(g, case.effect, th).simulate(tau, r0, rd0)
            return float(np.sqrt(np.mean((y - base) ** 2)) / SIGMA_GYRO)

        theta, s_real = size_to_strength(strength, _THETA0_GYRO[case.effect], case.strength)
    truth = _with_gyro_effect(g, case.effect, theta)
    splits: dict[str, list[Experiment]] = {}
    for split, recs in rates.items():
        splits[split] = []
        for i, (r, rd) in enumerate(recs):
            y = truth.simulate(tau, r, rd)
            noise = case.noise if case.is_null else "white"
            rng = stream(case.seed, "noise", case.family, str(case.effect), noise, split, str(i))
            yn = S.add_noise(y, SIGMA_GYRO, noise, rng)
            z = 0 * tau
            Ui = np.column_stack([z, r(tau), z, z, rd(tau), z])
            splits[split].append(Experiment(f"{split}{i}", tau, Ui, yn[:, None], ("theta_x",), {}, "none"))
    P = fix_all_but(GYRO_NOMINAL.build().parameters.with_values({"Q_x": 50.0, "Q_y": 50.0,
                                                                  "omega_zn": g.omega_z * OMEGA_0}), GYRO_FREE)
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions(method="rk4", substeps=4),
                            noise_sigma={"theta_x": SIGMA_GYRO}, max_iter=200, threads=1)
    info = {"theta": theta, "strength_realised": s_real,
            **{k: float(getattr(truth, k)) for k in ("omega_x", "omega_z", "Q_x", "ratio", "Z0", "h2", "kappa", "nu",
                                                    "gamma")}}
    return GYRO_NOMINAL, P, splits, est, info
