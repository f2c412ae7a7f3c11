"""User model for the discovery tests: a motor-driven pendulum, angle measured,

    dθ/dt = ω,   dω/dt = g·u − ω₀²·sin θ − d·ω

(parameters per unit inertia: the data determine only these ratios).
"""

import casadi as ca

from trms_id.models.base import ModelBuilder, System


class Pendulum(System):
    name = "user.pendulum"
    description = "motor-driven pendulum, viscous damping"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        th = b.state("theta", "rad", "arm angle")
        om = b.state("omega", "rad/s", "arm rate")
        u = b.input("u", "V", "motor command")
        g = b.parameter("g", 4.0, 0.0, 100.0, unit="rad/s²/V", description="drive gain per unit inertia")
        w0 = b.parameter("w0", 4.0, 0.1, 100.0, unit="rad/s", description="small-swing natural frequency")
        d = b.parameter("d", 0.5, 0.0, 100.0, unit="1/s", description="damping rate")
        b.derivative("theta", om)
        b.derivative("omega", g * u - w0 ** 2 * ca.sin(th) - d * om)
        b.output("angle", th, "rad", "encoder")


SYSTEM = Pendulum()
