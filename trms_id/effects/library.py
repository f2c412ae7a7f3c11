"""The effect library of one model: built-in site effects, generic role effects, and user candidates."""

from __future__ import annotations

import logging
from typing import Any, Collection, Mapping, Sequence

from ..errors import ModelError, TrmsIdError
from ..models.augment import PLACEMENT_KEYS, parse_effect
from ..models.base import Model
from ..models.roles import ModelRoles, declarations, roles
from ..models.terms import make_term, parse_qualified
from . import generic as g
from .base import Effect, EffectLibrary
from .scales import SignalScales

log = logging.getLogger(__name__)

#: Keys of a candidate entry besides the term and its placement.
CANDIDATE_KEYS = ("name", "title", "description", "equation", "grid", "partners", "decoy", "sign")

#: The generic kinds :func:`role_effects` knows (selectable with ``library_for(..., generic=...)``).
GENERIC_KINDS = ("coulomb", "stribeck", "drag", "bias", "cubic_stiffness", "overflow", "delay", "lag", "deadzone",
                 "saturation", "coupling", "offset", "scale", "drift")


def builtin_effects() -> EffectLibrary:
    """The TRMS and gyro effects (T1–T7, G1–G5, RB and their decoys), bound to the sites of those systems."""
    from .gyro import GYRO_EFFECTS
    from .trms import TRMS_EFFECTS

    return TRMS_EFFECTS + GYRO_EFFECTS


def _bounded_below(model: Model, state: str) -> bool:
    return model.signal(state).lower > float("-inf")


def role_effects(model: Model, model_roles: ModelRoles | None = None, scales: SignalScales | None = None,
                 kinds: Collection[str] | None = None) -> list[Effect]:
    """The generic effects that apply to ``model``'s roles (discovery.md §5).

    * every velocity: Coulomb and Stribeck friction, the decoy quadratic drag; the decoy constant bias where
      the acceleration equation is observed (a force equation);
    * every position with a velocity: cubic stiffness;
    * every storage that is measured or declared non-negative (a level, ``lower=0``): overflow above a
      level; a constant-inflow decoy on measured storages;
    * every input: delay, lag, dead-zone, saturation; a coupling into every velocity or storage equation it
      does not enter directly;
    * every output: offset, gain error, drift.

    An effect in an equation no residual force is extracted for (an unmeasured mass, the upper of two
    vessels) has no force-space evidence; the output-space score ranks it (:mod:`trms_id.discovery.ranking`).

    Parameters
    ----------
    kinds : collection of str, optional
        Restrict to these generic kinds (:data:`GENERIC_KINDS`); default all.
    """
    r = model_roles or roles(model)
    s = scales or SignalScales()
    want = set(GENERIC_KINDS if kinds is None else kinds)
    unknown = sorted(want - set(GENERIC_KINDS))
    if unknown:
        raise ModelError(f"effect library: unknown generic kind(s) {', '.join(unknown)} "
                         f"(kinds: {', '.join(GENERIC_KINDS)})")
    out: list[Effect] = []
    forced = {f.state: f for f in r.force_equations}
    velocities = list(r.velocities)
    for v in velocities:
        if "coulomb" in want:
            out.append(g.coulomb_friction(v.state, s))
        if "stribeck" in want:
            out.append(g.stribeck_friction(v.state, s))
        if "drag" in want:
            out.append(g.quadratic_drag(v.state, s))
        if "bias" in want and v.state in forced:
            out.append(g.bias_force(v.state, "velocity", s))
    if "cubic_stiffness" in want:
        for p in r.positions:
            if p.partner is not None:
                out.append(g.cubic_stiffness(p.state, p.partner, s))
    for st in r.storages:
        if "overflow" in want and (st.measured or _bounded_below(model, st.state)):
            out.append(g.overflow(st.state, s))
        if "bias" in want and st.state in forced:
            out.append(g.bias_force(st.state, "storage", s))
    coulombs = {f"coulomb@{v.state}": g.LOADS for v in velocities}
    overflows = {f"overflow@{st.state}": g.LEVELS for st in r.storages
                 if st.measured or _bounded_below(model, st.state)}
    for inp in r.inputs:
        if "delay" in want:
            out.append(g.input_delay(inp.name, s))
        if "lag" in want:
            out.append(g.input_lag(inp.name, s))
        if "deadzone" in want:
            out.append(g.input_deadzone(inp.name, s, partners=coulombs))
        if "saturation" in want:
            out.append(g.input_saturation(inp.name, s, partners=overflows))
        if "coupling" in want:
            for st in list(r.velocities) + list(r.storages):
                if st.state not in inp.equations:
                    out.append(g.input_coupling(inp.name, st.state, "equation", s))
    for o in r.outputs:  # a sensor's offset, gain and drift act on its reading, whatever it measures
        if "offset" in want:
            out.append(g.output_offset(o.name, s))
        if "scale" in want:
            out.append(g.output_scale(o.name, s))
        if "drift" in want:
            out.append(g.output_drift(o.name, s))
    return out


