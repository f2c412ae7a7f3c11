"""User model for the discovery tests: a DC motor with viscous bearing friction only,

    L·di/dt = V − R·i − K·w,   J·dw/dt = K·i − b·w,

speed (tachometer) and current measured. The shaft speed has no position state: it is a velocity by its unit
(rad/s) and because an output measures it (``trms_id.models.roles``), so friction candidates apply to it.
"""

from trms_id.models.base import ModelBuilder, System


class DCMotor(System):
    name = "user.dc_motor"
    description = "permanent-magnet DC motor, viscous bearing friction"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        i = b.state("i", "A", "armature current")
        w = b.state("w", "rad/s", "shaft speed")
        V = b.input("V", "V", "armature voltage")
        R = b.parameter("R", 1.5, 0.01, 100.0, unit="ohm", description="armature resistance")
        L = b.parameter("L", 0.05, 1e-4, 10.0, unit="H", description="armature inductance")
        K = b.parameter("K", 0.04, 1e-4, 10.0, unit="N·m/A", description="torque and back-emf constant")
        J = b.parameter("J", 2e-4, 1e-7, 1.0, unit="kg·m²", description="rotor inertia")
        bv = b.parameter("bv", 1e-4, 0.0, 1.0, unit="N·m·s/rad", description="viscous friction")
        b.derivative("i", (V - R * i - K * w) / L)
        b.derivative("w", (K * i - bv * w) / J)
        b.output("speed", w, "rad/s", "tachometer")
        b.output("current", i, "A", "current sensor")


SYSTEM = DCMotor()
