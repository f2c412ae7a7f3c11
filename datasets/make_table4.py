"""Regenerate ``datasets/table4/`` bit for bit: Rahideh Table 3 modes on a synthetic rig richer than any fitted model.

Usage::

    python datasets/make_table4.py            # (re)write datasets/table4/
    python datasets/make_table4.py --check    # regenerate into a temporary folder and compare bytes;
                                              # exit 1 if any file differs, is missing or is extra

The rig (declared once, in :data:`RIG`) is ``trms.lagrange`` with effects that the models fitted in the
Table 4 reproduction (``configs/table4_*.yaml``) lack in one combination or another:

- a pivoted beam of length h = 0.1 m and mass m_h = 0.05 kg (Rahideh eqs. 36–37): yaw inertia
  h²·(m_T1 + m_T2) + m_h·h²/3, inertial pitch–yaw coupling a(α_v) and an Ω_v² yaw torque;
- the complete Lagrangian inertial terms, including the yaw Coriolis torque
  2·(J_2 − J_1)·sin α_v·cos α_v·Ω_h·Ω_v that the printed Newtonian model omits (models.md §3a);
- Stribeck friction (viscous + Coulomb + static breakaway, Rahideh Fig. 7) on both joints;
- a stiffening, asymmetric cubic cable torque c1·α_h + c2·α_h² + c3·α_h³ (Rahideh §2.3 "completely
  non-linear");
- the Rahideh DC-motor chain behind a saturating interface amplifier V = a1·U + a3·u_ref·(U/u_ref)³
  (Rahideh §2.1, Figs 2–3 give the shape, no numbers). The fitted Newton and Lagrange configs treat
  this interface curve as *measured* (as Rahideh measured it) and fix it at the rig's values.

Every number in :data:`RIG` that is not a Table 2 value is a chosen default, not a seed value. Why
an interface gain at all: with a unity interface the Table 3 amplitudes (0.5–2.5 V at the motor
terminals) barely move the Table 2 rig (yaw swings of a few mrad against the breakaway friction), so
none of the compared effects would show; with a1 = 4 the yaw swings up to ≈ 1 rad and the pitch by
≈ 0.1 rad, the order of motion behind the MSEs of Rahideh Table 4.

Sampling and noise as ``datasets/make_synthetic.py``: inputs held over each stored 20 ms sample,
RK4 with 20 steps per sample (the 1 ms step of Rahideh §2.2), angle noise σ = 0.5 mrad white plus
16384 counts/rev quantisation, one seed per mode. Bit-for-bit equality holds for the same library
versions on the same platform.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run from a checkout without installing

from trms_id.data import Dataset, write_dataset  # noqa: E402
from trms_id.data.regenerate import regenerate  # noqa: E402
from trms_id.integrators import IntegratorOptions  # noqa: E402
from trms_id.models.base import Model  # noqa: E402
from trms_id.models.registry import build_model  # noqa: E402
from trms_id.data.synthetic import make_synthetic  # noqa: E402

STORE_DT = 0.02  # s, stored sample time and input hold interval (as datasets/make_synthetic.py)
SUBSTEPS = 20  # RK4 steps per stored sample → 1 ms integration step (Rahideh §2.2)
ANGLE_NOISE = {"sigma": 5e-4, "counts_per_rev": 16384}  # rad; a default, not a seed value
ANGLES = ("alpha_v", "alpha_h")
MODES = (1, 2, 3, 4, 5)  # Rahideh Table 3
SEED_BASE = 400  # noise seed of mode k is SEED_BASE + k

# Interface amplifier of both motor chains: V = a1·U + a3·u_ref·(U/u_ref)³ (terminal volts from the
# commanded volts). a1 = 4, a3 = −0.5 with u_ref = 2.5 V: 10 V − 1.25 V = 8.75 V at U = 2.5 V, monotone
# (dV/dU ≥ a1 + 3·a3 = 2.5 > 0). Chosen defaults: Rahideh Figs 2–3 show a measured curve without numbers.
INTERFACE = {"kind": "dc_motor", "interface": "odd_polynomial", "interface_degree": 3, "u_ref": 2.5}
INTERFACE_VALUES = {"iface_a1_m": 4.0, "iface_a3_m": -0.5, "iface_a1_t": 4.0, "iface_a3_t": -0.5}

# The rig truth, declared once: system, terms, options and every parameter value that differs from
# the model default (all others are the defaults: Rahideh Table 2 geometry, motors, thrust and
# coupling gains). Recorded in every sidecar under meta.rig.
RIG = {
    "system": "trms.lagrange",
    "options": {"h": 0.1, "m_h": 0.05},  # m, kg — defaults (h and m_h are not in Rahideh Table 2)
    "terms": {
        "actuator_main": dict(INTERFACE),
        "actuator_tail": dict(INTERFACE),
        "friction_pitch": {"kind": "stribeck"},
        "friction_yaw": {"kind": "stribeck"},
        "cable": {"kind": "polynomial", "degree": 3},
        # thrust (quadratic, Table 2), gyroscopic (k_g Table 2) and the linear cross-couplings
        # k_t, k_m (Rahideh eqs. 39, 41, Table 2) stay at the trms.lagrange defaults
    },
    "parameters": {
        **INTERFACE_VALUES,
        # Stribeck friction: viscous b, Coulomb F_c, static F_s = 2–2.5·F_c, Stribeck speed 0.05 rad/s.
        # Defaults of the same size as trms.newton's friction defaults (pitch damping ratio ≈ 0.04).
        "b_v": 0.01, "fc_v": 0.001, "fs_v": 0.002, "omega_s_v": 0.05,
        "b_h": 0.01, "fc_h": 0.001, "fs_h": 0.0025, "omega_s_h": 0.05,
        # Cable: the 2e-3 N·m/rad default stiffness near α_h = 0, doubling by α_h = 1 rad, slightly
        # asymmetric (c2 ≠ 0).
        "c1_cable": 0.002, "c2_cable": 0.0005, "c3_cable": 0.002,
    },
}

# What each fitted model of the reproduction lacks relative to the rig (for the README and the report).
MISSING = {
    "trms.newton": "pivot offset h (and its inertial coupling), yaw Coriolis torque, Stribeck (static) friction, "
                   "cubic cable (linear only), Lagrangian shield inertia; rotor couplings in momentum form "
                   "instead of the rig's linear form",
    "trms.lagrange": "Stribeck (static) friction (Coulomb + viscous only), cubic cable (linear only); "
                     "h is estimated, m_h fixed at its 0.02 kg default",
    "trms.chalupa": "pivot offset h, yaw Coriolis torque, gyroscopic torque, any Coulomb/static friction "
                    "(viscous only), the DC-motor dynamics (replaced by a first-order lag + static speed map); "
                    "it has the cubic cable",
    "trms.tf": "every nonlinearity: quadratic thrust, gravity, friction, cable, interface saturation, "
               "and all pitch–yaw coupling (two independent linear transfer functions)",
}


def rig_model() -> Model:
    """The rig model with its declared structure (parameters still at the model defaults)."""
    return build_model(RIG["system"], terms=copy.deepcopy(RIG["terms"]), options=dict(RIG["options"]))


def generate(out: Path) -> list[Path]:
    """Write the five Table 3 mode datasets and the folder README into ``out``."""
    model = rig_model()
    integ = IntegratorOptions("rk4", substeps=SUBSTEPS)
    noise = {o: ANGLE_NOISE for o in ANGLES}
    written = []
    rows = []
    for mode in MODES:
        exp = f"rahideh_mode_{mode}"
        ds = make_synthetic(model, exp, true_params=RIG["parameters"], noise=noise, seed=SEED_BASE + mode,
                            dt=STORE_DT, integrator=integ, name=f"table4_mode_{mode}")
        meta = {**ds.meta, "script": "datasets/make_table4.py", "rig": copy.deepcopy(RIG),
                "fitted_models_lack": dict(MISSING)}
        ds = Dataset(ds.name, ds.t, ds.signals, ds.units, meta)
        written.append(write_dataset(ds, out))
        inputs = ds.meta["inputs"]["experiment"]["description"].split(": ", 1)[-1]
        rows.append(f"| `{ds.name}` | Rahideh Table 3, mode {mode} | {inputs} | "
                    f"{ds['alpha_v'].min():.3f} … {ds['alpha_v'].max():.3f} | "
                    f"{ds['alpha_h'].min():.3f} … {ds['alpha_h'].max():.3f} |")
    readme = out / "README.md"
    readme.write_text(_readme("\n".join(rows)), encoding="utf-8")
    return written + [readme]


def _readme(rows: str) -> str:
    p = RIG["parameters"]
    lack = "\n".join(f"| `{m}` | {why} |" for m, why in MISSING.items())
    return _README.format(
        dt=STORE_DT, sub=SUBSTEPS, sigma=ANGLE_NOISE["sigma"], counts=ANGLE_NOISE["counts_per_rev"],
        h=RIG["options"]["h"], m_h=RIG["options"]["m_h"], rows=rows, lack=lack,
        a1=p["iface_a1_m"], a3=p["iface_a3_m"], uref=INTERFACE["u_ref"],
        friction=", ".join(f"{k} = {p[k]:g}" for k in ("b_v", "fc_v", "fs_v", "omega_s_v", "b_h", "fc_h", "fs_h",
                                                       "omega_s_h")),
        cable=", ".join(f"{k} = {p[k]:g}" for k in ("c1_cable", "c2_cable", "c3_cable")),
        seeds=", ".join(str(SEED_BASE + m) for m in MODES))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate datasets/table4/ bit for bit.")
    ap.add_argument("--check", action="store_true",
                    help="regenerate into a temporary folder and compare bytes with --out; exit 1 on a difference")
    ap.add_argument("--out", type=Path, default=HERE / "table4", help="dataset folder (default: %(default)s)")
    args = ap.parse_args(argv)
    return regenerate(generate, args.out, args.check)


_README = """# Table 4 reproduction data: a synthetic rig richer than the fitted models

