"""Symbolic model core: named signals, composable terms, and the semi-explicit DAE they build.

A *system* (one per physical device, e.g. the Newtonian TRMS) writes its equations procedurally
with a :class:`ModelBuilder`. At the places where the physics admits variants it calls
``b.apply(slot)``; the term configured for that slot (a :class:`Term` from ``terms.py``) then
declares its own parameters and either defines a named signal (e.g. the thrust ``F_v``) or adds a
contribution to a generalised-force *channel* (e.g. the pitch torque). Switching a physical effect
on or off, or adding one, is therefore a change of configuration, not a new model class.

The result is a :class:`Model`: CasADi SX expressions for

    dx/dt = f(x, z, u, p),   0 = g(x, z, u, p),   y = h(x, z, u, p)

with metadata for every signal and parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np

from ..errors import ModelError
from ..params import Parameter, ParameterSet


@dataclass(frozen=True)
class Signal:
    """A named model quantity (state, algebraic variable, input or output)."""

    name: str
    unit: str = "-"
    description: str = ""
    initial: float = 0.0  # default initial value (states and algebraic guesses)
    # Physical range of a state (a tank level ≥ 0, a lag state within its input range); ±inf when unbounded.
    lower: float = -math.inf
    upper: float = math.inf


@dataclass(frozen=True)
class Site:
    """Where a term acts: the generalised-force channel and the signals a term may read.

    ``signals`` maps role names (``rate``, ``angle``, ``speed``, ``input``, ...) to model signal
    names; ``suffix`` makes term parameter names unique per site (``b`` at suffix ``v`` → ``b_v``);
    ``names`` overrides individual parameter names (e.g. the EMPS model calls ``b`` ``Fv``).
    """

    name: str
    channel: str | None = None
    signals: Mapping[str, str] = field(default_factory=dict)
    suffix: str = ""
    names: Mapping[str, str] = field(default_factory=dict)
    description: str = ""
    force_unit: str = "N·m"  # unit of the channel (torque or force)
    rate_unit: str = "rad/s"  # unit of the site's rate signal

    def param_name(self, base: str) -> str:
        if base in self.names:
            return self.names[base]
        return f"{base}_{self.suffix}" if self.suffix else base

    def signal(self, role: str) -> str:
        try:
            return self.signals[role]
        except KeyError:
            raise ModelError(f"site {self.name!r} has no {role!r} signal (has: {', '.join(self.signals) or 'none'})") from None


@dataclass(frozen=True)
class Slot:
    """A place in a system where one term of a family is chosen (or none, if ``optional``)."""

    family: str
    site: str
    default: str | None
    description: str = ""
    options: Mapping[str, Any] = field(default_factory=dict)  # default options of the default term


class Model:
    """A built semi-explicit DAE with named signals and parameters.

    Attributes
    ----------
    x, z, u, p : casadi.SX
        Column vectors of states, algebraic variables, inputs and parameters.
    ode, alg, y : casadi.SX
        Right-hand side f, algebraic residual g and output map h.
    states, algebraics, inputs, outputs : tuple of Signal
    parameters : ParameterSet
        Defaults, bounds and metadata, in the order of ``p``.
    structure : dict
        The system name and resolved term configuration that built this model (JSON-safe).
    signals : dict
        Named intermediate expressions (thrusts, torques, ...) for inspection and plotting.
    """

    def __init__(
        self,
        name: str,
        *,
        x: ca.SX,
        z: ca.SX,
        u: ca.SX,
        p: ca.SX,
        ode: ca.SX,
        alg: ca.SX,
        y: ca.SX,
        states: tuple[Signal, ...],
        algebraics: tuple[Signal, ...],
        inputs: tuple[Signal, ...],
        outputs: tuple[Signal, ...],
        parameters: ParameterSet,
        structure: dict | None = None,
        signals: dict[str, ca.SX] | None = None,
        description: str = "",
        terms: dict[str, str] | None = None,
    ) -> None:
        self.name = name
        self.x, self.z, self.u, self.p = x, z, u, p
        self.ode, self.alg, self.y = ode, alg, y
        self.states, self.algebraics, self.inputs, self.outputs = states, algebraics, inputs, outputs
        self.parameters = parameters
        self.structure = structure or {"system": name}
        self.signals = signals or {}
        self.description = description
        self.terms = terms or {}
        self._functions: dict[str, ca.Function] = {}

    # --- sizes and names -----------------------------------------------------------------
    @property
    def nx(self) -> int:
        return self.x.numel()

    @property
    def nz(self) -> int:
        return self.z.numel()

    @property
    def nu(self) -> int:
        return self.u.numel()

    @property
    def np(self) -> int:
        return self.p.numel()

    @property
    def ny(self) -> int:
        return self.y.numel()

    @property
    def is_dae(self) -> bool:
        return self.nz > 0

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def algebraic_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.algebraics)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.outputs)

    @property
    def x0(self) -> np.ndarray:
        return np.array([s.initial for s in self.states], dtype=float)

    @property
    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) physical bounds of the states, ±inf where a state is unbounded."""
        return (np.array([s.lower for s in self.states], dtype=float),
                np.array([s.upper for s in self.states], dtype=float))

    @property
    def z0(self) -> np.ndarray:
        return np.array([s.initial for s in self.algebraics], dtype=float)

    def signal(self, name: str) -> Signal:
        for group in (self.states, self.algebraics, self.inputs, self.outputs):
            for s in group:
                if s.name == name:
                    return s
        raise ModelError(f"model {self.name}: unknown signal {name!r}")

    # --- CasADi functions, built once --------------------------------------------------------
    def _function(self, key: str, build: Callable[[], ca.Function]) -> ca.Function:
        if key not in self._functions:
            self._functions[key] = build()
        return self._functions[key]

    @property
    def f_ode(self) -> ca.Function:
        """``ode(x, z, u, p) -> xdot``."""
        return self._function("ode", lambda: ca.Function("ode", [self.x, self.z, self.u, self.p], [self.ode],
                                                         ["x", "z", "u", "p"], ["xdot"]))

    @property
    def f_alg(self) -> ca.Function:
        """``alg(x, z, u, p) -> g`` (empty for ODE models)."""
        return self._function("alg", lambda: ca.Function("alg", [self.x, self.z, self.u, self.p], [self.alg],
                                                         ["x", "z", "u", "p"], ["g"]))

    @property
    def f_out(self) -> ca.Function:
        """``out(x, z, u, p) -> y``."""
        return self._function("out", lambda: ca.Function("out", [self.x, self.z, self.u, self.p], [self.y],
                                                         ["x", "z", "u", "p"], ["y"]))

    def explicit_algebraics(self) -> ca.SX | None:
        """z as an explicit SX expression of (x, u, p) when the algebraic equations are linear in z.

        Both DAEs of the TRMS family are linear in z (quasi-static current, accelerations behind a mass
        matrix), so explicit integrators and the estimator can eliminate z exactly by one linear solve
        instead of a Newton iteration. Returns ``None`` if g is nonlinear in z.
        """
        if not self.is_dae:
            return ca.SX(0, 1)
        if "z_explicit" in self._functions:
            return self._functions["z_explicit"]  # type: ignore[return-value]
        jac = ca.jacobian(self.alg, self.z)
        if ca.depends_on(jac, self.z):
            self._functions["z_explicit"] = None  # type: ignore[assignment]
            return None
        g0 = ca.substitute(self.alg, self.z, ca.SX.zeros(self.nz))
        zexpr = ca.solve(jac, -g0)
        self._functions["z_explicit"] = zexpr  # type: ignore[assignment]
        return zexpr

    def reduced_ode(self) -> tuple[ca.SX, ca.SX]:
        """(xdot, y) with z eliminated, as SX of (x, u, p); raises if g is nonlinear in z."""
        zexpr = self.explicit_algebraics()
        if zexpr is None:
            raise ModelError(f"model {self.name}: algebraic equations are nonlinear in z; use an implicit integrator")
        if not self.is_dae:
            return self.ode, self.y
        xdot = ca.substitute(self.ode, self.z, zexpr)
        y = ca.substitute(self.y, self.z, zexpr)
        return xdot, y

    def dae_dict(self) -> dict[str, ca.SX]:
        """The DAE in the form CasADi's ``integrator`` takes (controls as ``u``)."""
        dae = {"x": self.x, "p": self.p, "u": self.u, "ode": self.ode}
        if self.is_dae:
            dae["z"] = self.z
            dae["alg"] = self.alg
        return dae

    def describe(self) -> dict:
        """JSON-safe description: signals, parameters and the term structure."""
        def sig(group):
            return [{"name": s.name, "unit": s.unit, "description": s.description,
                     **({"lower": s.lower} if math.isfinite(s.lower) else {}),
                     **({"upper": s.upper} if math.isfinite(s.upper) else {})} for s in group]

        return {
            "name": self.name,
            "description": self.description,
            "states": sig(self.states),
            "algebraics": sig(self.algebraics),
            "inputs": sig(self.inputs),
            "outputs": sig(self.outputs),
            "parameters": [p.to_dict() for p in self.parameters],
            "terms": dict(self.terms),
            "structure": self.structure,
        }

    def __repr__(self) -> str:
        return (f"Model({self.name!r}, nx={self.nx}, nz={self.nz}, nu={self.nu}, ny={self.ny}, "
                f"np={self.np})")


