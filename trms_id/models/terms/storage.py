"""Balance-equation effects of a first-order storage state (a tank level, a charge, a temperature).

Family ``storage``; each reads the site's ``level`` signal h and adds an outflow to its balance:

``overflow``:  −k·δ·sp((h − H)/δ)     outflow once h exceeds the level H (a weir, an overflow pipe,
                                      a saturating store); sp = softplus, δ the smoothing width
``leak``:      −k·h                   a linear leak

k ≥ 0 (1/s when the term enters dh/dt directly) is the parameter, zero by default; H and δ are options.
With ``fit_level: true`` the level H is a parameter too (``H_over``, started at ``level``, within
``level_lower``…``level_upper``): discover scores overflow on a grid of levels at k = 0, where H has no
sensitivity, and then fits H in the refit.
"""

from __future__ import annotations

import math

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
    options = {"level": 1.0, "width": 0.01, "k": 0.0, "upper": 1e3, "scale": 1.0, "fit_level": False,
               "level_lower": None, "level_upper": None}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        for key in ("width", "upper", "scale"):
            if not float(self.config[key]) > 0:
                raise ModelError(f"term storage.overflow: option {key} must be positive")
        lvl = float(self.config["level"])
        lo, hi = self._level_bounds()
        if not lo <= lvl <= hi:
            raise ModelError(f"term storage.overflow: level {lvl:g} is outside level_lower…level_upper "
                             f"[{lo:g}, {hi:g}]")

    def _level_bounds(self) -> tuple[float, float]:
        lo, hi = self.config["level_lower"], self.config["level_upper"]
        return (-math.inf if lo is None else float(lo)), (math.inf if hi is None else float(hi))

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("level")
        h = b[name]
        lvl, dl = float(self.config["level"]), float(self.config["width"])
        if self.config["fit_level"]:
            lvl = b.parameter(site.param_name("H_over"), lvl, *self._level_bounds(), unit=signal_unit(b, name),
                              scale=max(abs(lvl), dl), description=f"overflow level of {name} ({site.name})")
        k = b.parameter(site.param_name("k_over"), float(self.config["k"]), 0.0, float(self.config["upper"]),
                        unit=ratio_unit(site.force_unit, signal_unit(b, name)), scale=float(self.config["scale"]),
                        description=f"overflow rate above {name} = {float(self.config['level']):g}"
                                    f"{' (start; fitted)' if self.config['fit_level'] else ''} ({site.name})")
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
