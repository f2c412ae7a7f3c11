"""``rig.msd``: a mass–spring–damper driven by a force.

    dx/dt = v
    m·dv/dt = u − k·x + Σ mass terms       (slot ``friction``, site ``mass``; default viscous −c·v)

Output: the position x (and the velocity v with ``measure_velocity: true``). All of m, k and c are
identifiable from a known force: the static gain 1/k, the natural frequency ω_n = √(k/m) and the
damping ratio ζ = c/(2·√(k·m)).

Checks (tests): with c = 0 and u = 0 the energy ½·m·v² + ½·k·x² is conserved; a constant force F
deflects the mass by F/k; the free response oscillates at ω_n·√(1 − ζ²).

Defaults: m = 1 kg, k = 100 N/m (ω_n = 10 rad/s, 1.6 Hz), c = 2 N·s/m (ζ = 0.1) — a bench example,
not a measured rig.
"""

from __future__ import annotations

from typing import Any, Mapping

from .base import ModelBuilder, Site, Slot, System
from .registry import register_system

_DEFAULT = "default: bench example (not a measured value)"


@register_system
class MassSpringDamper(System):
    name = "rig.msd"
    description = "mass–spring–damper driven by a force: m·ẍ = u − k·x − c·ẋ"
    sites = {
        "mass": Site("mass", "force", {"rate": "v", "angle": "x"}, names={"b": "c"}, force_unit="N",
                     rate_unit="m/s", description="the moving mass"),
    }
    slots = {
        "friction": Slot("friction", "mass", "viscous", "damping (viscous: −c·v)", options={"b": 2.0, "upper": 1e4}),
    }
    options = {"measure_velocity": False}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:
        u = b.input("u", "N", "applied force")
        x = b.state("x", "m", "position")
        v = b.state("v", "m/s", "velocity")
        m = b.parameter("m", 1.0, 1e-6, 1e6, unit="kg", description="moving mass", source=_DEFAULT)
        k = b.parameter("k", 100.0, 0.0, 1e8, unit="N/m", description="spring stiffness", source=_DEFAULT)
        b.add("force", u, "applied force")
        b.add("force", -k * x, "spring −k·x")
        b.apply("friction")
        b.derivative("x", v)
        b.derivative("v", b.channel("force") / m)
        b.output("x", x, "m", "position")
        if options["measure_velocity"]:
            b.output("v", v, "m/s", "velocity")
