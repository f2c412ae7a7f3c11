"""``rig.rotor_arm``: a generic 1-DOF rotor arm / pendulum — one propeller on an arm about a pivot.

    dw/dt = (u − w)/T_a                                   actuator lag (option ``actuator: lag``; ``none``: w = u)
    dθ/dt = ω
    dω/dt = Σ_k k_tk·w·|w|^(k−1) − a_g·sin(θ − θ_0) + Σ arm terms     (slot ``friction``, site ``arm``)

Every torque is written *per unit inertia* (rad/s²): only torque/J is observable from the angle, so no
inertia, lever arm or motor constant appears, and nothing is TRMS-specific. The thrust map is a signed
polynomial of the lagged command w (in the input's unit): ``thrust_degree`` 1 (linear), 2 (default:
k_t1·w + k_t2·w·|w|, a propeller's ∝ speed² law plus a linear part) or 3. ``a_g`` is the pendulum
(gravity) coefficient g·m·l/J; 0 with ``pendulum: false`` (a horizontal arm). θ_0 (fixed, default 0) is
the angle at which gravity alone holds the arm.

Small-signal check (tests): about θ = θ_0 with u = 0 and viscous friction b, θ̈ + b·θ̇ + a_g·θ = 0, a
damped oscillation of frequency √(a_g − b²/4); with a constant input U (after the lag) the arm rests at
θ = θ_0 + asin((k_t1·U + k_t2·U·|U|)/a_g).

Defaults are physically sensible values for a small laboratory rotor arm driven by a normalised
command u ∈ [−1, 1] (not measured values of any rig): a natural frequency of ≈ 1 Hz (a_g = 40 rad/s²),
a rotor time constant of 0.1 s, full command lifting the arm by ≈ 0.6 rad.
"""

from __future__ import annotations

from typing import Any, Mapping

import casadi as ca

from ..errors import ModelError
from .base import ModelBuilder, Site, Slot, System
from .registry import register_system

_DEFAULT = "default: physically sensible value for a small rotor arm (not a measured value)"
ACTUATORS = ("lag", "none")


@register_system
class RotorArm(System):
    name = "rig.rotor_arm"
    description = "generic 1-DOF rotor arm / pendulum: actuator lag, signed thrust map, per-inertia torques"
    sites = {
        "arm": Site("arm", "arm", {"rate": "omega", "angle": "theta"}, suffix="arm",
                    description="arm axis: angular acceleration per unit inertia", force_unit="rad/s²",
                    rate_unit="rad/s"),
    }
    slots = {
        "friction": Slot("friction", "arm", "viscous", "pivot friction (per unit inertia)",
                         options={"b": 0.5, "upper": 100.0}),
    }
    options = {"actuator": "lag", "thrust_degree": 2, "pendulum": True, "measure_rate": False}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:
        if options["actuator"] not in ACTUATORS:
            raise ModelError(f"model.options.actuator: expected one of {', '.join(ACTUATORS)}, "
                             f"got {options['actuator']!r}")
        degree = options["thrust_degree"]
        if degree not in (1, 2, 3):
            raise ModelError(f"model.options.thrust_degree: expected 1, 2 or 3, got {degree!r}")
        u = b.input("u", "-", "rotor command (normalised, or in the unit the rig logs)")
        theta = b.state("theta", "rad", "arm angle θ")
        omega = b.state("omega", "rad/s", "arm rate ω")
        if options["actuator"] == "lag":
            w = b.state("w", "-", "lagged rotor command w (actuator state, in the input's unit)")
            t_a = b.parameter("T_a", 0.1, 1e-3, 10.0, unit="s", description="actuator (rotor) time constant",
                              source=_DEFAULT)
            b.derivative("w", (u - w) / t_a)
        else:
            w = u
        defaults = {1: (6.0,), 2: (4.0, 8.0), 3: (4.0, 8.0, 0.0)}[degree]
        thrust = ca.SX(0)
        for k, val in enumerate(defaults, start=1):
            c = b.parameter(f"k_t{k}", val, -1e3, 1e3, unit=f"rad/s² per (unit input)^{k}", scale=max(abs(val), 1.0),
                            description=f"thrust-map coefficient of w·|w|^{k - 1}, per unit inertia", source=_DEFAULT)
            thrust = thrust + c * w * ca.fabs(w) ** (k - 1)
        b.signal("thrust_acc", thrust)
        b.add("arm", thrust, "thrust torque per unit inertia")
        if options["pendulum"]:
            a_g = b.parameter("a_g", 40.0, 0.0, 1e4, unit="rad/s²", scale=40.0,
                              description="pendulum coefficient g·m·l/J", source=_DEFAULT)
            theta_0 = b.constant("theta_0", 0.0, unit="rad", description="angle at which gravity alone holds the arm",
                                 source="default: the encoder is zeroed at rest")
            b.add("arm", -a_g * ca.sin(theta - theta_0), "gravity −a_g·sin(θ − θ_0)")
        b.apply("friction")
        b.derivative("theta", omega)
        b.derivative("omega", b.channel("arm"))
        b.output("theta", theta, "rad", "arm angle")
        if options["measure_rate"]:
            b.output("omega", omega, "rad/s", "arm rate (gyro)")
