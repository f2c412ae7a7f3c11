"""Generic-effect suite: user model files with names unlike ours, effects found through roles (discovery.md §5).

Families (``FAMILIES``):

* ``sled`` — the user model ``models/sled.py`` (a mass on a spring driven by a voltage-controlled force: states
  ``pos``, ``spd``, input ``cmd``, output ``pos_m``); truth :class:`~benchmarks.discovery.simulators.Carriage`
  with mass, damping, stiffness and force gain drawn per seed. Undeclared effects: Coulomb friction on the speed
  (``coulomb@spd``, or ``stribeck@spd``), a transport delay of the command (``delay@cmd``), a dead-zone of the
  command (``deadzone@cmd``), hardening stiffness (``cubic@pos``).
* ``vessels`` — the user model ``models/vessels.py`` (two vessels in cascade, Torricelli outflow, pump input
  ``pump``, lower level ``level`` measured); truth :class:`~benchmarks.discovery.simulators.TwoTanks` with
  areas, outlets and pump gain drawn per seed. Undeclared effects: overflow of the measured (lower) vessel above
  a level (``overflow@lower``), pump saturation (``saturation@pump``), a level-sensor offset (``offset@level``).

The library is the one the tool gives any model by default (``trms_id.effects.library_for``: generic role effects;
no TRMS/gyro names apply), and discovery runs with the tool's default options. Cases of one seed share
the truth's parameters and inputs; strengths, noise kinds and counting as in the mismatch suite.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

try:
    from trms_id.discovery import DiscoveryOptions, ModelSpec, discover
except ImportError:  # main before issue 13 (the baseline row): the loop lived in trms_id.analysis.discovery
    from trms_id.analysis.discovery import DiscoveryOptions, ModelSpec, discover
from trms_id.estimation import EstimationOptions, Experiment
from trms_id.integrators import IntegratorOptions
from trms_id.models.registry import load_system_file

from . import simulators as S
from .common import fix_all_but, loop_options, size_to_strength, stream
from .harness import Case, default_thresholds, outcome_fields

HERE = Path(__file__).resolve().parent
TITLE = "Generic-effect suite: user models (a sled on a spring, two vessels) and role-based effects"
FAMILIES = {
    "sled": "user model models/sled.py (mass–spring–damper driven by a command voltage), 10 s at 50 Hz, "
            "σ = 1 mm, 2 train / 1 validation",
    "vessels": "user model models/vessels.py (two vessels, Torricelli outflow, lower level measured), 600 s at "
               "1 Hz, σ = 1 mm, 2 train / 1 validation",
}
EFFECTS = {
    "sled": {"coulomb": ("coulomb@spd", "stribeck@spd"), "input_delay": ("delay@cmd",),
             "deadzone": ("deadzone@cmd",), "hardening": ("cubic@pos",)},
    "vessels": {"overflow": ("overflow@lower",), "pump_saturation": ("saturation@pump",),
                "level_offset": ("offset@level",)},
}
NOISES = ("white", "coloured", "drift")
STRENGTHS = (3.0, 10.0)
NOTES = (
    "Correct verdict: `found` with one of the listed library effects first; null: `nothing_missing`, "
    "`unexplained` or `no_candidates`. `ambiguous` on a null is a false alarm.",
    "The models are user files with names unlike the built-in ones; the candidates come from the roles the "
    "library derives from the equations (velocity, position, storages, input, output).",
    "The `drift` null noise (a random walk per record) is not the library's output drift (one rate for every "
    "record): the null's wander does not repeat on the validation record.",
)

SIGMA_SLED, DT_SLED, DURATION_SLED = 1e-3, 0.02, 10.0  # m, s, s
SIGMA_VESSELS, DT_VESSELS, DURATION_VESSELS = 1e-3, 1.0, 600.0  # m, s, s
# No test split (see mismatch.TWO_DOF_RECORDS): verdicts and rankings use training and validation data only.
RECORDS = {"train": ("steps", "sines"), "validation": ("steps",)}


def cases(seeds: int = 20, quick: bool = False) -> list[Case]:
    """Effect cases at s ∈ {3, 10} and null cases of each noise kind, ``seeds`` each, for both families.

    ``quick``: seed 0 only — at s = 10 one effect per family, and the white null of the sled.
    """
    if quick:
        return [Case("generic", "sled", "coulomb", 10.0, 0), Case("generic", "vessels", "overflow", 10.0, 0),
                Case("generic", "sled", None, 0.0, 0, "white")]
    out = []
    for seed in range(seeds):
        for fam, effs in EFFECTS.items():
            out += [Case("generic", fam, e, s, seed) for s in STRENGTHS for e in effs]
            out += [Case("generic", fam, None, 0.0, seed, n) for n in NOISES]
    return out


def thresholds() -> dict:
    return default_thresholds()


def discovery_options() -> DiscoveryOptions:
    """The tool's defaults; one refit worker (the harness runs one case per core)."""
    return loop_options()


