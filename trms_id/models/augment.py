"""Role-based embedding: add a term to any built model at a role (an equation, an input, an output).

A site-bound term (``model.add: [{kind, at: site}]``) acts on a generalised-force channel the system
declared. A *role-bound* addition (``model.effects``) needs no site: it is placed by the model's roles
(:mod:`trms_id.models.roles`) and written into the built model's equations::

    model:
      file: rig.py
      effects:
        - {kind: friction.coulomb, role: velocity, state: v, viscous: false, width: 0.01}
        - {kind: input.delay, role: input, input: u, delay: 0.05}
        - {kind: output.offset, role: output, output: q}

Placement keys (every other key is an option of the term ``kind``):

``role: velocity, state: v``     an additive term in dv/dt (reads ``rate`` = v, ``angle`` = its position)
``role: position, state: q``     an additive term in the equation of q's velocity (``angle`` = q, ``rate`` = v)
``role: storage, state: h``      an additive term in dh/dt of a first-order storage state (``level`` = h)
``role: equation, state: x``     an additive term in dx/dt of any state
``input: w`` (with the above)    the input a coupling term reads (``input`` signal of the role site)
``role: input, input: u``        the term transforms the input u wherever the model reads it
``role: output, output: y``      the term transforms the output y

Units: an additive term enters dx/dt directly, so its parameters are *per unit inertia* (or per unit
capacity): a Coulomb level on dv/dt of a carriage in m/s is in m/s² (= F_c/M). Parameter names carry
the state, input or output name as suffix (``fc_v``, ``tau_d_u``, ``offset_q``); a name the model
already uses gets ``_eff<k>`` appended.

Order: input transforms apply in list order from the measured input towards the plant (the first entry
acts on the raw input, the next on its output). Additive terms read the raw signals.
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Sequence

import casadi as ca

from ..errors import ModelError
from ..params import ParameterSet
from .base import Model, ModelBuilder, Site
from .roles import ModelRoles, declarations, per_second, roles
from .terms import make_term, parse_qualified

#: Roles an addition can name, and the placement key each needs.
PLACEMENTS = {"velocity": "state", "position": "state", "storage": "state", "equation": "state",
              "input": "input", "output": "output"}
PLACEMENT_KEYS = ("role", "state", "input", "output")


def _acts_on(term) -> str:
    """``equation`` (an additive term), ``input`` or ``output`` (a transform): a term class attribute."""
    return getattr(term, "acts_on", "equation")


class AugmentBuilder(ModelBuilder):
    """A :class:`ModelBuilder` pre-loaded with a built model's symbols, for terms applied at a role.

    Terms use it exactly as they use the system's builder (``b[name]``, ``b.parameter``, ``b.state``,
    ``b.add(channel, expr)``); transforms of inputs and outputs use :meth:`current_input` /
    :meth:`transform_input` and :meth:`current_output` / :meth:`transform_output`.
    """

    def __init__(self, model: Model) -> None:
        super().__init__(model.name)
        self.model = model
        for group, vec, kind in ((model.states, model.x, "state"), (model.algebraics, model.z, "algebraic"),
                                 (model.inputs, model.u, "input")):
            for i, s in enumerate(group):
                self._symbols[s.name] = vec[i]
                self._kind[s.name] = kind
        for i, prm in enumerate(model.parameters):
            self._symbols[prm.name] = model.p[i]
            self._kind[prm.name] = "parameter"
        for name, expr in model.signals.items():
            if name not in self._kind:
                self._symbols[name] = expr
                self._kind[name] = "signal"
        self._input_now = {s.name: model.u[i] for i, s in enumerate(model.inputs)}
        self._output_now = {s.name: model.y[j] for j, s in enumerate(model.outputs)}
        self._note = ""
        self._source = ""
        self._renamed: dict[str, str] = {}  # state names of the current effect that clashed
        self._units = {s.name: s.unit for g in (model.states, model.algebraics, model.inputs, model.outputs)
                       for s in g}
        self._extras_applied = True  # no configured extras: channels are read back only by augment()

    # --- metadata of the added parameters -------------------------------------------------------
    def parameter(self, name: str, value: float, lower: float = float("-inf"), upper: float = float("inf"), *,
                  unit: str = "-", description: str = "", source: str = "", vary: bool = True,
                  scale: float | None = None) -> ca.SX:
        # The term's own source (a paper for a TRMS term) does not hold for a role-based addition.
        return super().parameter(name, value, lower, upper, unit=unit, description=description + self._note,
                                 source=self._source, vary=vary, scale=scale)

    def state(self, name: str, unit: str = "-", description: str = "", initial: float = 0.0, *,
              lower: float = float("-inf"), upper: float = float("inf")) -> ca.SX:
        if self._extra_tag is not None and name in self._kind:
            # A second lag on the same input, say; the term keeps using its own name for the state.
            self._renamed[name] = f"{name}_{self._extra_tag}"
            name = self._renamed[name]
        return super().state(name, unit, description, initial, lower=lower, upper=upper)

    def unit(self, name: str) -> str:
        """Unit of a state, algebraic, input or output (``-`` for a named intermediate signal)."""
        if name in self._units:
            return self._units[name]
        for s, _ in self._states:
            if s.name == name:
                return s.unit
        return "-"

    def derivative(self, state: str, expr) -> None:
        state = self._renamed.get(state, state)
        if state in self.model.state_names:
            raise ModelError(f"{self.name}: an added term may not redefine the derivative of {state!r}; "
                             "add to its equation instead")
        super().derivative(state, expr)

    # --- transforms ---------------------------------------------------------------------------------
    def current_input(self, name: str) -> ca.SX:
        """The input ``name`` as the plant currently sees it (after earlier input transforms)."""
        return self._input_now[name]

    def transform_input(self, name: str, expr: ca.SX) -> None:
        self._input_now[name] = expr

    def current_output(self, name: str) -> ca.SX:
        return self._output_now[name]

    def transform_output(self, name: str, expr: ca.SX) -> None:
        self._output_now[name] = expr


def _role_site(model: Model, r: ModelRoles, placement: Mapping[str, str], where: str) -> Site:
    """The Site of a placement: the channel ``ode:<state>`` (or none for transforms) and its signals."""
    role = placement["role"]
    if role in ("velocity", "position", "storage", "equation"):
        name = placement["state"]
        if name not in model.state_names:
            raise ModelError(f"{where}.state: model {model.name} has no state {name!r} "
                             f"(states: {', '.join(model.state_names)})")
        sr = r.state(name)
        if role != "equation" and sr.kind != role:
            allowed = ", ".join(s.state for s in r.states if s.kind == role) or "none"
            raise ModelError(f"{where}.state: {name!r} is a {sr.kind} state of {model.name}, not a {role} "
                             f"({role} states: {allowed}; role: equation accepts any state)")
        signals: dict[str, str] = {"state": name}
        target = name
        if sr.kind == "velocity":
            signals.update(rate=name, velocity=name)
            if sr.partner:
                signals.update(angle=sr.partner, position=sr.partner)
        elif sr.kind == "position":
            signals.update(angle=name, position=name, rate=sr.partner, velocity=sr.partner)
            if role == "position":  # a position's force acts in its velocity's equation
                target = sr.acts_in
        else:
            signals["level"] = name
        if "input" in placement:
            inp = placement["input"]
            if inp not in model.input_names:
                raise ModelError(f"{where}.input: model {model.name} has no input {inp!r} "
                                 f"(inputs: {', '.join(model.input_names) or 'none'})")
            signals["input"] = inp
        tr = r.state(target)
        rate_unit = model.signal(signals["rate"]).unit if "rate" in signals else model.signal(name).unit
        return Site(f"{role}:{name}", channel=f"ode:{target}", signals=signals, suffix=name,
                    description=f"equation d{target}/dt", force_unit=tr.equation_unit, rate_unit=rate_unit)
    if role == "input":
        name = placement["input"]
        if name not in model.input_names:
            raise ModelError(f"{where}.input: model {model.name} has no input {name!r} "
                             f"(inputs: {', '.join(model.input_names) or 'none'})")
        unit = model.signal(name).unit
        return Site(f"input:{name}", None, {"input": name}, suffix=name, description=f"input {name}",
                    force_unit=unit, rate_unit=per_second(unit))
    name = placement["output"]
    if name not in model.output_names:
        raise ModelError(f"{where}.output: model {model.name} has no output {name!r} "
                         f"(outputs: {', '.join(model.output_names) or 'none'})")
    unit = model.signal(name).unit
    return Site(f"output:{name}", None, {"output": name}, suffix=name, description=f"output {name}",
                force_unit=unit, rate_unit=per_second(unit))


def parse_effect(entry: Any, where: str) -> tuple[dict[str, str], str, dict[str, Any]]:
    """Split one ``model.effects`` entry into (placement, family, term spec); ModelError names the field."""
    if not isinstance(entry, Mapping):
        raise ModelError(f"{where}: expected a mapping with kind (family.kind) and role, got {entry!r}")
    if "role" not in entry:
        raise ModelError(f"{where}: a role-based effect needs 'role' ({', '.join(PLACEMENTS)})")
    role = entry["role"]
    if role not in PLACEMENTS:
        raise ModelError(f"{where}.role: unknown role {role!r} (roles: {', '.join(PLACEMENTS)})")
    key = PLACEMENTS[role]
    if key not in entry:
        raise ModelError(f"{where}: role {role} needs '{key}' (the {key} it acts on)")
    placement = {"role": role}
    for k in ("state", "input", "output"):
        if k in entry:
            if not isinstance(entry[k], str):
                raise ModelError(f"{where}.{k}: expected a signal name, got {entry[k]!r}")
            allowed = (key, "input") if role in ("velocity", "position", "storage", "equation") else (key,)
            if k not in allowed:
                raise ModelError(f"{where}.{k}: not used with role {role} (give {key})")
            placement[k] = entry[k]
    family, _ = parse_qualified(entry, where)
    spec = {k: v for k, v in entry.items() if k not in PLACEMENT_KEYS}
    return placement, family, spec


def augment(model: Model, effects: Sequence[Mapping[str, Any]], where: str = "model.effects",
            paths: Sequence[str] | None = None) -> Model:
    """The model with role-based terms added (see the module docstring).

    Parameters
    ----------
    model : Model
        Any built model.
    effects : sequence of mappings
        Entries ``{kind: family.kind, role: ..., state|input|output: ..., <term options>}``.
    where : str
        Config path of the list, used in error messages (``model.effects[2].state: ...``).
    paths : sequence of str, optional
        The path of each entry instead (when the entries come from different places).

    Returns
    -------
    Model
        A new model: the original states, parameters and outputs first (same names and order), then
        the added states and parameters. ``structure["effects"]`` lists the entries, so that
        ``build_model(..., effects=...)`` rebuilds it.
    """
    if not effects:
        return model
    r = roles(model)
    b = AugmentBuilder(model)
    labels: dict[str, str] = {}
    first = len(model.structure.get("effects") or ())
    for k, entry in enumerate(effects):
        path = paths[k] if paths is not None else f"{where}[{k}]"
        placement, family, spec = parse_effect(entry, path)
        term = make_term(family, spec, path)
        if term is None:
            continue
        site = _role_site(model, r, placement, path)
        acts = _acts_on(term)
        wanted = {"input": "input", "output": "output"}.get(placement["role"], "equation")
        if acts != wanted:
            raise ModelError(f"{path}.kind: term {family}.{term.kind} acts on {'an ' if acts[0] in 'aeiou' else 'a '}"
                             f"{acts}, not at role {placement['role']} (use role: "
                             f"{ {'input': 'input', 'output': 'output'}.get(acts, 'velocity|position|storage|equation')})")
        b._extra_tag = f"eff{first + k}"
        b._renamed = {}
        b._note = ("; per unit inertia: enters d" + site.channel[4:] + "/dt directly" if acts == "equation"
                   and placement["role"] in ("velocity", "position") else "")
        b._source = f"added effect {path} ({family}.{term.kind}); default {'none' if acts != 'equation' else 'off'}"
        try:
            term.apply(b, site)
        except ModelError as exc:
            raise ModelError(f"{path}: {exc}") from None
        finally:
            b._extra_tag = None
        labels[f"effect[{first + k}]@{site.name}"] = term.label
    return _assemble(model, b, labels, [copy.deepcopy(dict(e)) for e in effects])


def _assemble(model: Model, b: AugmentBuilder, labels: dict[str, str], entries: list[dict]) -> Model:
    # Additive terms per state row.
    add = [ca.SX(0)] * model.nx
    for channel, items in b._channels.items():
        if not channel.startswith("ode:"):
            raise ModelError(f"{model.name}: an added term wrote to channel {channel!r}, which no role owns")
        i = model.state_names.index(channel[4:])
        for _, expr in items:
            add[i] = add[i] + expr
    # Input transforms: the original equations read the transformed input; added terms the raw one.
    changed = [(model.u[i], b.current_input(s.name)) for i, s in enumerate(model.inputs)
               if not ca.is_equal(b.current_input(s.name), model.u[i])]

    def sub(expr: ca.SX) -> ca.SX:
        if not changed or expr.numel() == 0:
            return expr
        return ca.substitute(expr, ca.vertcat(*[a for a, _ in changed]), ca.vertcat(*[e for _, e in changed]))

    new_states = tuple(s for s, _ in b._states)
    missing = [s.name for s in new_states if s.name not in b._derivs]
    if missing:
        raise ModelError(f"{model.name}: added state(s) {', '.join(missing)} have no derivative")
    ode_rows = [sub(model.ode[i]) + add[i] for i in range(model.nx)] + [b._derivs[s.name] for s in new_states]
    ode = ca.vertcat(*ode_rows) if ode_rows else ca.SX(0, 1)
    alg = sub(model.alg)
    y = ca.vertcat(*[sub(b.current_output(s.name)) for s in model.outputs]) if model.ny else ca.SX(0, 1)
    x = ca.vertcat(model.x, *[sym for _, sym in b._states]) if new_states else model.x
    new_params = [prm for prm, _ in b._params]
    p = ca.vertcat(model.p, *[sym for _, sym in b._params]) if new_params else model.p
    signals = {k: sub(v) for k, v in model.signals.items()}
    signals.update({k: v for k, v in b._signals.items()})
    structure = copy.deepcopy(dict(model.structure))
    structure["effects"] = list(structure.get("effects") or ()) + entries
    out = Model(model.name, x=x, z=model.z, u=model.u, p=p, ode=ode, alg=alg, y=y,
                states=tuple(model.states) + new_states, algebraics=model.algebraics, inputs=model.inputs,
                outputs=model.outputs, parameters=ParameterSet(tuple(model.parameters) + tuple(new_params)),
                structure=structure, signals=signals, description=model.description,
                terms={**model.terms, **labels})
    out.declared = dict(declarations(model))
    allowed = {ca.SX(s).name() for s in ca.symvar(ca.vertcat(out.x, out.z, out.u, out.p))}
    for label, expr in (("ode", out.ode), ("alg", out.alg), ("outputs", out.y)):
        stray = [s.name() for s in ca.symvar(expr) if s.name() not in allowed]
        if stray:
            raise ModelError(f"{model.name}: added effects use undeclared symbol(s) {', '.join(stray)} in {label}")
    return out


__all__ = ["AugmentBuilder", "PLACEMENTS", "augment", "parse_effect"]
