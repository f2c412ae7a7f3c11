"""User model for the honesty tests: two cascaded tanks with Torricelli outflow, only the lower level measured.

    dh1/dt = k1·u − k2·√h1            (upper tank, not measured)
    dh2/dt = k3·√h1 − k4·√h2          (lower tank, measured)

With all four coefficients free the model has an exact scaling symmetry in the unmeasured level:
h1 → c·h1, k1 → c·k1, k2 → √c·k2, k3 → k3/√c leaves h2 unchanged for every c > 0, so only three
combinations of (k1, k2, k3, h1(0)) are determined by the data. √h is taken of a smooth positive part
(width ``EPS`` m) so that the model stays differentiable when a level reaches zero.
"""

import casadi as ca

from trms_id.models.base import ModelBuilder, System

EPS = 1e-4  # m: width of the smooth positive part under the square roots


def _sqrt_level(h):
    return ca.sqrt(0.5 * (h + ca.sqrt(h * h + EPS * EPS)))


class TwoTanks(System):
    name = "user.two_tanks"
    description = "two cascaded tanks, Torricelli outflow, lower level measured"
    sites = {}
    slots = {}
    options = {}

    def equations(self, b: ModelBuilder, options) -> None:
        h1 = b.state("h1", "m", "upper tank level", initial=0.1)
        h2 = b.state("h2", "m", "lower tank level", initial=0.1)
        u = b.input("u", "V", "pump voltage")
        # Default values: a user's guess (not the truth of the tests' data, k = 0.005, 0.05, 0.05, 0.05).
        k1 = b.parameter("k1", 0.07, 1e-4, 1.0, unit="m/(V·s)", description="pump gain / upper tank area")
        k2 = b.parameter("k2", 0.005, 1e-4, 1.0, unit="m^0.5/s", description="upper outflow coefficient")
        k3 = b.parameter("k3", 0.002, 1e-4, 1.0, unit="m^0.5/s", description="lower inflow coefficient")
        k4 = b.parameter("k4", 0.04, 1e-4, 1.0, unit="m^0.5/s", description="lower outflow coefficient")
        b.derivative("h1", k1 * u - k2 * _sqrt_level(h1))
        b.derivative("h2", k3 * _sqrt_level(h1) - k4 * _sqrt_level(h2))
        b.output("h2", h2, "m", "lower tank level")


SYSTEM = TwoTanks()