def run(case: Case) -> dict:
    if case.family == "sled":
        spec, P, splits, est, truth = sled_case(case)
    elif case.family == "vessels":
        spec, P, splits, est, truth = vessels_case(case)
    else:
        raise ValueError(f"generic: unknown family {case.family!r} (families: {', '.join(FAMILIES)})")
    res = discover(spec, P, splits, est, discovery_options())
    names = EFFECTS[case.family].get(case.effect, ()) if case.effect else ()
    rec = outcome_fields(res, case, names)
    rec["truth"] = truth
    return rec


def _experiments(case: Case, truth_sim, inputs: dict, t: np.ndarray, sigma: float, output: str,
                 free: tuple[str, ...] | str, x0) -> dict[str, list[Experiment]]:
    splits: dict[str, list[Experiment]] = {}
    for split, Us in inputs.items():
        splits[split] = []
        for i, u in enumerate(Us):
            y = truth_sim(u, split, i)
            noise = case.noise if case.is_null else "white"
            rng = stream(case.seed, "noise", case.family, str(case.effect), noise, split, str(i))
            yn = S.add_noise(y, sigma, noise, rng)
            splits[split].append(Experiment(f"{split}{i}", t, u[:, None], yn[:, None], (output,), x0(yn), free))
    return splits


# --- sled (carriage on a spring) ------------------------------------------------------------------------------

SLED_SPEC = ModelSpec(load_system_file(HERE / "models" / "sled.py"))
# the force gain is a datasheet value the user fixes: only gain/mass, damp/mass, stiff/mass are identifiable
SLED_FREE = ("mass", "damp", "stiff")


def draw_sled(seed: int) -> S.Carriage:
    rng = stream(seed, "sled")
    return S.Carriage(m=S.log_uniform(rng, 2.0, 1.5), c=S.log_uniform(rng, 4.0, 1.5), k=S.log_uniform(rng, 40.0, 1.5),
                      g_u=S.log_uniform(rng, 2.0, 1.3))


def _sled_inputs(seed: int, t: np.ndarray) -> dict[str, list[np.ndarray]]:
    rng = stream(seed, "inputs-sled")
    out: dict[str, list[np.ndarray]] = {}
    for split, kinds in RECORDS.items():
        out[split] = []
        for kind in kinds:
            if kind == "steps":
                out[split].append(S.random_steps(t, rng, -4.0, 4.0, (0.3, 1.5)))
            else:
                out[split].append(S.sine(t, rng.uniform(1.5, 4.0), rng.uniform(0.2, 0.8), 0.0, rng.uniform(0, 6.3))
                                  + S.sine(t, rng.uniform(0.5, 1.5), rng.uniform(1.0, 2.0), 0.0, rng.uniform(0, 6.3)))
    return out


def _sled_effect(c: S.Carriage, effect: str | None, theta: float, seed: int, t: np.ndarray) -> S.Carriage:
    if effect is None:
        return c
    rng = stream(seed, "shape", effect)
    if effect == "coulomb":
        return replace(c, fc=theta, eps=S.log_uniform(rng, 3e-3, 2.0))
    if effect == "input_delay":
        return replace(c, tau=theta)
    if effect == "deadzone":
        return replace(c, dead=theta)
    if effect == "hardening":
        return replace(c, k3=theta)
    raise ValueError(f"generic sled: unknown effect {effect!r}")


_THETA0_SLED = {"coulomb": 0.1, "input_delay": 0.02, "deadzone": 0.1, "hardening": 100.0}


def sled_case(case: Case):
    t = np.arange(0.0, DURATION_SLED + 1e-9, DT_SLED)
    sled = draw_sled(case.seed)
    U = _sled_inputs(case.seed, t)
    theta, s_real = 0.0, 0.0
    if case.effect is not None:
        base = sled.simulate(t, U["train"][0])

        def strength(th: float) -> float:
            y = _sled_effect(sled, case.effect, th, case.seed, t).simulate(t, U["train"][0])
            return float(np.sqrt(np.mean((y - base) ** 2)) / SIGMA_SLED)

        theta, s_real = size_to_strength(strength, _THETA0_SLED[case.effect], case.strength,
                                         upper=3.5 if case.effect == "deadzone" else None)
    truth = _sled_effect(sled, case.effect, theta, case.seed, t)
    splits = _experiments(case, lambda u, split, i: truth.simulate(t, u), U, t, SIGMA_SLED, "pos_m",
                          ("pos", "spd"), lambda y: {"pos": float(y[0]), "spd": 0.0})
    P = fix_all_but(SLED_SPEC.build().parameters, SLED_FREE)
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions(method="rk4", substeps=2),
                            noise_sigma={"pos_m": SIGMA_SLED}, max_iter=200, threads=1)
    info = {"theta": theta, "strength_realised": s_real,
            **{k: float(getattr(truth, k)) for k in ("m", "c", "k", "g_u", "fc", "eps", "k3", "tau", "dead",
                                                    "drift")}}
    return SLED_SPEC, P, splits, est, info


# --- two vessels (tanks) ------------------------------------------------------------------------------------------

VESSELS_SPEC = ModelSpec(load_system_file(HERE / "models" / "vessels.py"))
VESSELS_FREE = ("q_gain", "c_up", "c_low")


