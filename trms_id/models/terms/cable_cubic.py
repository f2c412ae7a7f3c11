"""Odd cubic cable stiffening on yaw (discovery.md §2, T2): M = k₃·(α_h − α₀)³, added to a linear cable.

Family ``cable``, kind ``cubic``. The cubic coefficient k₃ is a free parameter; the neutral angle α₀ is
the cable's: the linear cable's ``alpha0_<site>`` when that term estimates one (``offset: true``), else
a parameter of this term with the same name, fixed (``vary: false``) at the option ``alpha0`` (default 0 rad)
unless a config frees it. No linear stiffness is declared, so that the term can be *added* to a model
that already has a linear cable without duplicating its stiffness (the discovery loop re-embeds it with
``add: [{kind: cable.cubic, at: cable}]``). The sign of k₃ is free: a hardening cable has k₃ > 0, a
softening one k₃ < 0. Bounds ±1 N·m/rad³ are generous against the rig's ≈ 2e-3 N·m/rad linear stiffness
at |α_h| ≲ 1 rad (default, not a seed value).
"""

from __future__ import annotations

import math

from ..base import ModelBuilder, Site, Term
from . import register


@register
class CubicCable(Term):
    family, kind = "cable", "cubic"
    description = "odd cubic cable torque k₃·(α_h − α₀)³ (added to the linear cable)"
    equation = "M = k₃·(α_h − α₀)³"
    options = {"k3": 0.0, "bound": 1.0, "scale": 1e-3, "alpha0": 0.0}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        x = b[site.signal("angle")]
        neutral = site.param_name("alpha0")
        if b.has(neutral):  # the linear cable's estimated neutral angle (offset: true): one cable, one α₀
            a0 = b[neutral]
        else:
            a0 = b.parameter(neutral, float(self.config["alpha0"]), -math.pi, math.pi, unit="rad", vary=False,
                             scale=0.1, description=f"cable neutral angle α₀ ({site.name})",
                             source="default 0 rad (a symmetric cable); fixed unless a config frees it")
        k3 = b.parameter(site.param_name("k3"), float(self.config["k3"]), -float(self.config["bound"]),
                         float(self.config["bound"]), unit=f"{site.force_unit}/rad³", scale=float(self.config["scale"]),
                         description=f"cubic cable coefficient ({site.name})",
                         source="discovery.md §2 T2; default 0 (no paper value)")
        b.add(site.channel, -k3 * (x - a0) ** 3, f"cable.cubic@{site.name}")
