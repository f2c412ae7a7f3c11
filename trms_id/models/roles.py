"""Physical roles of a built model's signals: positions, velocities, storages, input channels, outputs.

The candidate-effect library (:mod:`trms_id.effects`) and the residual-force step of discovery
attach to *roles*, not to signal names, so that they apply to any model (discovery.md §5):

* a **velocity** ``v`` is a state whose position ``q`` obeys dq/dt = c·v (c a non-zero constant or a
  parameter expression, e.g. the time scale of a time-scaled model); the row of ``ode`` for ``v`` is
  its *acceleration equation*;
* a **position** is the ``q`` of such a pair;
* a measured state in speed units (``rad/s``, ``m/s``, ``rpm``, …) without a position — a DC motor's shaft
  speed — is a velocity too, unless an input in its own unit feeds it (a filter of a measured rate);
* a **storage** is any other state (a tank level, a temperature, an unmeasured rotor speed, a lag state): a
  first-order state with its own *balance equation*;
* an **input channel** is an input with the state equations and outputs it enters;
* an **output** may *measure* a state: it depends on the states through exactly one of them.

Declared roles take precedence over derived ones: a :class:`~trms_id.models.base.Site` whose ``rate``
(and ``angle``) signals are states declares a velocity (and its position); a system may also carry an
explicit ``roles`` mapping (a user model file sets ``ROLES = {...}``)::

    ROLES = {"velocities": {"v": "q"},        # velocity -> its position (or None)
             "storages": ["h1", "h2"],        # first-order storage states
             "outputs": {"h2_meas": "h2"}}    # output -> the state it measures (or None)

Algebraic variables are eliminated with :meth:`Model.reduced_ode` where the DAE is linear in z (the
TRMS current and Lagrange mass-matrix forms); a DAE nonlinear in z is analysed on its ``ode`` rows
as they stand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import casadi as ca

from ..data.units import known_units, to_si
from ..errors import ModelError
from .base import Model

#: Keys of an explicit ``roles`` declaration.
DECLARATION_KEYS = ("velocities", "storages", "outputs")


def per_second(unit: str) -> str:
    """The unit of d(signal)/dt: ``rad`` → ``rad/s``, ``m/s`` → ``m/s²``, ``-`` → ``1/s``."""
    unit = (unit or "-").strip()
    if unit in ("-", "", "1"):
        return "1/s"
    for tail, repl in (("/s^2", "/s^3"), ("/s²", "/s³"), ("/s", "/s²")):
        if unit.endswith(tail):
            return unit[: -len(tail)] + repl
    return f"{unit}/s"


@dataclass(frozen=True)
class StateRole:
    """The role of one state and the equation (row of ``ode``) it owns.

    Attributes
    ----------
    state : str
        State name.
    index : int
        Its index in ``model.x`` (= its row of ``model.ode``).
    kind : str
        ``velocity``, ``position`` or ``storage``.
    partner : str or None
        For a velocity its position, for a position its velocity, for a storage None.
    equation_unit : str
        Unit of the state's derivative (acceleration units for a velocity): what an additive term in
        this equation is measured in.
    measured_by : tuple of str
        Outputs that measure this state.
    source : str
        ``declared`` (site or ``roles`` declaration), ``derived`` (from the equations) or ``derived (unit)``
        (a measured state in speed units without a position: a velocity).
    acts_in : str
        The state whose equation a force on this state's role enters: the state itself, or for a
        position the velocity at the end of its kinematic chain (dq/dt = v: the equation of v).
    """

    state: str
    index: int
    kind: str
    partner: str | None
    equation_unit: str
    measured_by: tuple[str, ...] = ()
    source: str = "derived"
    acts_in: str = ""

    def __post_init__(self) -> None:
        if not self.acts_in:
            object.__setattr__(self, "acts_in", self.state)

    @property
    def measured(self) -> bool:
        return bool(self.measured_by)

    def to_dict(self) -> dict:
        return {"state": self.state, "index": self.index, "kind": self.kind, "partner": self.partner,
                "equation_unit": self.equation_unit, "measured_by": list(self.measured_by), "source": self.source,
                "acts_in": self.acts_in}


@dataclass(frozen=True)
class InputRole:
    """An input channel: the state equations and outputs it enters (after eliminating algebraics)."""

    name: str
    unit: str
    equations: tuple[str, ...]
    outputs: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"name": self.name, "unit": self.unit, "equations": list(self.equations), "outputs": list(self.outputs)}


@dataclass(frozen=True)
class OutputRole:
    """An output and the state it measures (None when it mixes several states or none)."""

    name: str
    unit: str
    state: str | None
    direct: bool = False  # y is exactly the state (not a gain or nonlinear map of it)
    source: str = "derived"

    def to_dict(self) -> dict:
        return {"name": self.name, "unit": self.unit, "state": self.state, "direct": self.direct,
                "source": self.source}


@dataclass(frozen=True)
class ForceEquation:
    """A state equation that receives a residual force ŵ in discovery step 3.

    Attributes
    ----------
    state, index : str, int
        The state whose derivative gets the disturbance (a velocity, or a measured storage).
    kind : str
        ``velocity`` or ``storage``.
    output : str
        The output through which the equation is observed.
    measured_state : str
        The state that output measures (the position of a velocity, or the state itself).
    unit : str
        Unit of ŵ (the equation's unit, e.g. rad/s² or m/s).
    """

    state: str
    index: int
    kind: str
    output: str
    measured_state: str
    unit: str

    def to_dict(self) -> dict:
        return {"state": self.state, "index": self.index, "kind": self.kind, "output": self.output,
                "measured_state": self.measured_state, "unit": self.unit}


@dataclass(frozen=True)
class ModelRoles:
    """Every role of one model (see the module docstring); built by :func:`roles`.

    Attributes
    ----------
    model : str
        Model name.
    states : tuple of StateRole
        One per state, in state order.
    inputs : tuple of InputRole
    outputs : tuple of OutputRole
    force_equations : tuple of ForceEquation
        The equations discovery's residual-force step perturbs: acceleration equations of velocities
        whose position (or which themselves) are measured, and balance equations of measured storages.
        Never hidden states (a motor speed that no output measures).
    """

    model: str
    states: tuple[StateRole, ...]
    inputs: tuple[InputRole, ...]
    outputs: tuple[OutputRole, ...]
    force_equations: tuple[ForceEquation, ...]

    def _of(self, kind: str) -> tuple[StateRole, ...]:
        return tuple(s for s in self.states if s.kind == kind)

    @property
    def velocities(self) -> tuple[StateRole, ...]:
        return self._of("velocity")

    @property
    def positions(self) -> tuple[StateRole, ...]:
        return self._of("position")

    @property
    def storages(self) -> tuple[StateRole, ...]:
        return self._of("storage")

    def state(self, name: str) -> StateRole:
        for s in self.states:
            if s.state == name:
                return s
        raise ModelError(f"model {self.model}: no state {name!r} (states: {', '.join(s.state for s in self.states)})")

    def input(self, name: str) -> InputRole:
        for s in self.inputs:
            if s.name == name:
                return s
        raise ModelError(f"model {self.model}: no input {name!r} (inputs: {', '.join(s.name for s in self.inputs) or 'none'})")

    def output(self, name: str) -> OutputRole:
        for s in self.outputs:
            if s.name == name:
                return s
        raise ModelError(f"model {self.model}: no output {name!r} (outputs: {', '.join(s.name for s in self.outputs) or 'none'})")

    def to_dict(self) -> dict:
        return {"model": self.model, "states": [s.to_dict() for s in self.states],
                "inputs": [s.to_dict() for s in self.inputs], "outputs": [s.to_dict() for s in self.outputs],
                "force_equations": [f.to_dict() for f in self.force_equations]}

    def summary(self) -> str:
        """One line per role group (what ``trms-id models`` prints)."""
        def names(group):
            return ", ".join(s.state + (f"→{s.partner}" if s.partner and s.kind == "velocity" else "")
                             for s in group) or "none"
        lines = [f"velocities  {names(self.velocities)}", f"positions   {names(self.positions)}",
                 f"storages    {names(self.storages)}",
                 "inputs      " + (", ".join(f"{i.name}→[{', '.join(i.equations)}]" for i in self.inputs) or "none"),
                 "outputs     " + (", ".join(f"{o.name}={o.state or '?'}" for o in self.outputs) or "none"),
                 "force eqs   " + (", ".join(f"d{f.state}/dt [{f.unit}]" for f in self.force_equations) or "none")]
        return "\n".join(lines)


# --- derivation ---------------------------------------------------------------------------------

def _explicit(model: Model) -> tuple[ca.SX, ca.SX]:
    """(xdot, y) with z eliminated where possible; the raw rows otherwise."""
    if model.is_dae and model.explicit_algebraics() is not None:
        return model.reduced_ode()
    return model.ode, model.y


def _si_unit(unit: str) -> str:
    """The SI form of a unit :mod:`trms_id.data.units` knows (``deg/s`` → ``rad/s``); other units as written."""
    u = (unit or "").strip()
    return to_si(u)[0] if u in known_units() else u


def is_speed_unit(unit: str) -> bool:
    """True for a unit of linear or angular speed: one whose SI form is ``m/s`` or ``rad/s`` (``mm/s``,
    ``deg/s``, ``rpm``, … — the unit table of :mod:`trms_id.data.units`)."""
    return _si_unit(unit) in ("m/s", "rad/s")


def _filters(model: Model, xdot: ca.SX, i: int) -> bool:
    """True when state i's equation is fed by an input in the state's own unit (a lag or filter of that
    signal, dx/dt = (u − x)/τ), not by forces."""
    unit = _si_unit(model.states[i].unit)
    return any(_si_unit(u.unit) == unit and _depends(xdot[i], model.u[k]) for k, u in enumerate(model.inputs))


def _rate_partner(model: Model, row: ca.SX) -> int | None:
    """Index d if ``row`` = c·x_d with c ≠ 0 independent of x, z and u (a kinematic equation); else None."""
    if ca.depends_on(row, model.u) or (model.nz and ca.depends_on(row, model.z)):
        return None
    deps = [d for d in range(model.nx) if ca.depends_on(row, model.x[d])]
    if len(deps) != 1:
        return None
    d = deps[0]
    c = ca.jacobian(row, model.x[d])
    if not c.is_constant():
        # nonlinear in x_d (q̇ = sin v) or a parameter factor (v̇ = −(k/m)·x of an undamped oscillator):
        # a kinematic equation has a fixed factor (1, or a time scale given as a number)
        return None
    rest = ca.simplify(row - c * model.x[d])
    if not rest.is_zero() or float(ca.DM(c)) == 0.0:
        return None
    return d


def _depends(expr: ca.SX, sym: ca.SX) -> bool:
    return bool(expr.numel()) and bool(ca.depends_on(expr, sym))


def declarations(model: Model) -> Mapping[str, Any]:
    """What the model's system declared: ``sites`` (name → channel and signals), ``roles``, ``candidates``.

    Set by :func:`~trms_id.models.registry.build_model` (and carried over by ``augment``); empty for a
    model built some other way.
    """
    return getattr(model, "declared", None) or {}


def _declared(model: Model) -> tuple[dict[str, str | None], set[str], dict[str, str | None]]:
    """Velocities (→ position), storages and output → state from the model's declared sites and roles."""
    states = set(model.state_names)
    vel: dict[str, str | None] = {}
    for site in (declarations(model).get("sites") or {}).values():
        rate, angle = site.get("rate"), site.get("angle")
        if rate in states:
            vel.setdefault(rate, angle if angle in states and angle != rate else None)
    decl = declarations(model).get("roles") or {}
    where = f"model {model.name}: roles"
    if not isinstance(decl, Mapping):
        raise ModelError(f"{where}: expected a mapping with keys {', '.join(DECLARATION_KEYS)}")
    unknown = [k for k in decl if k not in DECLARATION_KEYS]
    if unknown:
        raise ModelError(f"{where}.{unknown[0]}: unknown key (allowed: {', '.join(DECLARATION_KEYS)})")
    for v, q in dict(decl.get("velocities") or {}).items():
        if v not in states:
            raise ModelError(f"{where}.velocities.{v}: not a state of the model")
        if q is not None and q not in states:
            raise ModelError(f"{where}.velocities.{v}: position {q!r} is not a state of the model")
        vel[v] = q
    storages = set()
    for s in decl.get("storages") or ():
        if s not in states:
            raise ModelError(f"{where}.storages: {s!r} is not a state of the model")
        storages.add(s)
    outs: dict[str, str | None] = {}
    for o, s in dict(decl.get("outputs") or {}).items():
        if o not in model.output_names:
            raise ModelError(f"{where}.outputs.{o}: not an output of the model")
        if s is not None and s not in states:
            raise ModelError(f"{where}.outputs.{o}: {s!r} is not a state of the model")
        outs[o] = s
    clash = sorted(storages & (set(vel) | {q for q in vel.values() if q}))
    if clash:
        raise ModelError(f"{where}: {clash[0]!r} declared both a storage and part of a position/velocity pair")
    return vel, storages, outs


def roles(model: Model) -> ModelRoles:
    """Derive (and merge with the declared) roles of a built model.

    Parameters
    ----------
    model : Model
        Any built model (registry, user file, augmented).

    Returns
    -------
    ModelRoles
    """
    xdot, y = _explicit(model)
    names = model.state_names
    decl_vel, decl_sto, decl_out = _declared(model)

    # Kinematic pairs derived from the equations: dq/dt = c·v.
    derived_vel: dict[str, str] = {}
    for i in range(model.nx):
        d = _rate_partner(model, xdot[i])
        if d is not None and d != i and derived_vel.get(names[i]) != names[d]:  # x' = y, y' = −x: one pair
            derived_vel.setdefault(names[d], names[i])
    velocity_of: dict[str, str | None] = dict(derived_vel)
    source: dict[str, str] = {v: "derived" for v in derived_vel}
    for v, q in decl_vel.items():
        velocity_of[v] = q if q is not None else derived_vel.get(v)
        source[v] = "declared"
    for s in decl_sto:  # a declared storage is never part of a pair
        velocity_of.pop(s, None)
        for v, q in list(velocity_of.items()):
            if q == s:
                velocity_of[v] = None
    position_of = {q: v for v, q in velocity_of.items() if q is not None}
    # A chain q → v → a (q̇ = v, v̇ = a, a canonical form): v's own equation is kinematic, so it is a position
    # (of a), and forces on q act in the equation at the end of the chain.
    for v in [v for v in velocity_of if v in position_of]:
        del velocity_of[v]

    def chain_end(q: str) -> str:
        seen = {q}
        while q in position_of and position_of[q] not in seen:
            q = position_of[q]
            seen.add(q)
        return q

    def back_chain(v: str) -> list[str]:
        out, q = [], velocity_of.get(v)
        while q is not None and q not in out and q != v:
            out.append(q)
            q = next((p for p, w in position_of.items() if w == q), None)
        return out

    # Outputs: the single state each depends on (through z eliminated).
    out_roles = []
    measured: dict[str, list[str]] = {}
    for j, o in enumerate(model.outputs):
        yj = y[j]
        deps = [i for i in range(model.nx) if _depends(yj, model.x[i])]
        if model.nz and _depends(yj, model.z):
            deps = []  # an output of an implicit algebraic variable: which state it measures is unknown
        st = names[deps[0]] if len(deps) == 1 else None
        src = "derived"
        if o.name in decl_out:
            st, src = decl_out[o.name], "declared"
        direct = st is not None and bool(ca.is_equal(yj, model.x[names.index(st)]))
        out_roles.append(OutputRole(o.name, o.unit, st, direct, src))
        if st is not None:
            measured.setdefault(st, []).append(o.name)

    state_roles = []
    for i, s in enumerate(model.states):
        acts_in = s.name
        if s.name in velocity_of:
            kind, partner = "velocity", velocity_of[s.name]
            src = source[s.name]
        elif s.name in position_of:
            kind, partner = "position", position_of[s.name]
            src = source.get(position_of[s.name], "derived")
            acts_in = chain_end(s.name)
        elif s.name not in decl_sto and s.name in measured and is_speed_unit(s.unit) and not _filters(model, xdot, i):
            # a measured speed without a position state (a motor's shaft speed, a wheel speed): its equation
            # is an acceleration equation, where friction acts, whatever the model calls it. Unmeasured
            # speeds (the TRMS rotor speeds) stay storages: a force on them reaches no output directly; so
            # does a filter state (a measured rate through a first-order bandwidth), which is no mechanics.
            kind, partner, src = "velocity", None, "derived (unit)"
        else:
            kind, partner = "storage", None
            src = "declared" if s.name in decl_sto else "derived"
        state_roles.append(StateRole(s.name, i, kind, partner, per_second(s.unit), tuple(measured.get(s.name, ())),
                                     src, acts_in))

    inputs = []
    for k, u in enumerate(model.inputs):
        eqs = tuple(names[i] for i in range(model.nx) if _depends(xdot[i], model.u[k]))
        outs = tuple(o.name for j, o in enumerate(model.outputs) if _depends(y[j], model.u[k]))
        inputs.append(InputRole(u.name, u.unit, eqs, outs))

    forces = []
    by_name = {r.state: r for r in state_roles}
    for r in state_roles:
        if r.kind == "velocity":
            # observed through a measured position along its chain (the nearest), else measured itself
            obs = next((by_name[q] for q in back_chain(r.state) if by_name[q].measured), r if r.measured else None)
        elif r.kind == "storage":
            obs = r if r.measured else None
        else:
            continue
        if obs is not None:
            forces.append(ForceEquation(r.state, r.index, r.kind, obs.measured_by[0], obs.state, r.equation_unit))
    return ModelRoles(model.name, tuple(state_roles), tuple(inputs), tuple(out_roles), tuple(forces))


def validate_declaration(decl: Any, where: str) -> dict:
    """Check the shape of a ``roles`` declaration (names are checked against the built model later)."""
    if decl is None:
        return {}
    if not isinstance(decl, Mapping):
        raise ModelError(f"{where}: expected a mapping with keys {', '.join(DECLARATION_KEYS)}, got {decl!r}")
    unknown = [k for k in decl if k not in DECLARATION_KEYS]
    if unknown:
        raise ModelError(f"{where}.{unknown[0]}: unknown key (allowed: {', '.join(DECLARATION_KEYS)})")
    out: dict[str, Any] = {}
    if "velocities" in decl:
        vel = decl["velocities"]
        if not isinstance(vel, Mapping) or not all(isinstance(k, str) and (v is None or isinstance(v, str))
                                                   for k, v in vel.items()):
            raise ModelError(f"{where}.velocities: expected a mapping velocity state -> position state (or null)")
        out["velocities"] = dict(vel)
    if "storages" in decl:
        sto = decl["storages"]
        if not isinstance(sto, (list, tuple)) or not all(isinstance(s, str) for s in sto):
            raise ModelError(f"{where}.storages: expected a list of state names")
        out["storages"] = list(sto)
    if "outputs" in decl:
        outs = decl["outputs"]
        if not isinstance(outs, Mapping) or not all(isinstance(k, str) and (v is None or isinstance(v, str))
                                                    for k, v in outs.items()):
            raise ModelError(f"{where}.outputs: expected a mapping output -> measured state (or null)")
        out["outputs"] = dict(outs)
    return out


__all__ = ["DECLARATION_KEYS", "declarations", "ForceEquation", "InputRole", "ModelRoles", "OutputRole", "StateRole",
           "is_speed_unit", "per_second", "roles", "validate_declaration"]
