"""``trms.chalupa``: Chalupa, Přikryl & Novák's enhanced grey-box TRMS model (models.md §2b, §3a; Chalupa eqs. 14–23).

The mechanics are the Newtonian equations of ``trms.newton`` (Chalupa eqs. 14–17, with the
dimensionally correct centrifugal coefficient H = E − D instead of the printed A + B + C). The
enhancements of Chalupa §4 are the slot defaults:

=====================  ============  ===============  ============================================
slot                   family        default          note
=====================  ============  ===============  ============================================
actuator_main/_tail    actuator      lag_polynomial   du/dt = (U − u)/T, ω = P(u), degree 6 (eqs. 18–20, 22)
thrust_main/_tail      thrust        polynomial       plain degree-5 polynomial in ω (eqs. 21, 23)
friction_pitch/_yaw    friction      viscous          −k_v·Ω_v, −k_h·Ω_h (eqs. 8, 11); b = 1e-2 (default)
cable                  cable         polynomial       degree 3 in α_h (§4.4)
coupling_tail_pitch    coupling      linear           k_t_lin·ω_t (§4.3)
coupling_main_yaw      coupling      filter           first-order filter of M_v2 = l_m·F_v (§4.3, Fig. 3)
centrifugal            centrifugal   on               −½·H·Ω_h²·sin 2α_v
gyroscopic             gyroscopic    off              not in Chalupa's model
coriolis_yaw           coriolis      off              not in Chalupa's model
=====================  ============  ===============  ============================================

Defaults: Chalupa's printed coefficients lost digits (models.md §2b), so none of them is used. The
speed maps are least-squares fits to the steady-state speed of the Rahideh chain on |U| ≤ 10 V, the
lags its linearised time constants, and the thrust polynomials least-squares fits to Rahideh's
quadratic thrust on |ω| ≤ ω_ref (125 rad/s main, 180 rad/s tail ≈ the speeds at 10 V): the model's
static thrust therefore roughly matches the Rahideh chain at the same voltage, and the default
polynomials are monotone on that range (checked in the tests). Geometry defaults to the ``chalupa``
preset (Chalupa Table 1 measured lengths, Table 2 masses).

Sites, signals and options are those of ``trms.newton`` (the lag states are ``u_v_lag``, ``u_h_lag``;
the coupling filter state is ``x_cpl_m``; the lags' time constants are ``T_mr``, ``T_tr``).
"""

from __future__ import annotations

from .base import Slot
from .registry import register_system
from .trms_newton import FRICTION_DEFAULTS, TrmsNewton, newton_slots, rotor_slots

_VISCOUS = {"b": FRICTION_DEFAULTS["b"]}


def chalupa_slots() -> dict[str, Slot]:
    slots = newton_slots()
    slots.update(rotor_slots(actuator="lag_polynomial", thrust="polynomial",
                             main_options={"degree": 6, "u_ref": 10.0}, tail_options={"degree": 6, "u_ref": 10.0},
                             thrust_main_options={"degree": 5, "form": "plain", "omega_ref": 125.0},
                             thrust_tail_options={"degree": 5, "form": "plain", "omega_ref": 180.0}))
    slots["friction_pitch"] = Slot("friction", "pitch", "viscous", "pitch friction −k_v·Ω_v (Chalupa eq. 8)",
                                   options=dict(_VISCOUS))
    slots["friction_yaw"] = Slot("friction", "yaw", "viscous", "yaw friction −k_h·Ω_h (Chalupa eq. 11)",
                                 options=dict(_VISCOUS))
    slots["cable"] = Slot("cable", "cable", "polynomial", "cable torque, nonlinear in α_h (Chalupa §4.4)",
                          options={"degree": 3})
    slots["coupling_tail_pitch"] = Slot("coupling", "tail_pitch", "linear", "tail rotor → pitch, linear in ω_t")
    slots["coupling_main_yaw"] = Slot("coupling", "main_yaw", "filter", "main rotor → yaw, filtered M_v2",
                                      options={"source": "moment"})
    slots["gyroscopic"] = Slot("gyroscopic", "pitch", None, "gyroscopic torque (not in Chalupa's model)")
    return slots


@register_system
class TrmsChalupa(TrmsNewton):
    name = "trms.chalupa"
    description = "TRMS 2-DOF enhanced grey-box model of Chalupa et al. (2015), models.md §2b, §3a"
    slots = chalupa_slots()
    options = {"geometry": "chalupa", "shield_inertia": "constant"}