Generated by `datasets/make_table4.py` — do not edit; regenerate with `python datasets/make_table4.py`
and verify with `python datasets/make_table4.py --check`. Used by `configs/table4_*.yaml` and
`experiments/table4.py`.

Each dataset is `<name>.csv` (column `t` in s, inputs `u_v`, `u_h` in V, outputs `alpha_v` (pitch) and
`alpha_h` (yaw) in rad) with a sidecar `<name>.yaml` whose `meta` holds the rig truth: `structure`
(every term and option), `true_parameters` (the full parameter vector), `rig` (the declaration in the
script), `x0`, the input specification, integrator, noise and seed.

## The rig

`trms.lagrange` (Rahideh eqs. 14–41) with

- pivoted beam h = {h:g} m, m_h = {m_h:g} kg (not in Rahideh Table 2: chosen defaults);
- Stribeck friction on both joints: {friction} (N·m·s/rad, N·m, rad/s; defaults);
- cubic cable torque: {cable} (N·m/rad^k; defaults);
- Rahideh DC-motor chains (Table 2) behind a saturating interface V = a1·U + a3·u_ref·(U/u_ref)³,
  a1 = {a1:g}, a3 = {a3:g}, u_ref = {uref:g} V (default; Rahideh Figs 2–3 give no numbers);
- quadratic thrust, gyroscopic term and linear cross-couplings at their Table 2 values.

Stored sample time {dt:g} s, inputs held over each sample and integrated with RK4, {sub} steps per
sample. Angle noise: white σ = {sigma:g} rad and {counts} counts/rev quantisation; noise seeds {seeds}.
Mode inputs as Rahideh Table 3 with zero offset and phase (defaults), 20 s each.

| dataset | source | inputs | pitch range (rad) | yaw range (rad) |
|---|---|---|---|---|
{rows}

## Effects the rig has that the fitted models lack

The fitted Newton and Lagrange models use the same interface curve, fixed at the rig's values (it is
treated as measured, as in Rahideh §2.1); Chalupa's and the transfer-function model absorb it in their
own static maps and gains.

| fitted model | lacks |
|---|---|
{lack}
"""


if __name__ == "__main__":
    sys.exit(main())
