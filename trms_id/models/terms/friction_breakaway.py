"""Coulomb friction with a breakaway (Stribeck) excess whose speeds are options, for the effect library.

Family ``friction``, kind ``breakaway``:

    M = [F_c + F_s·exp(−(Ω/Ω_s)²)]·tanh(Ω/ε)

Unlike ``friction.stribeck`` (whose Stribeck speed Ω_s is a parameter and which carries a viscous part),
only the two levels F_c ≥ 0 and F_s ≥ 0 (the static excess over F_c) are parameters: both vanish in the
nominal model, and both enter linearly, so discovery can score them at zero; Ω_s and ε are gridded.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register
from .friction import smooth_sign


@register
class BreakawayFriction(Term):
    family, kind = "friction", "breakaway"
    description = "Coulomb friction with a Stribeck (breakaway) excess; speeds are options"
    equation = "M = [F_c + F_s·exp(−(Ω/Ω_s)²)]·tanh(Ω/ε)"
    options = {"fc": 0.0, "fs": 0.0, "speed": 0.1, "width": 0.01, "upper": 10.0, "scale": 1.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        for key in ("speed", "width", "upper", "scale"):
            if not float(self.config[key]) > 0:
                raise ModelError(f"term friction.breakaway: option {key} must be positive")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        rate = b[site.signal("rate")]
        up, sc = float(self.config["upper"]), float(self.config["scale"])
        fc = b.parameter(site.param_name("fc"), float(self.config["fc"]), 0.0, up, unit=site.force_unit, scale=sc,
                         description=f"Coulomb friction level ({site.name})")
        fs = b.parameter(site.param_name("fs"), float(self.config["fs"]), 0.0, up, unit=site.force_unit, scale=sc,
                         description=f"static (breakaway) friction excess over the Coulomb level ({site.name})")
        level = fc + fs * ca.exp(-(rate / float(self.config["speed"])) ** 2)
        b.add(site.channel, -level * smooth_sign(rate, float(self.config["width"])), f"friction.breakaway@{site.name}")
