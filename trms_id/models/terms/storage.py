"""Balance-equation effects of a first-order storage state (a tank level, a charge, a temperature).

Family ``storage``; each reads the site's ``level`` signal h and adds an outflow to its balance:

``overflow``:  −k·δ·sp((h − H)/δ)     outflow once h exceeds the level H (a weir, an overflow pipe,
                                      a saturating store); sp = softplus, δ the smoothing width
``leak``:      −k·h                   a linear leak

k ≥ 0 (1/s when the term enters dh/dt directly) is the one parameter, zero by default; H and δ are options.
"""

from __future__ import annotations

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register
from ._role_units import ratio_unit, signal_unit
from .stopper import softplus


@register
class Overflow(Term):
    family, kind = "storage", "overflow"
    description = "overflow above a level"
    equation = "M = −k·δ·sp((h − H)/δ)"
    options = {"level": 1.0, "width": 0.01, "k": 0.0, "upper": 1e3, "scale": 1.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        for key in ("width", "upper", "scale"):
            if not float(self.config[key]) > 0:
                raise ModelError(f"term storage.overflow: option {key} must be positive")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("level")
        h = b[name]
        lvl, dl = float(self.config["level"]), float(self.config["width"])
        k = b.parameter(site.param_name("k_over"), float(self.config["k"]), 0.0, float(self.config["upper"]),
                        unit=ratio_unit(site.force_unit, signal_unit(b, name)), scale=float(self.config["scale"]),
                        description=f"overflow rate above {name} = {lvl:g} ({site.name})")
        b.add(site.channel, -k * dl * softplus((h - lvl) / dl), f"storage.overflow@{site.name}")


@register
class Leak(Term):
    family, kind = "storage", "leak"
    description = "linear leak"
    equation = "M = −k·h"
    options = {"k": 0.0, "upper": 1e3, "scale": 1.0}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("level")
        k = b.parameter(site.param_name("k_leak"), float(self.config["k"]), 0.0, float(self.config["upper"]),
                        unit=ratio_unit(site.force_unit, signal_unit(b, name)), scale=float(self.config["scale"]),
                        description=f"linear leak rate ({site.name})")
        b.add(site.channel, -k * b[name], f"storage.leak@{site.name}")
