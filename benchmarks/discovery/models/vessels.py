"""User model for the generic-effect suite: two vessels in cascade with Torricelli outflow, fed by a pump.

    dupper/dt = q_gain·pump − c_up·r(upper),   dlower/dt = c_up·r(upper) − c_low·r(lower)

per unit vessel area (only these ratios are identifiable from levels), with r(h) = h/(h² + ε²)^¼ (ε = 1 mm) a
regularised √h whose slope stays finite at an empty vessel. Only the lower level is measured. Written as a user
would, with names unlike the built-in models: the discovery library finds the storages, the input and the output
from the equations (roles, discovery.md §5). Start values are round guesses.
"""

from trms_id.models.base import ModelBuilder, System

EPS = 1e-3  # m


def _root(h):
    return h / (h ** 2 + EPS ** 2) ** 0.25


class Vessels(System):
    name = "user.vessels"
    description = "two vessels in cascade, Torricelli outflow, pump inflow, lower level measured"
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        upper = b.state("upper", "m", "level of the upper vessel", initial=0.1, lower=0.0)
        lower = b.state("lower", "m", "level of the lower vessel", initial=0.1, lower=0.0)
        pump = b.input("pump", "V", "pump command")
        q_gain = b.parameter("q_gain", 2e-3, 0.0, 1.0, unit="m/(s·V)", description="pump inflow per area and volt",
                             scale=1e-3)
        c_up = b.parameter("c_up", 0.02, 1e-6, 10.0, unit="√m/s", description="upper outlet a·√(2g)/A", scale=0.01)
        c_low = b.parameter("c_low", 0.02, 1e-6, 10.0, unit="√m/s", description="lower outlet a·√(2g)/A",
                            scale=0.01)
        q_mid = c_up * _root(upper)
        b.derivative("upper", q_gain * pump - q_mid)
        b.derivative("lower", q_mid - c_low * _root(lower))
        b.output("level", lower, "m", "measured level of the lower vessel")


SYSTEM = Vessels()
