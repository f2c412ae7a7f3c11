"""``trms.lagrange``: the Lagrangian 2-DOF twin-rotor model (models.md §3b, Rahideh eqs. 14–41).

Mass-matrix form M(q)·[dΩ_v/dt, dΩ_h/dt] = τ(q, q̇, u) with (a = h·(m_T1·l_T1·sin α_v − m_T2·l_T2·cos α_v))::

    M = [[J_1 + J_2, a], [a, J_1·cos²α_v + J_2·sin²α_v + h²·(m_T1 + m_T2) + J_3]],   J_3 = m_h·h²/3
    τ_v = ΣM_v − g·(m_T1·l_T1·cos α_v + m_T2·l_T2·sin α_v) − (J_1 − J_2)·sin α_v·cos α_v·Ω_h²
    τ_h = ΣM_h − h·(m_T1·l_T1·cos α_v + m_T2·l_T2·sin α_v)·Ω_v² − 2·(J_2 − J_1)·sin α_v·cos α_v·Ω_h·Ω_v

ΣM_v and ΣM_h are the external torques collected on the ``pitch`` and ``yaw`` channels (thrust, friction,
cable, gyroscopic, couplings: Rahideh eqs. 39, 41). Centrifugal and Coriolis terms are part of the
mechanics here, so this system has no ``centrifugal``/``coriolis_yaw`` slots.

Options
-------
``form``: ``"dae"`` (default) — the accelerations are algebraic variables ``omega_v_dot``,
``omega_h_dot`` with 0 = M(q)·z − τ, a semi-explicit index-1 DAE (linear in z); ``"ode"`` — the explicit
inverse of the 2×2 mass matrix (Rahideh eqs. 38, 40).
``h`` (m), ``m_h`` (kg): offset and mass of the pivoted beam; not in Table 2, so they are parameters
with defaults h = 0 (then the mechanics coincide with ``trms.newton`` with ``coriolis_yaw`` on and
``shield_inertia: lagrange``) and m_h = 0.02 kg (a default), both fixed unless a configuration frees them.
``geometry``: as for ``trms.newton``.

Sites are those of ``trms.newton``. Slots and defaults are those of ``trms.newton`` except: no
``centrifugal``/``coriolis_yaw``; the cross-couplings default to ``linear`` (τ = k_t_lin·ω_t on pitch,
k_m_lin·ω_m·cos α_v on yaw, N·m·s/rad: Rahideh's k_t, k_m of eqs. 39, 41, named apart from the
momentum-form gains k_t, k_m of ``trms.newton``, N·m·s²/rad).
"""

from __future__ import annotations

from typing import Any, Mapping

import casadi as ca

from ..errors import ModelError
from .base import ModelBuilder, Slot, System
from .registry import register_system
from .trms_geometry import TrmsGeometry, declare_geometry
from .trms_newton import (apply_rotors, beam_outputs, declare_inputs, declare_pitch_states, declare_yaw_states,
                          external_torques, newton_slots, two_dof_sites)

FORMS = ("dae", "ode")


def lagrange_slots() -> dict[str, Slot]:
    slots = {k: v for k, v in newton_slots().items() if k not in ("centrifugal", "coriolis_yaw")}
    slots["coupling_tail_pitch"] = Slot("coupling", "tail_pitch", "linear", "tail rotor → pitch coupling k_t_lin·ω_t")
    slots["coupling_main_yaw"] = Slot("coupling", "main_yaw", "linear", "main rotor → yaw coupling k_m_lin·ω_m·cos α_v")
    return slots


def declare_pivot(b: ModelBuilder, options: Mapping[str, Any]) -> tuple[ca.SX, ca.SX]:
    """Parameters h and m_h of the pivoted beam (fixed by default)."""
    for key, hi in (("h", 0.5), ("m_h", 1.0)):
        val = options[key]
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not 0 <= val <= hi:
            raise ModelError(f"model.options.{key}: expected a number in [0, {hi:g}], got {val!r}")
    h = b.parameter("h", float(options["h"]), 0.0, 0.5, unit="m", vary=False,
                    description="offset of the free-free beam from the vertical axis (pivoted beam length)",
                    source="default h = 0 (not in Rahideh Table 2, models.md §3b)", scale=0.05)
    m_h = b.parameter("m_h", float(options["m_h"]), 0.0, 1.0, unit="kg", vary=False,
                      description="mass of the pivoted beam", source="default (not in Rahideh Table 2)", scale=0.02)
    return h, m_h


