"""Transforms of a measured output: offset, scale (gain error) and drift.

Family ``output``; role-based (``model.effects: [{kind: output.offset, role: output, output: y}]``):

``offset``:  y → y + b
``scale``:   y → (1 + g)·y
``drift``:   y → y + d,  dd/dt = r   (a new state d, initially 0; r is the drift rate)

Each parameter is zero by default (the model unchanged).
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register


class OutputTransform(Term):
    acts_on = "output"
    options = {"bound": 1.0, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        if not float(self.config["bound"]) > 0:
            raise ModelError(f"term output.{self.kind}: option bound must be positive")

    def _channel(self, b: ModelBuilder, site: Site) -> tuple[str, ca.SX]:
        if not hasattr(b, "transform_output"):
            raise ModelError(f"term output.{self.kind} transforms an output: give it under model.effects with "
                             "role: output, output: <name>")
        name = site.signal("output")
        return name, b.current_output(name)

    def _param(self, b: ModelBuilder, site: Site, base: str, unit: str, what: str):
        bound = float(self.config["bound"])
        return b.parameter(site.param_name(base), float(self.config["value"]), -bound, bound, unit=unit,
                           scale=bound / 10, description=what)


@register
class OutputOffset(OutputTransform):
    family, kind = "output", "offset"
    description = "constant output (sensor) offset"
    equation = "y → y + b"

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, y = self._channel(b, site)
        off = self._param(b, site, "offset", site.force_unit, f"offset of output {name}")
        b.transform_output(name, y + off)


@register
class OutputScale(OutputTransform):
    family, kind = "output", "scale"
    description = "output gain error"
    equation = "y → (1 + g)·y"
    options = {"bound": 0.5, "value": 0.0}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, y = self._channel(b, site)
        g = self._param(b, site, "gain_error", "-", f"relative gain error of output {name}")
        b.transform_output(name, (1 + g) * y)


@register
class OutputDrift(OutputTransform):
    family, kind = "output", "drift"
    description = "linear output drift"
    equation = "y → y + d,  dd/dt = r"

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, y = self._channel(b, site)
        sn = site.param_name("drift")
        d = b.state(sn, site.force_unit, f"accumulated drift of output {name}")
        r = self._param(b, site, "drift_rate", site.rate_unit, f"drift rate of output {name}")
        b.derivative(sn, r * ca.SX(1))
        b.transform_output(name, y + d)
