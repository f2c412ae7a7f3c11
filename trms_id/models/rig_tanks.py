"""``rig.tanks``: a cascade of tanks with Torricelli outflow, fed by a pump (a first-order process plant).

    dh_1/dt = k_p·u − c_1·s(h_1)
    dh_i/dt = r_i·c_{i−1}·s(h_{i−1}) − c_i·s(h_i),   i = 2..n        (option ``n_tanks``, default 2)

h_i are the levels (m, declared ≥ 0), u the pump command (V). Everything is per unit tank area:
k_p = pump gain / A_1 (m/(s·V)), c_i = a_i·√(2g)/A_i (√m/s) with a_i the outlet area, and
r_i = A_{i−1}/A_i the area ratio (fixed at 1, equal tanks; only the products are identifiable from levels).
The output is the level of the last tank (``measure: last``) or of every tank (``measure: all``).

Square root near an empty tank: Torricelli's √h has an infinite slope at h = 0, which makes the
Jacobian of the NLP infinite whenever a tank runs dry. It is replaced by the regularised signed root

    s(h) = h / (h² + ε²)^(1/4)

— odd, equal to √h within 0.25 % for h ≥ 10·ε, with slope ε^(−1/2) at 0 (finite), and negative for
h < 0, so that an integrator overshooting below empty is pushed back instead of draining further.
ε = ``sqrt_eps`` (default 1 mm).

Checks (tests): at constant u the levels settle at h_i = (k_p·u/c_i)² (equal areas); about that
point each tank is a first-order lag with time constant τ_i = 2·√h_i/c_i.

Defaults are physically sensible values for a laboratory two-tank rig (not measured values): with
u = 5 V the levels settle at ≈ 0.2 m with τ ≈ 18 s.
"""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import ModelError
from .base import ModelBuilder, System
from .registry import register_system

_DEFAULT = "default: physically sensible value for a laboratory tank rig (not a measured value)"
MEASURE = ("last", "all")


def signed_root(h, eps: float):
    """Regularised √h (see the module docstring): h/(h² + ε²)^(1/4)."""
    return h / (h ** 2 + eps ** 2) ** 0.25


@register_system
class TankCascade(System):
    name = "rig.tanks"
    description = "cascade of tanks with Torricelli outflow fed by a pump (levels ≥ 0, regularised √h)"
    options = {"n_tanks": 2, "measure": "last", "sqrt_eps": 1e-3}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:
        n = options["n_tanks"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ModelError(f"model.options.n_tanks: expected a positive integer, got {n!r}")
        if options["measure"] not in MEASURE:
            raise ModelError(f"model.options.measure: expected one of {', '.join(MEASURE)}, got {options['measure']!r}")
        eps = options["sqrt_eps"]
        if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not eps > 0:
            raise ModelError(f"model.options.sqrt_eps: expected a positive number (m), got {eps!r}")
        u = b.input("u", "V", "pump command")
        h = [b.state(f"h{i}", "m", f"level of tank {i}", initial=0.0, lower=0.0) for i in range(1, n + 1)]
        k_p = b.parameter("k_p", 0.0045, 0.0, 10.0, unit="m/(s·V)", scale=0.0045,
                          description="pump gain per area of tank 1", source=_DEFAULT)
        inflow = k_p * u
        for i in range(1, n + 1):
            c = b.parameter(f"c{i}", 0.05, 1e-6, 10.0, unit="√m/s", scale=0.05,
                            description=f"outflow coefficient a·√(2g)/A of tank {i}", source=_DEFAULT)
            out = c * signed_root(h[i - 1], float(eps))
            b.signal(f"q_out{i}", out)
            b.derivative(f"h{i}", inflow - out)
            if i < n:
                r = b.constant(f"r{i + 1}", 1.0, unit="-", description=f"area ratio A_{i}/A_{i + 1}",
                               source="default: equal tanks")
                inflow = r * out
        for i in range(1, n + 1):
            if options["measure"] == "all" or i == n:
                b.output(f"h{i}", h[i - 1], "m", f"level of tank {i}")