class ModelBuilder:
    """Collects symbols, parameters, named signals and channel contributions, then builds a Model.

    Systems and terms use it as a small symbolic workspace; every name is declared once and read
    back by name (``b["omega_m"]``).
    """

    def __init__(self, name: str, *, slots: Mapping[str, Slot] | None = None,
                 sites: Mapping[str, Site] | None = None, choices: Mapping[str, "Term | None"] | None = None,
                 extras: tuple["Term", ...] = (), extra_sites: tuple[str, ...] = ()) -> None:
        self.name = name
        self.slots = dict(slots or {})
        self.sites = dict(sites or {})
        self.choices = dict(choices or {})
        self.extras = tuple(extras)
        self.extra_sites = tuple(extra_sites)
        self._applied: set[str] = set()
        self._extras_applied = False
        self._extra_tag: str | None = None  # set while an extra (``add``) term is applied
        self._symbols: dict[str, ca.SX] = {}
        self._kind: dict[str, str] = {}
        self._states: list[tuple[Signal, ca.SX]] = []
        self._alg: list[tuple[Signal, ca.SX]] = []
        self._inputs: list[tuple[Signal, ca.SX]] = []
        self._params: list[tuple[Parameter, ca.SX]] = []
        self._derivs: dict[str, ca.SX] = {}
        self._residuals: dict[str, ca.SX] = {}
        self._outputs: list[tuple[Signal, ca.SX]] = []
        self._channels: dict[str, list[tuple[str, ca.SX]]] = {}
        self._signals: dict[str, ca.SX] = {}
        self.term_labels: dict[str, str] = {}

    # --- declarations --------------------------------------------------------------------
    def _declare(self, name: str, kind: str) -> ca.SX:
        if not name.isidentifier():
            raise ModelError(f"{self.name}: {kind} name {name!r} is not a valid identifier")
        if name in self._kind:
            raise ModelError(f"{self.name}: {name!r} declared twice (as {self._kind[name]} and {kind})")
        sym = ca.SX.sym(name)
        self._symbols[name] = sym
        self._kind[name] = kind
        return sym

    def state(self, name: str, unit: str = "-", description: str = "", initial: float = 0.0, *,
              lower: float = -math.inf, upper: float = math.inf) -> ca.SX:
        """Declare a state; ``lower``/``upper`` give its physical range (honoured by the estimator)."""
        lower, upper = float(lower), float(upper)
        if not lower < upper or math.isnan(lower) or math.isnan(upper):
            raise ModelError(f"{self.name}: state {name!r} needs lower < upper, got [{lower:g}, {upper:g}]")
        if not lower <= float(initial) <= upper:
            raise ModelError(f"{self.name}: state {name!r} default initial value {initial:g} outside "
                             f"[{lower:g}, {upper:g}]")
        sym = self._declare(name, "state")
        self._states.append((Signal(name, unit, description, float(initial), lower, upper), sym))
        return sym

    def algebraic(self, name: str, unit: str = "-", description: str = "", guess: float = 0.0) -> ca.SX:
        sym = self._declare(name, "algebraic")
        self._alg.append((Signal(name, unit, description, float(guess)), sym))
        return sym

    def input(self, name: str, unit: str = "-", description: str = "") -> ca.SX:
        sym = self._declare(name, "input")
        self._inputs.append((Signal(name, unit, description), sym))
        return sym

    def parameter(self, name: str, value: float, lower: float = -math.inf, upper: float = math.inf, *,
                  unit: str = "-", description: str = "", source: str = "", vary: bool = True,
                  scale: float | None = None) -> ca.SX:
        if self._extra_tag is not None and name in self._kind:
            # An added term may repeat a parameter a slot term already declared (a second friction law at
            # the same site, say): it gets its own name, e.g. fc_h_add0, instead of failing.
            name = f"{name}_{self._extra_tag}"
        prm = Parameter(name, value, lower, upper, unit, description, source, vary, scale)
        sym = self._declare(name, "parameter")
        self._params.append((prm, sym))
        return sym

    def constant(self, name: str, value: float, *, unit: str = "-", description: str = "", source: str = "",
                 lower: float | None = None, upper: float | None = None) -> ca.SX:
        """A parameter that is fixed by default (geometry, masses); configs may still free it or set it.

        Bounds, unless given: the sign of ``value`` (a length or a mass stays positive when freed), except for a
        temperature in °C, whose zero is a convention: above absolute zero (an ambient of −5 °C was refused as
        "outside its bounds [0, inf]")."""
        if unit in ("degC", "°C"):
            lo, hi = -273.15, math.inf
        else:
            lo, hi = (0.0, math.inf) if value >= 0 else (-math.inf, 0.0)
        lo = lo if lower is None else float(lower)
        hi = hi if upper is None else float(upper)
        return self.parameter(name, value, lo, hi, unit=unit, description=description, source=source, vary=False)

    def signal(self, name: str, expr: ca.SX | float) -> ca.SX:
        """Define a named intermediate expression (e.g. ``F_v``); later code reads it by name."""
        if name in self._kind:
            raise ModelError(f"{self.name}: {name!r} defined twice (already a {self._kind[name]})")
        expr = ca.SX(expr) if not isinstance(expr, ca.SX) else expr
        self._symbols[name] = expr
        self._kind[name] = "signal"
        self._signals[name] = expr
        return expr

    def has(self, name: str) -> bool:
        return name in self._symbols

    def __getitem__(self, name: str) -> ca.SX:
        try:
            return self._symbols[name]
        except KeyError:
            raise ModelError(f"{self.name}: unknown signal or parameter {name!r}") from None

    # --- equations -----------------------------------------------------------------------
    def derivative(self, state: str, expr: ca.SX | float) -> None:
        if self._kind.get(state) != "state":
            raise ModelError(f"{self.name}: {state!r} is not a state")
        if state in self._derivs:
            raise ModelError(f"{self.name}: derivative of {state!r} given twice")
        self._derivs[state] = ca.SX(expr) if not isinstance(expr, ca.SX) else expr

    def residual(self, algebraic: str, expr: ca.SX) -> None:
        """The algebraic equation 0 = expr associated with algebraic variable ``algebraic``."""
        if self._kind.get(algebraic) != "algebraic":
            raise ModelError(f"{self.name}: {algebraic!r} is not an algebraic variable")
        if algebraic in self._residuals:
            raise ModelError(f"{self.name}: residual of {algebraic!r} given twice")
        self._residuals[algebraic] = expr

    def output(self, name: str, expr: ca.SX, unit: str = "-", description: str = "") -> None:
        if any(s.name == name for s, _ in self._outputs):
            raise ModelError(f"{self.name}: output {name!r} declared twice")
        self._outputs.append((Signal(name, unit, description), ca.SX(expr) if not isinstance(expr, ca.SX) else expr))

    def add(self, channel: str, expr: ca.SX | float, label: str) -> None:
        """Add a contribution (a torque, force, ...) to a generalised-force channel."""
        self._channels.setdefault(channel, []).append((label, ca.SX(expr) if not isinstance(expr, ca.SX) else expr))

    def channel(self, channel: str) -> ca.SX:
        """The sum of all contributions to ``channel`` so far (zero if none).

        The extra (configuration-added) terms are applied on first read of any channel, so a
        system needs no code for them.
        """
        self.apply_extras()
        total = ca.SX(0)
        for _, expr in self._channels.get(channel, []):
            total = total + expr
        return total

    def contributions(self, channel: str) -> list[tuple[str, ca.SX]]:
        return list(self._channels.get(channel, []))

    # --- terms ---------------------------------------------------------------------------
    def apply(self, slot: str) -> bool:
        """Apply the term configured for ``slot``; returns False when the slot is switched off."""
        if slot not in self.slots:
            raise ModelError(f"{self.name}: system has no slot {slot!r}")
        if slot in self._applied:
            raise ModelError(f"{self.name}: slot {slot!r} applied twice")
        self._applied.add(slot)
        term = self.choices.get(slot)
        if term is None:
            self.term_labels[slot] = "off"
            return False
        site = self.sites[self.slots[slot].site]
        term.apply(self, site)
        self.term_labels[slot] = term.label
        return True

    def apply_extras(self) -> None:
        if self._extras_applied:
            return
        self._extras_applied = True
        for k, (term, site_name) in enumerate(zip(self.extras, self.extra_sites)):
            self._extra_tag = f"add{k}"
            try:
                term.apply(self, self.sites[site_name])
            finally:
                self._extra_tag = None
            # an added term is not bound to a slot's family, so its label names the family: cable.cubic
            self.term_labels[f"extra[{k}]@{site_name}"] = f"{term.family}.{term.label}"

    # --- assembly ------------------------------------------------------------------------
    def build(self, *, description: str = "", structure: dict | None = None) -> Model:
        missing = [s.name for s, _ in self._states if s.name not in self._derivs]
        if missing:
            raise ModelError(f"{self.name}: no derivative given for state(s) {', '.join(missing)}")
        missing = [s.name for s, _ in self._alg if s.name not in self._residuals]
        if missing:
            raise ModelError(f"{self.name}: no algebraic equation for {', '.join(missing)}")
        unapplied = [s for s in self.slots if s not in self._applied]
        if unapplied:
            raise ModelError(f"{self.name}: system never applied slot(s) {', '.join(unapplied)}")
        self.apply_extras()

        def vec(items):
            return ca.vertcat(*[sym for _, sym in items]) if items else ca.SX(0, 1)

        x = vec(self._states)
        z = vec(self._alg)
        u = vec(self._inputs)
        p = vec(self._params)
        ode = ca.vertcat(*[self._derivs[s.name] for s, _ in self._states]) if self._states else ca.SX(0, 1)
        alg = ca.vertcat(*[self._residuals[s.name] for s, _ in self._alg]) if self._alg else ca.SX(0, 1)
        y = ca.vertcat(*[e for _, e in self._outputs]) if self._outputs else ca.SX(0, 1)
        # Free symbols must all be declared: a stray symbol means a term read something it should not.
        allowed = ca.vertcat(x, z, u, p)
        for label, expr in (("ode", ode), ("alg", alg), ("outputs", y)):
            free = ca.symvar(expr)
            names = {ca.SX(s).name() for s in ca.symvar(allowed)} if allowed.numel() else set()
            stray = [s.name() for s in free if s.name() not in names]
            if stray:
                raise ModelError(f"{self.name}: {label} uses undeclared symbol(s) {', '.join(stray)}")
        return Model(
            self.name,
            x=x, z=z, u=u, p=p, ode=ode, alg=alg, y=y,
            states=tuple(s for s, _ in self._states),
            algebraics=tuple(s for s, _ in self._alg),
            inputs=tuple(s for s, _ in self._inputs),
            outputs=tuple(s for s, _ in self._outputs),
            parameters=ParameterSet(tuple(prm for prm, _ in self._params)),
            structure=structure,
            signals=dict(self._signals),
            description=description,
            terms=dict(self.term_labels),
        )


