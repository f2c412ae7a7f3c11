"""Generic additive forces of an equation: constant bias, coupling from an input, damping, drag.

Family ``forcing``; each adds to its site's channel (with a role site: directly to dx/dt). The
coefficient is the one parameter and is zero by default:

``bias``:     M = c₀                    (a constant force, inflow or offset; ``bound`` sets ±range)
``input``:    M = k·u                   (coupling from the site's ``input`` signal into this equation)
``damping``:  M = −c·Ω                  (viscous damping of the site's ``rate``)
``drag``:     M = −c_q·Ω·|Ω|            (quadratic, aerodynamic drag of the site's ``rate``)
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register
from ._role_units import ratio_unit, signal_unit


class _Forcing(Term):
    options = {"value": 0.0, "bound": 1e3, "scale": 1.0}
    signed = True

    def __init__(self, **options) -> None:
        super().__init__(**options)
        if not float(self.config["bound"]) > 0 or not float(self.config["scale"]) > 0:
            raise ModelError(f"term forcing.{self.kind}: options bound and scale must be positive")

    def _param(self, b: ModelBuilder, site: Site, base: str, unit: str, what: str):
        bound = float(self.config["bound"])
        return b.parameter(site.param_name(base), float(self.config["value"]), -bound if self.signed else 0.0, bound,
                           unit=unit, scale=float(self.config["scale"]), description=f"{what} ({site.name})")


@register
class BiasForcing(_Forcing):
    family, kind = "forcing", "bias"
    description = "constant additive force (bias)"
    equation = "M = c₀"

    def apply(self, b: ModelBuilder, site: Site) -> None:
        c = self._param(b, site, "bias", site.force_unit, "constant bias")
        b.add(site.channel, c, f"forcing.bias@{site.name}")


@register
class InputCoupling(_Forcing):
    family, kind = "forcing", "input"
    description = "coupling from an input into this equation"
    equation = "M = k·u"

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("input")
        k = self._param(b, site, f"k_{name}", ratio_unit(site.force_unit, signal_unit(b, name)),
                        f"coupling gain from input {name}")
        b.add(site.channel, k * b[name], f"forcing.input({name})@{site.name}")


@register
class Damping(_Forcing):
    family, kind = "forcing", "damping"
    description = "viscous damping"
    equation = "M = −c·Ω"
    signed = False

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("rate")
        c = self._param(b, site, "c_damp", ratio_unit(site.force_unit, signal_unit(b, name)), "viscous damping")
        b.add(site.channel, -c * b[name], f"forcing.damping@{site.name}")


@register
class QuadraticDragForcing(_Forcing):
    family, kind = "forcing", "drag"
    description = "quadratic (aerodynamic) drag"
    equation = "M = −c_q·Ω·|Ω|"
    signed = False

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name = site.signal("rate")
        w = b[name]
        c = self._param(b, site, "c_drag", ratio_unit(site.force_unit, f"({signal_unit(b, name)})²"), "quadratic drag")
        b.add(site.channel, -c * w * ca.fabs(w), f"forcing.drag@{site.name}")
