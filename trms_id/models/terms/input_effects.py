"""Transforms of an input channel: transport delay, first-order lag, dead-zone, saturation, offset.

Family ``input``. These terms act on an input wherever the model reads it, so they are role-based
(``model.effects: [{kind: input.delay, role: input, input: u, ...}]``; :mod:`trms_id.models.augment`).
Each is written so that its parameter's default leaves the model unchanged and the parameter enters
(almost) linearly — what the discovery loop needs to score it at zero — while the nonlinear shape
(delay, time constant, level) is an option that discovery grids:

``delay``:       u → u + (τ_d/τ)·(P_τ(u) − u)     P_τ: Padé approximant (order 1 or 2) of a delay τ;
                 τ_d ∈ [0, τ] interpolates between no delay and the full delay τ; to first order in s it is
                 a delay τ_d. With ``exact: true`` τ_d is the Padé delay itself (τ_d ∈ [τ/100, 100·τ]).
                 With ``extend: true`` τ_d ∈ [0, 100·τ]: interpolated up to τ, the Padé delay τ_d itself
                 beyond (continuous at τ; the Padé poles never get faster than at τ, so an explicit
                 integrator that was stable on the grid point stays stable).
``lag``:         u → u + (T/T₀)·(ℓ − u),  dℓ/dt = (u − ℓ)/T₀; T = T₀ is a first-order lag T₀, smaller T
                 a lead-lag with the same first-order delay. ``exact: true``: dℓ/dt = (u − ℓ)/T, u → ℓ.
                 ``extend: true``: T ∈ [0, 100·T₀], interpolated up to T₀ and the lag T itself beyond.
``deadzone``:    u → ε·sp((u − δ)/ε) − ε·sp((−u − δ)/ε)   (sp = softplus; δ = 0 is exactly u)
``saturation``:  u → u − κ·ε·[sp((u − L)/ε) − sp((−u − L)/ε)],  κ ∈ [0, 1]: κ = 1 clips smoothly to ±L.
                 ``exact: true``: κ = 1 and the level L is the parameter.
``offset``:      u → u + u₀

A delay and a lag agree to first order (discovery.md §2, T5): only fast input steps separate them.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register
from .stopper import softplus


class InputTransform(Term):
    """Base of the input transforms: ``acts_on = "input"`` tells :func:`augment` where it may go."""

    acts_on = "input"

    def _check_positive(self, *keys: str) -> None:
        for key in keys:
            if not float(self.config[key]) > 0:
                raise ModelError(f"term input.{self.kind}: option {key} must be positive")

    def _channel(self, b: ModelBuilder, site: Site) -> tuple[str, ca.SX]:
        if not hasattr(b, "transform_input"):
            raise ModelError(f"term input.{self.kind} transforms an input: give it under model.effects with "
                             "role: input, input: <name> (it cannot be added at a site)")
        name = site.signal("input")
        return name, b.current_input(name)


def _check_modes(term: Term) -> None:
    # (Term checks that both are booleans: their defaults are.)
    if term.config["exact"] and term.config["extend"]:
        raise ModelError(f"term input.{term.kind}: give exact or extend, not both")


@register
class InputDelay(InputTransform):
    family, kind = "input", "delay"
    description = "input transport delay (Padé approximant)"
    equation = "u → u + (τ_d/τ)·(P_τ(u) − u)"
    options = {"delay": 0.05, "order": 2, "exact": False, "extend": False, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self._check_positive("delay")
        if self.config["order"] not in (1, 2):
            raise ModelError("term input.delay: option order must be 1 or 2 (Padé order)")
        _check_modes(self)

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, u = self._channel(b, site)
        tau = float(self.config["delay"])
        unit = b.unit(name)
        if self.config["exact"]:
            d = b.parameter(site.param_name("tau_d"), float(self.config["value"]) or tau, tau / 100, 100 * tau,
                            unit="s", scale=tau, description=f"input delay of {name} (Padé order {self.config['order']})")
            b.transform_input(name, self._pade(b, site, u, d, unit))
            return
        if self.config["extend"]:
            d = b.parameter(site.param_name("tau_d"), float(self.config["value"]), 0.0, 100 * tau, unit="s",
                            scale=tau, description=f"input delay of {name}: interpolated on a Padé delay of "
                                                   f"{tau:g} s below it, the Padé delay itself above")
            b.transform_input(name, u + ca.fmin(d, tau) / tau * (self._pade(b, site, u, ca.fmax(d, tau), unit) - u))
            return
        d = b.parameter(site.param_name("tau_d"), float(self.config["value"]), 0.0, tau, unit="s", scale=tau,
                        description=f"input delay of {name}, interpolated on a Padé delay of {tau:g} s "
                                    "(exact at the upper bound, first-order exact below)")
        b.transform_input(name, u + d / tau * (self._pade(b, site, u, tau, unit) - u))

    def _pade(self, b: ModelBuilder, site: Site, u: ca.SX, tau, unit: str) -> ca.SX:
        if self.config["order"] == 1:
            xn = site.param_name("pade")
            xi = b.state(xn, unit, f"Padé state of the delayed input {site.signal('input')}")
            b.derivative(xn, 2.0 * (u - xi) / tau)
            return 2.0 * xi - u
        # P(s) = 1 − 2a·s/(b·s² + a·s + 1), a = τ/2, b = τ²/12: states x₁ = U/(b·s² + a·s + 1), x₂ = ẋ₁.
        a, bb = tau / 2.0, tau ** 2 / 12.0
        n1, n2 = site.param_name("pade1"), site.param_name("pade2")
        x1 = b.state(n1, unit, f"Padé state 1 of the delayed input {site.signal('input')}")
        x2 = b.state(n2, f"{unit}/s", f"Padé state 2 of the delayed input {site.signal('input')}")
        b.derivative(n1, x2)
        b.derivative(n2, (u - x1 - a * x2) / bb)
        return u - 2.0 * a * x2


@register
class InputLag(InputTransform):
    family, kind = "input", "lag"
    description = "first-order input lag"
    equation = "u → u + (T/T₀)·(ℓ − u),  dℓ/dt = (u − ℓ)/T₀"
    options = {"time_constant": 0.05, "exact": False, "extend": False, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self._check_positive("time_constant")
        _check_modes(self)

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, u = self._channel(b, site)
        t0 = float(self.config["time_constant"])
        sn = site.param_name("lag")
        lag = b.state(sn, b.unit(name), f"lagged input {name}")
        if self.config["exact"]:
            T = b.parameter(site.param_name("T_lag"), float(self.config["value"]) or t0, t0 / 100, 100 * t0,
                            unit="s", scale=t0, description=f"time constant of the input lag of {name}")
            b.derivative(sn, (u - lag) / T)
            b.transform_input(name, lag)
            return
        if self.config["extend"]:
            T = b.parameter(site.param_name("T_lag"), float(self.config["value"]), 0.0, 100 * t0, unit="s",
                            scale=t0, description=f"input lag of {name}: interpolated on a lag of {t0:g} s below "
                                                  "it, the lag itself above")
            b.derivative(sn, (u - lag) / ca.fmax(T, t0))
            b.transform_input(name, u + ca.fmin(T, t0) / t0 * (lag - u))
            return
        b.derivative(sn, (u - lag) / t0)
        T = b.parameter(site.param_name("T_lag"), float(self.config["value"]), 0.0, t0, unit="s", scale=t0,
                        description=f"input lag of {name}, interpolated on a lag of {t0:g} s (exact at the "
                                    "upper bound, a lead-lag with the same first-order delay below)")
        b.transform_input(name, u + T / t0 * (lag - u))


@register
class InputDeadzone(InputTransform):
    family, kind = "input", "deadzone"
    description = "smooth symmetric input dead-zone"
    equation = "u → ε·sp((u − δ)/ε) − ε·sp((−u − δ)/ε)"
    options = {"width": 0.01, "bound": 1.0, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self._check_positive("width", "bound")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, u = self._channel(b, site)
        eps = float(self.config["width"])
        dz = b.parameter(site.param_name("dz"), float(self.config["value"]), 0.0, float(self.config["bound"]),
                         unit=b.unit(name), scale=float(self.config["bound"]) / 10,
                         description=f"dead-zone half-width of input {name} (smoothed over {eps:g})")
        b.transform_input(name, eps * (softplus((u - dz) / eps) - softplus((-u - dz) / eps)))


#: Corner width of the refitted (``exact``) saturation as a fraction of its level.
EXACT_CORNER = 1e-4


@register
class InputSaturation(InputTransform):
    family, kind = "input", "saturation"
    description = "smooth symmetric input saturation"
    equation = "u → u − κ·ε·[sp((u − L)/ε) − sp((−u − L)/ε)]"
    options = {"level": 1.0, "width": 0.01, "exact": False, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self._check_positive("level", "width")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, u = self._channel(b, site)
        lvl, eps = float(self.config["level"]), float(self.config["width"])
        if self.config["exact"]:
            L = b.parameter(site.param_name("u_sat"), float(self.config["value"]) or lvl, lvl / 100, 100 * lvl,
                            unit=b.unit(name), scale=lvl, description=f"saturation level of input {name}")
            # The clip itself: its corner rounded over EXACT_CORNER·L only. At the scoring width (1 % of the input's
            # peak) an input at the level came out ε·ln 2 short of it, and the fit moved L off the truth to make up
            # (7 V clip: L = 6.993 V, interval excluding 7; residual 10× the noise; user probe, stop 30). The input
            # is data held over each sample, so a sharp corner costs the integrator nothing.
            eps_x = EXACT_CORNER * L
            b.transform_input(name, u - eps_x * (softplus((u - L) / eps_x) - softplus((-u - L) / eps_x)))
            return
        k = b.parameter(site.param_name("kappa_sat"), float(self.config["value"]), 0.0, 1.0, unit="-", scale=1.0,
                        description=f"fraction of input {name} beyond ±{lvl:g} that saturation removes "
                                    "(1 = full saturation)")
        b.transform_input(name, u - k * eps * (softplus((u - lvl) / eps) - softplus((-u - lvl) / eps)))


@register
class InputOffset(InputTransform):
    family, kind = "input", "offset"
    description = "constant input offset"
    equation = "u → u + u₀"
    options = {"bound": 1.0, "value": 0.0}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self._check_positive("bound")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        name, u = self._channel(b, site)
        bound = float(self.config["bound"])
        u0 = b.parameter(site.param_name("offset"), float(self.config["value"]), -bound, bound, unit=b.unit(name),
                         scale=bound / 10, description=f"offset added to input {name}")
        b.transform_input(name, u + u0)
