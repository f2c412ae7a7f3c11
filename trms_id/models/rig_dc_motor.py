"""``rig.dc_motor``: a DC motor driving a load — voltage → current → speed, viscous + Coulomb load friction.

    L·di/dt = V − R·i − k_m·ω             option ``current: state`` (stiff: L/R is a fraction of a ms)
    0       = V − R·i − k_m·ω             option ``current: algebraic`` (default; quasi-static, z = i)
    J·dω/dt = k_m·i + Σ load terms        (slot ``friction``, site ``shaft``; default viscous + Coulomb)
    dθ/dt   = ω                           option ``position: true`` (a shaft encoder)

Outputs: the speed ω (tachometer), the angle θ with ``position: true``, the current i with
``measure_current: true``. In SI units the torque and back-emf constants are equal (k_m in N·m/A =
V·s/rad).

Identifiability: from voltage to speed with the current unmeasured only three combinations are
observable in the quasi-static model (k_m/(R·J), (k_m²/R + b)/J, F_c/J; with the current state the
transfer function adds one coefficient and L one unknown), so R ("measured with an ohmmeter") and J
("from the datasheet") are fixed by default and k_m, L, b, F_c are identified. With
``measure_current: true`` the current fixes k_m and the scale, and J (or R) may be freed.

Checks (tests): with the quasi-static current, the speed at constant voltage V settles at
ω_ss = (k_m·V/R − F_c)/(k_m²/R + b) with the time constant τ = J/(k_m²/R + b).

Defaults are physically sensible values for a small permanent-magnet motor (not a datasheet):
R = 2 Ω, L = 1 mH, k_m = 0.05 N·m/A, J = 1e-4 kg·m², b = 1e-5 N·m·s/rad, F_c = 2e-3 N·m (τ ≈ 79 ms).
"""

from __future__ import annotations

from typing import Any, Mapping

from ..errors import ModelError
from .base import ModelBuilder, Site, Slot, System
from .registry import register_system

_DEFAULT = "default: physically sensible value for a small DC motor (not a datasheet value)"
CURRENTS = ("algebraic", "state")


@register_system
class DCMotorRig(System):
    name = "rig.dc_motor"
    description = "DC motor with load: voltage → current → speed, viscous + Coulomb load, optional encoder"
    sites = {
        "shaft": Site("shaft", "shaft", {"rate": "omega"}, suffix="load", description="motor shaft and load",
                      force_unit="N·m", rate_unit="rad/s"),
    }
    slots = {
        "friction": Slot("friction", "shaft", "coulomb", "load friction",
                         options={"b": 1e-5, "fc": 2e-3, "width": 0.5, "upper": 1.0}),
    }
    options = {"current": "algebraic", "position": False, "measure_current": False}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:
        if options["current"] not in CURRENTS:
            raise ModelError(f"model.options.current: expected one of {', '.join(CURRENTS)}, got {options['current']!r}")
        v = b.input("V", "V", "armature voltage")
        if options["position"]:
            theta = b.state("theta", "rad", "shaft angle (encoder)")
        omega = b.state("omega", "rad/s", "shaft speed ω")
        r = b.constant("R", 2.0, unit="Ω", description="armature resistance (fixed: measured with an ohmmeter)",
                       source=_DEFAULT)
        k_m = b.parameter("k_m", 0.05, 1e-4, 10.0, unit="N·m/A", description="torque = back-emf constant",
                          source=_DEFAULT)
        j = b.constant("J", 1e-4, unit="kg·m²", description="rotor + load inertia (fixed: only torque/J is "
                       "observable from voltage and speed)", source=_DEFAULT)
        emf = v - k_m * omega
        if options["current"] == "state":
            i = b.state("i", "A", "armature current")
            ind = b.parameter("L", 1e-3, 1e-6, 1.0, unit="H", description="armature inductance", source=_DEFAULT)
            b.derivative("i", (emf - r * i) / ind)
        else:
            i = b.algebraic("i", "A", "armature current (quasi-static)")
            b.residual("i", emf - r * i)
        b.add("shaft", k_m * i, "motor torque k_m·i")
        b.apply("friction")
        if options["position"]:
            b.derivative("theta", omega)
        b.derivative("omega", b.channel("shaft") / j)
        b.output("omega", omega, "rad/s", "shaft speed (tachometer)")
        if options["position"]:
            b.output("theta", theta, "rad", "shaft angle (encoder)")
        if options["measure_current"]:
            b.output("i", i, "A", "armature current")