def effect_from_entry(entry: Any, where: str, error: type[TrmsIdError] = ModelError) -> Effect:
    """A user candidate (config ``model.candidates[i]`` or a model file's ``CANDIDATES[i]``) as an Effect.

    An entry is a term with its placement and a few descriptive keys::

        {name: cogging, kind: forcing.bias, role: velocity, state: v,        # or at: <site>
         grid: {...}, title: ..., description: ..., equation: ..., partners: {other: how}, decoy: false,
         <term options>}

    ``grid`` maps term options to lists of values (every combination is a candidate column). The term
    kind and its options are checked here (``error`` names ``where``); whether the state, input or site
    exists is checked against the model by :func:`library_for`.
    """
    if isinstance(entry, Effect):
        return entry
    if not isinstance(entry, Mapping):
        raise error(f"{where}: expected a mapping with name, kind and a placement (role or at), got {entry!r}")
    if "name" not in entry or not isinstance(entry["name"], str) or not entry["name"]:
        raise error(f"{where}.name: a candidate needs a name (a string)")
    placement: dict[str, str] = {}
    site = None
    try:
        if "at" in entry:
            if "role" in entry:
                raise ModelError(f"{where}: give either 'at' (a site) or 'role', not both")
            site = entry["at"]
            if not isinstance(site, str):
                raise ModelError(f"{where}.at: expected a site name, got {site!r}")
            family, _ = parse_qualified(entry, where)
            term = {k: v for k, v in entry.items() if k not in CANDIDATE_KEYS and k != "at"}
        else:
            body = {k: v for k, v in entry.items() if k not in CANDIDATE_KEYS}
            placement, family, term = parse_effect(body, where)
        grid_raw = entry.get("grid") or {}
        if not isinstance(grid_raw, Mapping):
            raise ModelError(f"{where}.grid: expected a mapping option -> list of values")
        grid: dict[str, tuple] = {}
        for k, vals in grid_raw.items():
            if not isinstance(vals, (list, tuple)) or not vals:
                raise ModelError(f"{where}.grid.{k}: expected a non-empty list of values")
            grid[str(k)] = tuple(vals)
        first = {k: v[0] for k, v in grid.items()}
        probe = make_term(family, {**term, **first}, where)  # kind and options (incl. grid keys) valid
        partners = entry.get("partners") or {}
        if not isinstance(partners, Mapping) or not all(isinstance(v, str) for v in partners.values()):
            raise ModelError(f"{where}.partners: expected a mapping effect name -> separating experiment")
        decoy = entry.get("decoy", False)
        if not isinstance(decoy, bool):
            raise ModelError(f"{where}.decoy: expected true or false")
    except ModelError as exc:
        raise error(str(exc)) from None
    acts = getattr(probe, "acts_on", "equation") if probe is not None else "equation"
    sig = placement.get("state") or placement.get("input") or placement.get("output")
    binds = (placement["role"], sig) if placement else None
    return Effect(entry["name"], str(entry.get("title", entry["name"])),
                  str(entry.get("description", "user candidate")), str(entry.get("equation", term.get("kind", ""))),
                  site, term, grid, str(entry.get("sign", "any")), dict(partners), decoy, placement, binds,
                  f"user:{entry['name']}", acts)