class Term:
    """A composable physical effect: declares its parameters and acts at a :class:`Site`.

    Subclasses set ``family`` and ``kind`` and list their ``options`` with defaults; unknown
    options raise :class:`ModelError`. ``apply`` must only read signals through the site.
    """

    family: str = ""
    kind: str = ""
    description: str = ""
    equation: str = ""
    options: Mapping[str, Any] = {}

    def __init__(self, **options: Any) -> None:
        unknown = [k for k in options if k not in self.options]
        if unknown:
            allowed = ", ".join(self.options) or "none"
            raise ModelError(f"term {self.family}.{self.kind}: unknown option(s) {', '.join(unknown)} (allowed: {allowed})")
        for key, value in options.items():
            _check_option_type(f"term {self.family}.{self.kind}: option {key}", self.options[key], value)
        self.config = {**self.options, **options}

    @property
    def label(self) -> str:
        extra = {k: v for k, v in self.config.items() if self.options.get(k) != v}
        opts = ", ".join(f"{k}={v}" for k, v in extra.items())
        return f"{self.kind}({opts})" if opts else self.kind

    def apply(self, b: ModelBuilder, site: Site) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def to_dict(self) -> dict:
        return {"kind": self.kind, **self.config}


def _check_option_type(where: str, default: Any, value: Any) -> None:
    """An option must have the type of its default (bool, number, string); None defaults accept anything."""
    if default is None:
        return
    if isinstance(default, bool):
        ok = isinstance(value, bool)
        expected = "true or false"
    elif isinstance(default, (int, float)):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        expected = "a finite number"
    elif isinstance(default, str):
        ok = isinstance(value, str)
        expected = "a string"
    elif isinstance(default, (list, tuple)):
        ok = isinstance(value, (list, tuple))
        expected = "a list"
    else:
        return
    if not ok:
        raise ModelError(f"{where} must be {expected}, got {value!r}")


class System:
    """A physical device family: its sites, its slots, and the procedure that writes its equations.

    Subclasses set ``name``, ``description``, ``sites`` and ``slots`` and implement
    :meth:`equations`; :func:`trms_id.models.registry.build_model` resolves the term
    configuration and calls it.
    """

    name: str = ""
    description: str = ""
    sites: Mapping[str, Site] = {}
    slots: Mapping[str, Slot] = {}
    options: Mapping[str, Any] = {}

    def equations(self, b: ModelBuilder, options: Mapping[str, Any]) -> None:  # pragma: no cover
        raise NotImplementedError