def lagrange_yaw_inertia(geo: TrmsGeometry, alpha_v: ca.SX, h: ca.SX, m_h: ca.SX) -> ca.SX:
    """M_22 = J_1·cos²α_v + J_2·sin²α_v + h²·(m_T1 + m_T2) + m_h·h²/3 (Rahideh eq. 36)."""
    return (geo["J_1"] * ca.cos(alpha_v) ** 2 + geo["J_2"] * ca.sin(alpha_v) ** 2
            + h ** 2 * (geo["m_T1"] + geo["m_T2"]) + m_h * h ** 2 / 3)


@register_system
class TrmsLagrange(System):
    name = "trms.lagrange"
    description = "TRMS 2-DOF Lagrangian model, mass-matrix DAE (Rahideh eqs. 14–41, models.md §3b)"
    sites = two_dof_sites()
    slots = lagrange_slots()
    options = {"geometry": None, "form": "dae", "h": 0.0, "m_h": 0.02}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:
        if options["form"] not in FORMS:
            raise ModelError(f"model.options.form: unknown value {options['form']!r} (choose from {', '.join(FORMS)})")
        geo = declare_geometry(b, options["geometry"], shield_inertia="lagrange")
        h, m_h = declare_pivot(b, options)
        declare_inputs(b)
        alpha_v, omega_v = declare_pitch_states(b, geo)
        alpha_h, omega_h = declare_yaw_states(b)
        apply_rotors(b)
        j_h = b.signal("J_h", lagrange_yaw_inertia(geo, alpha_v, h, m_h))
        b.signal("cos_alpha_v", ca.cos(alpha_v))
        b.signal("M_v2", geo["l_m"] * b["F_v"])
        external_torques(b, geo, alpha_v, gravity=False)
        s, c = ca.sin(alpha_v), ca.cos(alpha_v)
        m1l1, m2l2 = geo["m_T1_l_T1"], geo["m_T2_l_T2"]
        a = h * (m1l1 * s - m2l2 * c)
        a_prime = h * (m1l1 * c + m2l2 * s)  # ∂a/∂α_v
        m11 = geo["J_1"] + geo["J_2"]
        tau_v = (b.channel("pitch") - geo["g"] * (m1l1 * c + m2l2 * s)
                 - (geo["J_1"] - geo["J_2"]) * s * c * omega_h ** 2)
        tau_h = (b.channel("yaw") - a_prime * omega_v ** 2
                 - 2 * (geo["J_2"] - geo["J_1"]) * s * c * omega_h * omega_v)
        if options["form"] == "dae":
            zv = b.algebraic("omega_v_dot", "rad/s²", "pitch acceleration dΩ_v/dt (mass-matrix DAE)", guess=0.0)
            zh = b.algebraic("omega_h_dot", "rad/s²", "yaw acceleration dΩ_h/dt (mass-matrix DAE)", guess=0.0)
            b.residual("omega_v_dot", m11 * zv + a * zh - tau_v)
            b.residual("omega_h_dot", a * zv + j_h * zh - tau_h)
        else:
            det = m11 * j_h - a ** 2  # > 0: M is an inertia matrix (positive definite)
            zv = b.signal("omega_v_dot", (j_h * tau_v - a * tau_h) / det)
            zh = b.signal("omega_h_dot", (m11 * tau_h - a * tau_v) / det)
        b.derivative("alpha_v", omega_v)
        b.derivative("omega_v", zv)
        b.derivative("alpha_h", omega_h)
        b.derivative("omega_h", zh)
        beam_outputs(b)
