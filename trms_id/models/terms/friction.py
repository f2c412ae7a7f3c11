"""Friction laws acting on a rotational or translational degree of freedom.

All act at a site with a ``rate`` signal and add ``-M_fric(rate)`` to the site's channel. The
sign function is smoothed as ``tanh(rate/width)`` so that the NLP stays differentiable; the width is
an option (rad/s or m/s), never hard-coded.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register

DEFAULT_WIDTH = 1e-2  # smoothing width of sign(); small against typical rates, large against noise


def smooth_sign(v: ca.SX, width: float) -> ca.SX:
    """Differentiable sign: tanh(v / width)."""
    return ca.tanh(v / width)


@register
class ViscousFriction(Term):
    family, kind = "friction", "viscous"
    description = "viscous friction b·Ω"
    equation = "M = b·Ω"
    options = {"b": 1e-3, "upper": 10.0}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        rate = b[site.signal("rate")]
        coef = b.parameter(site.param_name("b"), self.config["b"], 0.0, self.config["upper"],
                           unit=f"{site.force_unit}/({site.rate_unit})", description=f"viscous friction coefficient ({site.name})",
                           source="Rahideh Fig. 7 (viscous part)")
        b.add(site.channel, -coef * rate, f"friction.viscous@{site.name}")


@register
class CoulombFriction(Term):
    family, kind = "friction", "coulomb"
    description = "viscous + Coulomb friction b·Ω + F_c·sign(Ω)"
    equation = "M = b·Ω + F_c·tanh(Ω/ε)"
    options = {"b": 1e-3, "fc": 1e-3, "width": DEFAULT_WIDTH, "viscous": True, "upper": 10.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        # tanh(Ω/ε) with ε <= 0 is a division by zero or a friction that pushes: never a smoothing
        if not float(self.config["width"]) > 0:
            raise ModelError(f"term {self.family}.{self.kind}: option width (the sign() smoothing, in the rate's "
                             f"unit) must be positive, got {self.config['width']!r}")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        rate = b[site.signal("rate")]
        torque = self._coulomb(b, site, rate)
        if self.config["viscous"]:
            coef = b.parameter(site.param_name("b"), self.config["b"], 0.0, self.config["upper"],
                               unit=f"{site.force_unit}/({site.rate_unit})", description=f"viscous friction coefficient ({site.name})",
                               source="Rahideh Fig. 7 (viscous part)")
            torque = torque + coef * rate
        b.add(site.channel, -torque, f"friction.{self.kind}@{site.name}")

    def _coulomb(self, b: ModelBuilder, site: Site, rate: ca.SX) -> ca.SX:
        fc = b.parameter(site.param_name("fc"), self.config["fc"], 0.0, self.config["upper"],
                         unit=site.force_unit, description=f"Coulomb friction level ({site.name})", source="Rahideh Fig. 7")
        return fc * smooth_sign(rate, self.config["width"])


@register
class StribeckFriction(CoulombFriction):
    kind = "stribeck"
    description = "viscous + Coulomb + static (Stribeck) friction"
    equation = "M = b·Ω + [F_c + (F_s − F_c)·exp(−(Ω/Ω_s)²)]·tanh(Ω/ε)"
    options = {"b": 1e-3, "fc": 1e-3, "fs": 2e-3, "omega_s": 0.1, "width": DEFAULT_WIDTH, "viscous": True,
               "upper": 10.0}

    def _coulomb(self, b: ModelBuilder, site: Site, rate: ca.SX) -> ca.SX:
        fc = b.parameter(site.param_name("fc"), self.config["fc"], 0.0, self.config["upper"],
                         unit=site.force_unit, description=f"Coulomb friction level ({site.name})", source="Rahideh Fig. 7")
        fs = b.parameter(site.param_name("fs"), self.config["fs"], 0.0, self.config["upper"],
                         unit=site.force_unit, description=f"static (breakaway) friction level ({site.name})",
                         source="Rahideh Fig. 7")
        ws = b.parameter(site.param_name("omega_s"), self.config["omega_s"], 1e-4, 100.0,
                         unit=site.rate_unit, description=f"Stribeck velocity ({site.name})", source="Rahideh Fig. 7")
        level = fc + (fs - fc) * ca.exp(-(rate / ws) ** 2)
        return level * smooth_sign(rate, self.config["width"])
