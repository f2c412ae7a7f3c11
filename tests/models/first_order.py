"""User model for the uncertainty tests: a first-order lag with gain, dx/dt = (K·u − x)/T, output y = x + b.

Small and fast (one state, three parameters), so that coverage of confidence intervals can be
counted over many seeded noise realisations in seconds.
"""

from trms_id.models.base import ModelBuilder, System


class FirstOrder(System):
    name = "user.first_order"
    description = "first-order lag: gain K, time constant T, sensor offset b"
    sites = {}
    slots = {}
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "m", "response", initial=0.0)
        u = b.input("u", "V", "drive")
        gain = b.parameter("K", 2.0, 0.01, 100.0, unit="m/V", description="static gain")
        tau = b.parameter("T", 0.5, 0.01, 100.0, unit="s", description="time constant")
        offset = b.parameter("b", 0.0, -10.0, 10.0, unit="m", description="sensor offset")
        b.derivative("x", (gain * u - x) / tau)
        b.output("y", x + offset, "m", "measured response")


SYSTEM = FirstOrder()