def draw_vessels(seed: int) -> S.TwoTanks:
    rng = stream(seed, "vessels")
    return S.TwoTanks(area=S.log_uniform(rng, 0.015, 1.3), a1=S.log_uniform(rng, 5e-5, 1.3),
                      a2=S.log_uniform(rng, 5e-5, 1.3), g_p=S.log_uniform(rng, 3e-5, 1.2))


def _vessels_inputs(seed: int, t: np.ndarray) -> dict[str, list[np.ndarray]]:
    rng = stream(seed, "inputs-vessels")
    out: dict[str, list[np.ndarray]] = {}
    for split, kinds in RECORDS.items():
        out[split] = []
        for kind in kinds:
            if kind == "steps":
                out[split].append(S.random_steps(t, rng, 1.0, 5.0, (40.0, 120.0)))
            else:
                out[split].append(S.sine(t, rng.uniform(1.0, 2.0), rng.uniform(1 / 300, 1 / 120), 3.0,
                                         rng.uniform(0, 6.3)))
    return out


def _steady(v: S.TwoTanks, u: float) -> tuple[float, float]:
    """Steady levels (m) at pump command u (V): q_in = a·√(2g·h) in both vessels."""
    q = v.g_p * u
    return (q / v.a1) ** 2 / (2 * S.G), (q / v.a2) ** 2 / (2 * S.G)


def _vessels_effect(v: S.TwoTanks, effect: str | None, theta: float, seed: int, h_train: np.ndarray,
                    u_train: np.ndarray) -> S.TwoTanks:
    if effect is None:
        return v
    rng = stream(seed, "shape", effect)
    if effect == "overflow":
        # a weir at a level the lower vessel passes on the first training record (between its 55 and 80 %
        # quantiles), spilling θ·(h − H) m³/s per m above it
        return replace(v, h_max=float(np.quantile(h_train, rng.uniform(0.55, 0.8))), c_over=theta, over_tank=2)
    if effect == "pump_saturation":
        # θ = fraction of the record's peak command the pump cannot deliver
        return replace(v, u_max=float(np.max(u_train)) * (1.0 - min(theta, 0.95)))
    if effect == "level_offset":
        return replace(v, offset=theta * rng.choice([-1.0, 1.0]))
    raise ValueError(f"generic vessels: unknown effect {effect!r}")


_THETA0_VESSELS = {"overflow": 1e-4, "pump_saturation": 0.1, "level_offset": 3e-3}


def vessels_case(case: Case):
    t = np.arange(0.0, DURATION_VESSELS + 1e-9, DT_VESSELS)
    v = draw_vessels(case.seed)
    U = _vessels_inputs(case.seed, t)
    rng0 = stream(case.seed, "initial-vessels")
    # every record starts from the steady state of its first command, perturbed (the rig was running before)
    h0s = {split: [tuple(h * rng0.uniform(0.7, 1.3) for h in _steady(v, float(u[0]))) for u in Us]
           for split, Us in U.items()}
    theta, s_real = 0.0, 0.0
    if case.effect is not None:
        u0 = U["train"][0]
        base_sim = replace(v, h0=h0s["train"][0])
        base = base_sim.simulate(t, u0)
        h_train = base_sim.levels(t, u0)[:, 1]

        def strength(th: float) -> float:
            eff = _vessels_effect(v, case.effect, th, case.seed, h_train, u0)
            y = replace(eff, h0=h0s["train"][0]).simulate(t, u0)
            return float(np.sqrt(np.mean((y - base) ** 2)) / SIGMA_VESSELS)

        # Caps: a pump cannot lose more than 95 % of its command; a weir spilling faster than the vessel's
        # 1/100-sample time constant already clips the level at its crest, so its strength saturates there (a
        # crest near the record's peak cannot reach s = 10: the record keeps the realised strength), and a
        # larger θ only makes the truth stiff.
        upper = {"pump_saturation": 0.95, "overflow": 100.0 * v.area / DT_VESSELS}.get(case.effect)
        theta, s_real = size_to_strength(strength, _THETA0_VESSELS[case.effect], case.strength, upper=upper)
        truth = _vessels_effect(v, case.effect, theta, case.seed, h_train, u0)
    else:
        truth = v
    splits = _experiments(case, lambda u, split, i: replace(truth, h0=h0s[split][i]).simulate(t, u), U, t,
                          SIGMA_VESSELS, "level", ("upper", "lower"),
                          lambda y: {"upper": float(max(y[0], 0.01)), "lower": float(max(y[0], 0.01))})
    P = fix_all_but(VESSELS_SPEC.build().parameters, VESSELS_FREE)
    est = EstimationOptions(shooting_interval=10, integrator=IntegratorOptions(method="rk4", substeps=2),
                            noise_sigma={"level": SIGMA_VESSELS}, max_iter=200, threads=1)
    info: dict[str, Any] = {"theta": theta, "strength_realised": s_real,
                            **{k: float(getattr(truth, k)) for k in ("area", "a1", "a2", "g_p", "h_max", "c_over",
                                                                    "u_max", "offset", "over_tank")}}
    return VESSELS_SPEC, P, splits, est, info
