"""User model for the discovery tests: a DC motor with its inductance neglected, so the armature current is an
algebraic variable, 0 = V − R·i − K·w (a semi-explicit DAE), J·dw/dt = K·i − b·w; speed and current measured.
"""

from trms_id.models.base import ModelBuilder, System


class MotorDAE(System):
    name = "user.motor_dae"
    description = "DC motor, inductance neglected: the current is algebraic"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        w = b.state("w", "rad/s", "shaft speed")
        i = b.algebraic("i", "A", "armature current")
        V = b.input("V", "V", "armature voltage")
        R = b.parameter("R", 1.5, 0.01, 100.0, unit="ohm")
        K = b.parameter("K", 0.04, 1e-4, 10.0, unit="N·m/A")
        J = b.parameter("J", 2e-4, 1e-7, 1.0, unit="kg·m²")
        bv = b.parameter("bv", 1e-4, 0.0, 1.0, unit="N·m·s/rad")
        b.residual("i", V - R * i - K * w)
        b.derivative("w", (K * i - bv * w) / J)
        b.output("speed", w, "rad/s", "tachometer")
        b.output("current", i, "A", "current sensor")


SYSTEM = MotorDAE()
