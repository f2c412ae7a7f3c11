"""Two-rotor (TRMS / helicopter) candidate effects T1–T7 and their decoys (discovery.md §2)."""

from __future__ import annotations

from .base import Effect, EffectLibrary
from .generic import bias_force, coulomb_friction, cubic_stiffness, quadratic_drag

_FAST_STEPS = "square-wave / step inputs with fast edges on the same axis"
_REVERSAL = "an input that keeps the rotor turning one way (offset > amplitude) versus one that reverses it"
_AMPLITUDES = "the same waveform at two amplitudes (Coulomb: amplitude-dependent damping; viscous: not)"
_ANGLE_VS_RATE = ("slow rate reversals at several yaw offsets (the cable torque depends on the angle only, Coulomb "
                  "friction on the sign of the rate only)")


def _trms(axis: str) -> list[Effect]:
    """Effects acting on one beam axis (``yaw`` or ``pitch``).

    T1, D1 and D2 are the site-bound instances of the generic role effects (:mod:`.generic`) on the
    axis's velocity (torque units at the TRMS site); the others are specific to two-rotor rigs.
    """
    tag = "h" if axis == "yaw" else "v"
    thrust = "thrust_tail" if axis == "yaw" else "thrust_main"
    speed = "speed_tail" if axis == "yaw" else "speed_main"
    rate = f"omega_{tag}"
    on_rate = ("velocity", rate)
    return [
        coulomb_friction(rate, site=axis, name=f"T1{tag}", title=f"Coulomb friction on {axis}",
                         description="step of the residual force at zero rate; confusable with viscous friction "
                                     "(amplitude-dependent equivalent damping)", equation="M = −F_c·tanh(Ω/ε)",
                         term={"kind": "friction.coulomb", "viscous": False, "fc": 0.0},
                         grid={"width": (0.003, 0.01, 0.03)},
                         partners={f"T6{tag}": _REVERSAL, f"D2{tag}": _AMPLITUDES,
                                   **({"T2": _ANGLE_VS_RATE} if axis == "yaw" else {})}),
        Effect(f"T5{tag}", f"input transport delay ({axis} rotor)",
               "residual–input cross-correlation peaking at the delay; to first order a motor-lag error",
               "M = κ·cos α_v·(F_d − F), dF_d/dt = (F − F_d)/τ_d", axis,
               {"kind": "delay.thrust_lag", "thrust": thrust, "projection": "cos_pitch" if axis == "yaw" else "none"},
               # no refinement: fitting τ_d beside the lever κ (delay.thrust_lag fit_tau) trades one against
               # the other (only κ·τ_d shows at first order), so κ's interval reached 0 on short delays, and a
               # long fitted lag on the pitch rotor absorbed model mismatch on a null (mismatch suite, seeds 0–7)
               grid={"tau": (0.02, 0.05, 0.1, 0.2)}, sign="κ ∈ [0, 1] m",
               partners={}, binds=on_rate, key="thrust_delay"),
        Effect(f"T6{tag}", f"asymmetric thrust ({axis} rotor reverse weaker)",
               "present only while the rotor reverses; confusable with Coulomb friction",
               "M = −κ_n·cos α_v·ω·|ω|·[ω < 0]", axis, {"kind": "thrust_asymmetry.reverse", "speed": speed},
               sign="κ_n ≥ 0 (reverse thrust weaker)", partners={f"T1{tag}": _REVERSAL}, binds=on_rate,
               key="reverse_thrust"),
        Effect(f"T7{tag}", f"end stops on {axis}",
               "localised spikes of the residual force near the angle limits; absent when they are avoided",
               "M = −k_s·[δ·sp((α−L)/δ) − δ·sp((−L−α)/δ)] − damping in contact", axis,
               {"kind": "stopper.soft"}, grid={"limit": (0.15, 0.2, 0.25, 0.3, 0.4, 0.5)}, sign="k_s ≥ 0",
               partners={"T2": "an experiment that stays well inside the stops (the cable acts everywhere)"},
               binds=("position", f"alpha_{tag}"), key="end_stop"),
        bias_force(rate, site=axis, name=f"D1{tag}", title=f"decoy: constant bias torque on {axis}",
                   description="constant offset torque", equation="M = τ₀", term={"kind": "decoy.bias"}),
        quadratic_drag(rate, site=axis, name=f"D2{tag}", title=f"decoy: quadratic drag on {axis}",
                       equation="M = −c_q·Ω·|Ω|", term={"kind": "decoy.quadratic"},
                       partners={f"T1{tag}": _AMPLITUDES}),
    ]


TRMS_EFFECTS = EffectLibrary(tuple(
    _trms("yaw")
    + [
        cubic_stiffness("alpha_h", "omega_h", site="cable", name="T2", title="nonlinear cable torque (cubic)",
                        description="odd in yaw angle, independent of rate; confusable with a mis-estimated linear "
                                    "stiffness, a yaw stopper, a sensor offset", equation="M = k₃·α_h³",
                        term={"kind": "cable.cubic"},
                        partners={"T7h": "an experiment that stays well inside the stops (the cable acts everywhere)",
                                  "T1h": _ANGLE_VS_RATE}),
        Effect("T3", "gyroscopic torque on pitch",
               "odd in yaw rate, scales with main-rotor thrust; decoy: centrifugal (even in yaw rate)",
               "M = K_gy·F_v·Ω_h·cos α_v", "pitch", {"kind": "gyroscopic.on"}, sign="any",
               partners={"D3": "yaw motion in both directions at the same main-rotor speed"},
               binds=("velocity", "omega_v"), key="gyroscopic"),
        Effect("T4", "main-rotor drag reaction on yaw",
               "yaw residual correlates with the main input at short lags", "M = k_d·ω_m·|ω_m|", "main_yaw",
               {"kind": "reaction.drag"}, sign="any (sense of rotation)",
               partners={"T4i": "slow main-input ramps (drag) versus fast main steps (spin-up reaction)"},
               binds=("velocity", "omega_h"), key="reaction_drag"),
        Effect("T4i", "main-rotor spin-up reaction on yaw",
               "yaw residual follows dω_m/dt", "M = J_m·dω_m/dt", "main_yaw", {"kind": "reaction.inertia"},
               sign="any", partners={"T4": "slow main-input ramps (drag) versus fast main steps (spin-up reaction)"},
               binds=("velocity", "omega_h"), key="reaction_inertia"),
        Effect("D3", "decoy: extra centrifugal torque on pitch", "even in yaw rate",
               "M = −c_c·Ω_h²·sin α_v·cos α_v", "pitch", {"kind": "decoy.centrifugal"}, decoy=True,
               partners={"T3": "yaw motion in both directions at the same main-rotor speed"},
               binds=("velocity", "omega_v"), key="centrifugal"),
    ]
    + _trms("pitch")
))
