"""The candidate-effect object of the discovery library: a physics-shaped term, where it enters, and what it is confused with."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Mapping

from ..errors import ModelError

#: Where an effect acts: an additive term in a state equation, a transform of an input, or of an output.
ACTS_ON = ("equation", "input", "output")


@dataclass(frozen=True)
class Effect:
    """One candidate missing effect (discovery.md §2, §5).

    An effect is embedded either at a declared **site** of the system (``model.add`` entry with
    ``at``, the term's parameters in the site's force units), or at a **role** of any model
    (``model.effects`` entry with ``role``; :mod:`trms_id.models.augment`). ``binds`` names the role
    in both cases, so that a site-bound TRMS effect and the generic effect of the same kind on the same
    signal are recognised as one.

    Parameters
    ----------
    name : str
        Library key: ``T1h``… (two-rotor rigs), ``G1``… (MEMS gyro), ``D…`` (decoys), and for the
        generic role-based effects ``<kind>@<signal>`` (``coulomb@v``, ``delay@u``, ``offset@y``).
    title : str
        Short physical name.
    description : str
        Signature in the residual and what it is confused with.
    equation : str
        The term's equation (as the report prints it).
    site : str or None
        Declared site where the term acts (None for a role-bound effect).
    term : mapping
        The term spec without placement: ``{"kind": "family.kind", <fixed options>}``.
    grid : mapping option -> tuple of values
        Nonlinear shape options (Stribeck speed, smoothing width, delay, level), gridded; every grid
        point is a separate candidate column.
    sign : str
        The physical sign of the effect parameter, as enforced by its bounds (for the report).
    partners : mapping effect name -> str
        Confusable effects and the experiment that separates each from this one.
    decoy : bool
        True for decoys (physically plausible terms that no benchmark truth contains).
    placement : mapping
        Role-bound placement ``{"role": ..., "state"|"input"|"output": ...}`` (empty for site-bound).
    binds : tuple (role, signal) or None
        The role the effect is about, e.g. ``("velocity", "omega_h")`` for T1h.
    key : str
        The generic kind of effect (``coulomb``, ``cubic_stiffness``, ``delay``, ...); with ``binds`` it
        identifies duplicates.
    acts_on : str
        ``equation`` (residual-force space sees it), ``input`` or ``output`` (only the output score does).
    refine : mapping option -> value
        Term options that turn a gridded shape option into a fitted parameter in the candidate's refit
        (e.g. ``{"fit_level": True}`` for an overflow level): the grid point chosen by the score starts it,
        and the refit moves it where the data put it, so a truth between two grid points is not left to a
        second, wrong addition to mop up. Empty: the grid point is final.
    """

    name: str
    title: str
    description: str
    equation: str
    site: str | None
    term: Mapping[str, Any]
    grid: Mapping[str, tuple] = field(default_factory=dict)
    sign: str = "any"
    partners: Mapping[str, str] = field(default_factory=dict)
    decoy: bool = False
    placement: Mapping[str, str] = field(default_factory=dict)
    binds: tuple[str, str] | None = None
    key: str = ""
    acts_on: str = "equation"
    refine: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if (self.site is None) == (not self.placement):
            raise ModelError(f"effect {self.name}: give exactly one of a site or a role placement")
        if self.acts_on not in ACTS_ON:
            raise ModelError(f"effect {self.name}: acts_on must be one of {', '.join(ACTS_ON)}")
        if "kind" not in self.term:
            raise ModelError(f"effect {self.name}: the term needs a 'kind' (family.kind)")

    @property
    def role_bound(self) -> bool:
        return self.site is None

    @property
    def where(self) -> str:
        """Human-readable place: the site, or ``role:signal``."""
        if self.site is not None:
            return self.site
        role = self.placement["role"]
        sig = self.placement.get("state") or self.placement.get("input") or self.placement.get("output")
        return f"{role}:{sig}"

    def shapes(self) -> list[dict[str, Any]]:
        """Every grid point as an options mapping (one empty mapping without a grid)."""
        if not self.grid:
            return [{}]
        keys = list(self.grid)
        return [dict(zip(keys, vals)) for vals in itertools.product(*(self.grid[k] for k in keys))]

    def spec(self, shape: Mapping[str, Any] | None = None, *, refine: bool = False) -> dict[str, Any]:
        """The entry that embeds the effect with the given shape options.

        A ``model.add`` entry (``at: <site>``) for a site-bound effect, a ``model.effects`` entry
        (``role: ...``) for a role-bound one; :meth:`ModelSpec.with_added
        <trms_id.models.registry.ModelSpec.with_added>` puts either in its place. ``refine``: with the
        :attr:`refine` options (the shape options become fitted parameters, started at ``shape``).
        """
        entry = {**dict(self.term), **dict(shape or {}), **(dict(self.refine) if refine else {})}
        if self.site is not None:
            return {**entry, "at": self.site}
        return {**entry, **dict(self.placement)}

    def embed(self, spec, shape: Mapping[str, Any] | None = None):
        """``spec`` (a :class:`~trms_id.models.registry.ModelSpec`) with this effect added."""
        return spec.with_added(self.spec(shape))

    def augment(self, model, shape: Mapping[str, Any] | None = None):
        """The built ``model`` with this (role-bound) effect written into its equations."""
        if self.site is not None:
            raise ModelError(f"effect {self.name} is bound to site {self.site!r}: embed it in the model spec "
                             "(Effect.embed), a built model cannot take a site term")
        from ..models.augment import augment

        return augment(model, [self.spec(shape)], where=f"effect {self.name}")

    def separating_experiment(self, other: str) -> str:
        return self.partners.get(other, "an experiment that excites the two effects differently")

    def to_dict(self) -> dict:
        return {"name": self.name, "title": self.title, "description": self.description, "equation": self.equation,
                "site": self.site, "where": self.where, "term": dict(self.term),
                "grid": {k: list(v) for k, v in self.grid.items()}, "refine": dict(self.refine), "sign": self.sign,
                "partners": dict(self.partners), "decoy": self.decoy, "placement": dict(self.placement),
                "binds": list(self.binds) if self.binds else None, "key": self.key, "acts_on": self.acts_on}


class EffectLibrary:
    """An ordered, named collection of effects (PySINDy-style library object)."""

    def __init__(self, effects: tuple[Effect, ...]) -> None:
        names = [e.name for e in effects]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"effect library: duplicate effect name(s) {', '.join(dup)}")
        self.effects = tuple(effects)

    def __iter__(self):
        return iter(self.effects)

    def __len__(self) -> int:
        return len(self.effects)

    def __contains__(self, name: object) -> bool:
        return any(e.name == name for e in self.effects)

    def __getitem__(self, name: str) -> Effect:
        for e in self.effects:
            if e.name == name:
                return e
        raise KeyError(f"no effect {name!r} (effects: {', '.join(e.name for e in self.effects)})")

    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.effects)

    def subset(self, names) -> "EffectLibrary":
        return EffectLibrary(tuple(self[n] for n in names))

    def __add__(self, other: "EffectLibrary") -> "EffectLibrary":
        return EffectLibrary(self.effects + other.effects)

    def to_dict(self) -> list[dict]:
        return [e.to_dict() for e in self.effects]