def _check_against(model: Model, eff: Effect, where: str) -> None:
    """A candidate's placement must exist in the model (the role-bound ones are embedded once to check)."""
    if eff.site is not None:
        sites = declarations(model).get("sites") or {}
        if eff.site not in sites:
            raise ModelError(f"{where}.at: model {model.name} has no site {eff.site!r} "
                             f"(sites: {', '.join(sites) or 'none'})")
        return
    from ..models.augment import augment

    augment(model, [eff.spec(eff.shapes()[0])], paths=[where])


def library_for(model: Model, spec=None, user_candidates: Sequence[Any] = (), *,
                scales: SignalScales | None = None, generic: bool | str | Collection[str] = "auto",
                builtin: EffectLibrary | None = None) -> EffectLibrary:
    """The effects applicable to ``model`` (discovery.md §5), each knowing how to embed itself.

    Parameters
    ----------
    model : Model
        The nominal model (built; its declared sites, roles and file candidates come with it, :func:`~trms_id.models.roles.declarations`).
    spec : ModelSpec, optional
        The spec that built ``model``; when given, each site-bound built-in effect is embedded once and
        dropped if the system cannot take it (a term reading a signal the site lacks).
    user_candidates : sequence
        Config candidates (``model.candidates`` entries or :class:`Effect` objects).
    scales : SignalScales, optional
        Typical magnitudes from the data: generic grids and bounds are sized from them. Compute them
        from a state trajectory at the nominal fit (discovery's smoothed x̂, or the fitted free run):
        the levels of unmeasured storages are known only through the model.
    generic : "auto", bool or collection of str
        Include the generic role effects: ``"auto"`` (default) when no built-in site effect applies — a
        system with its own library (the TRMS, the gyro, a user model declaring their sites) keeps it, any
        other model gets the generic library —, ``True`` always (all kinds), ``False`` never, or only
        these :data:`GENERIC_KINDS`.
    builtin : EffectLibrary, optional
        Site-bound effects to consider (default :func:`builtin_effects`), kept where the model has the site.

    Returns
    -------
    EffectLibrary
        Built-in site effects first (TRMS/gyro names), then the generic role effects not duplicating one
        of them (same ``key`` and ``binds``), then the model file's ``CANDIDATES``, then ``user_candidates``.
    """
    r = roles(model)
    sites = declarations(model).get("sites") or {}
    chosen: list[Effect] = []
    for eff in builtin if builtin is not None else builtin_effects():
        if eff.site not in sites:
            continue
        if spec is not None:
            try:
                eff.embed(spec, eff.shapes()[0]).build()
            except ModelError as exc:
                log.debug("effect %s does not apply to %s: %s", eff.name, model.name, exc)
                continue
        chosen.append(eff)
    covered = {(e.key, e.binds) for e in chosen if e.key and e.binds}
    if generic == "auto":
        generic = not chosen
    elif isinstance(generic, str):
        raise ModelError(f"effect library: generic must be 'auto', true, false or a list of kinds, got {generic!r}")
    if generic:
        kinds = None if generic is True else tuple(generic)
        for eff in role_effects(model, r, scales, kinds):
            if (eff.key, eff.binds) not in covered:
                chosen.append(eff)
    extra = [(c, f"model {model.name}: CANDIDATES[{i}]") for i, c in enumerate(declarations(model).get("candidates") or ())]
    extra += [(c, f"model.candidates[{i}]") for i, c in enumerate(user_candidates)]
    for entry, where in extra:
        eff = effect_from_entry(entry, where)
        _check_against(model, eff, where)
        chosen.append(eff)
    names = [e.name for e in chosen]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ModelError(f"effect library of {model.name}: candidate name(s) {', '.join(dup)} used twice "
                         "(a user candidate may not reuse a library name)")
    return EffectLibrary(tuple(chosen))


__all__ = ["CANDIDATE_KEYS", "GENERIC_KINDS", "PLACEMENT_KEYS", "builtin_effects", "effect_from_entry", "library_for",
           "role_effects"]
