"""Restoring forces of a position (a spring missing from the model, or one that hardens).

Family ``stiffness``; both act at a site (or role) with an ``angle`` (position) signal and add to its
channel. Units follow the position's declared unit:

``linear``:  M = −k·(q − q₀)
``cubic``:   M = −k₃·(q − q₀)³   (hardening k₃ > 0, softening k₃ < 0)

The rest position q₀ is an option (default 0). The coefficient is the one parameter, zero by default.
"""

from __future__ import annotations

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register
from ._role_units import cubed, ratio_unit, signal_unit


class _Stiffness(Term):
    power = 1
    base = "k"
    options = {"k": 0.0, "center": 0.0, "bound": 1e3, "scale": 1.0, "signed": True}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        if not float(self.config["bound"]) > 0 or not float(self.config["scale"]) > 0:
            raise ModelError(f"term stiffness.{self.kind}: options bound and scale must be positive")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("angle")
        q = b[name] - float(self.config["center"])
        unit = signal_unit(b, name)
        unit = cubed(unit) if self.power == 3 else unit
        bound = float(self.config["bound"])
        k = b.parameter(site.param_name(self.base), float(self.config["k"]), -bound if self.config["signed"] else 0.0,
                        bound, unit=ratio_unit(site.force_unit, unit), scale=float(self.config["scale"]),
                        description=f"{self.description} coefficient ({site.name})")
        b.add(site.channel, -k * q ** self.power, f"stiffness.{self.kind}@{site.name}")


@register
class LinearStiffness(_Stiffness):
    family, kind = "stiffness", "linear"
    description = "linear spring"
    equation = "M = −k·(q − q₀)"
    power, base = 1, "k_spring"


@register
class CubicStiffness(_Stiffness):
    family, kind = "stiffness", "cubic"
    description = "cubic (hardening) stiffness"
    equation = "M = −k₃·(q − q₀)³"
    power, base = 3, "k3"
