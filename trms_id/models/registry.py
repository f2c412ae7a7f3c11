"""The model registry: system names (``trms.newton``, ``gyro.linear``, ...) and user model files."""

from __future__ import annotations

import copy
import importlib
import importlib.util
import sys
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..errors import ModelError, TrmsIdError
from .base import Model, ModelBuilder, System, Term
from .terms import make_term, parse_qualified

_SYSTEMS: dict[str, System] = {}

# Modules that define the built-in systems; imported on first use of the registry.
_BUILTIN_MODULES = (
    "trms_id.models.trms_newton",
    "trms_id.models.trms_lagrange",
    "trms_id.models.trms_reduced",
    "trms_id.models.trms_chalupa",
    "trms_id.models.transfer",
    "trms_id.models.gyro",
    "trms_id.models.gyro_output",
    "trms_id.models.rig_rotor_arm",
    "trms_id.models.rig_dc_motor",
    "trms_id.models.rig_msd",
    "trms_id.models.rig_tanks",
)
_loaded = False


def register_system(cls: type[System]) -> type[System]:
    """Class decorator: make a system available by its ``name``."""
    inst = cls()
    if not inst.name:
        raise ModelError(f"system class {cls.__name__} has no name")
    _SYSTEMS[inst.name] = inst
    return cls


def _load_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _BUILTIN_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:  # a real import error inside the module must surface
                raise


def system_names() -> list[str]:
    _load_builtin()
    return sorted(_SYSTEMS)


def get_system(name: str) -> System:
    _load_builtin()
    try:
        return _SYSTEMS[name]
    except KeyError:
        raise ModelError(f"unknown model {name!r}; known models: {', '.join(sorted(_SYSTEMS))}") from None


def load_system_file(path: str | Path) -> System:
    """Load a user-written system from a Python file.

    The file must define ``SYSTEM``, an instance of a :class:`~trms_id.models.base.System`
    subclass (see ``configs/models/emps.py``). It may also define ``ROLES`` (an explicit role
    declaration, :mod:`trms_id.models.roles`) and ``CANDIDATES`` (extra candidate effects for
    ``trms-id discover``, entries as in the config's ``model.candidates``); both are attached to the
    system unless it sets them itself.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file {path} does not exist")
    mod_name = f"{_USER_MODULE_PREFIX}{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ModelError(f"model file {path} cannot be imported")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # user code: report, do not crash with its traceback
        raise ModelError(f"model file {path} failed to import: {type(exc).__name__}: {exc}") from exc
    system = getattr(module, "SYSTEM", None)
    if not isinstance(system, System):
        raise ModelError(f"model file {path} must define SYSTEM = <System subclass>()")
    for attr, var in (("roles", "ROLES"), ("candidates", "CANDIDATES")):
        if getattr(system, attr, None) is None and getattr(module, var, None) is not None:
            setattr(system, attr, getattr(module, var))
    return system


#: module-name prefix of user model files (:func:`load_system_file`): their code is the user's, not the tool's
_USER_MODULE_PREFIX = "trms_id_user_model_"


def _run_equations(system: System, b: ModelBuilder, options: Mapping[str, Any]) -> None:
    """``system.equations(b, options)``; an exception raised by a user model file's own code (a misspelt name,
    a wrong CasADi operation) becomes a :class:`ModelError` naming the file and line, as an import error of
    that file does. Exceptions of the tool's own systems stay what they are: those are the tool's bugs."""
    if not type(system).__module__.startswith(_USER_MODULE_PREFIX):
        system.equations(b, options)
        return
    module = sys.modules.get(type(system).__module__)
    try:
        system.equations(b, options)
    except TrmsIdError:
        raise
    except Exception as exc:  # user code: report where it failed, do not crash with its traceback
        path = getattr(module, "__file__", None) or "?"
        frames = [f for f in traceback.extract_tb(exc.__traceback__) if f.filename == path]
        where = f"{path}, line {frames[-1].lineno}" if frames else path
        raise ModelError(f"model {system.name}: equations() failed in {where}: {type(exc).__name__}: {exc}") \
            from exc


def load_model_source(source: str | Path) -> System:
    """A registry name or a path to a user model file (``*.py``) → the :class:`System`."""
    text = str(source)
    if text.endswith(".py") or Path(text).is_file():
        return load_system_file(text)
    return get_system(text)


def resolve_terms(system: System, terms: Mapping[str, Any] | None, where: str = "model.terms") -> dict[str, Term | None]:
    """Term instances for every slot: the system default, overridden by ``terms``."""
    terms = dict(terms or {})
    unknown = [k for k in terms if k not in system.slots]
    if unknown:
        raise ModelError(f"{where}.{unknown[0]}: model {system.name} has no term slot {unknown[0]!r} "
                         f"(slots: {', '.join(system.slots) or 'none'})")
    chosen: dict[str, Term | None] = {}
    for slot_name, slot in system.slots.items():
        if slot_name in terms:
            spec = terms[slot_name]
        elif slot.default is None:
            spec = None
        else:
            spec = {"kind": slot.default, **slot.options}
        chosen[slot_name] = make_term(slot.family, spec, f"{where}.{slot_name}")
    return chosen


def build_model(
    name: str | System,
    terms: Mapping[str, Any] | None = None,
    add: Sequence[Mapping[str, Any]] = (),
    options: Mapping[str, Any] | None = None,
    effects: Sequence[Mapping[str, Any]] = (),
) -> Model:
    """Build a model of a registered system (or a :class:`System` instance).

    Parameters
    ----------
    name : str or System
        Registry name such as ``"trms.newton"``, or a system object (e.g. from a user file).
    terms : mapping, optional
        Per-slot term choice overriding the defaults, e.g.
        ``{"friction_yaw": {"kind": "stribeck", "width": 0.02}, "coriolis_yaw": True}``.
    add : sequence of mappings, optional
        Extra additive terms at a declared site, each ``{"kind": "family.kind", "at": <site>, <options>}``.
        An entry that names a ``role`` instead of a site is treated as an entry of ``effects``.
    options : mapping, optional
        System options (e.g. ``{"current": "algebraic"}``); unknown keys raise.
    effects : sequence of mappings, optional
        Role-based additions, each ``{"kind": ..., "role": ..., "state"/"input"/"output": ..., <options>}``
        (:func:`trms_id.models.augment.augment`); applied after the system's equations, so they work on
        any model, with or without sites.
    """
    system = get_system(name) if isinstance(name, str) else name
    options = dict(options or {})
    unknown = [k for k in options if k not in system.options]
    if unknown:
        raise ModelError(f"model.options.{unknown[0]}: model {system.name} has no option {unknown[0]!r} "
                         f"(options: {', '.join(system.options) or 'none'})")
    resolved_options = {**system.options, **options}
    choices = resolve_terms(system, terms)
    site_adds, role_adds = split_additions(add)
    effects = tuple(role_adds) + tuple(effects)
    extras: list[Term] = []
    extra_sites: list[str] = []
    for k, entry in site_adds:
        where = f"model.add[{k}]"
        site = entry["at"]
        if not isinstance(site, str) or site not in system.sites:
            raise ModelError(f"{where}.at: model {system.name} has no site {site!r} "
                             f"(sites: {', '.join(system.sites) or 'none'}); a role-based addition goes under "
                             "model.effects with role: velocity|position|storage|equation|input|output")
        family, spec = parse_qualified(entry, where)
        spec = {k2: v for k2, v in entry.items() if k2 != "at"}
        term = make_term(family, spec, where)
        if term is not None:
            extras.append(term)
            extra_sites.append(site)
    b = ModelBuilder(system.name, slots=system.slots, sites=system.sites, choices=choices,
                     extras=tuple(extras), extra_sites=tuple(extra_sites))
    _run_equations(system, b, resolved_options)
    structure = {
        "system": system.name,
        "terms": {slot: (t.to_dict() if t is not None else "off") for slot, t in choices.items()},
        "add": [copy.deepcopy(dict(e)) for _, e in site_adds],
        "options": resolved_options,
    }
    # What the system declares besides its equations (sites, roles, candidate effects), so that roles(model)
    # and the effect library need only the model. Kept out of ``structure``, which records the configuration.
    declared: dict[str, Any] = {"sites": {n: {"channel": s.channel, **dict(s.signals)} for n, s in system.sites.items()}}
    roles_decl = getattr(system, "roles", None)
    if roles_decl is not None:
        from .roles import validate_declaration

        declared["roles"] = validate_declaration(roles_decl, f"model {system.name}: roles")
    candidates = getattr(system, "candidates", None)
    if candidates is not None:
        if not isinstance(candidates, (list, tuple)) or not all(isinstance(c, Mapping) for c in candidates):
            raise ModelError(f"model {system.name}: CANDIDATES must be a list of candidate mappings")
        declared["candidates"] = [copy.deepcopy(dict(c)) for c in candidates]
    model = b.build(description=system.description, structure=structure)
    model.declared = declared
    if effects:
        from .augment import augment

        model = augment(model, effects)
    return model


def split_additions(add: Sequence[Mapping[str, Any]], where: str = "model.add"
                    ) -> tuple[list[tuple[int, Mapping[str, Any]]], list[Mapping[str, Any]]]:
    """Split ``add`` entries into site-bound ones (``at``) with their index and role-bound ones (``role``)."""
    sites, roles_ = [], []
    for k, entry in enumerate(add):
        if not isinstance(entry, Mapping) or ("at" in entry) == ("role" in entry):
            raise ModelError(f"{where}[{k}]: an extra term needs 'kind' (family.kind) and either 'at' (a site) "
                             "or 'role' (a role-based effect)")
        if "at" in entry:
            sites.append((k, entry))
        else:
            roles_.append(entry)
    return sites, roles_


@dataclass(frozen=True)
class ModelSpec:
    """How to build a model: system, slot terms, site-bound additions, options, role-based effects.

    This is the object discovery grows: :meth:`with_added` appends a site-bound entry (``at``) to
    ``add`` and a role-based one (``role``) to ``effects``; :meth:`to_dict` is the ``model:`` section of
    a config that rebuilds the same model (``name`` for a registry system; a user system keeps its
    object and is named by ``name`` for the record).
    """

    system: str | System
    terms: Mapping[str, Any] = field(default_factory=dict)
    add: tuple[Mapping[str, Any], ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)
    effects: tuple[Mapping[str, Any], ...] = ()

    def build(self) -> Model:
        return build_model(self.system, terms=dict(self.terms), add=tuple(self.add), options=dict(self.options),
                           effects=tuple(self.effects))

    def with_added(self, entry: Mapping[str, Any]) -> "ModelSpec":
        entry = copy.deepcopy(dict(entry))
        if "role" in entry:
            return replace(self, effects=tuple(self.effects) + (entry,))
        return replace(self, add=tuple(self.add) + (entry,))

    def without(self, entry: Mapping[str, Any]) -> "ModelSpec":
        """The spec with the first entry equal to ``entry`` removed (ModelError if there is none)."""
        target = dict(entry)
        key = "effects" if "role" in target else "add"
        items = [dict(a) for a in getattr(self, key)]
        for i, a in enumerate(items):
            if a == target:
                return replace(self, **{key: tuple(items[:i] + items[i + 1:])})
        raise ModelError(f"model {self.system_name}: no added term {target!r} to remove")

    @property
    def additions(self) -> tuple[Mapping[str, Any], ...]:
        """Every addition, site-bound first."""
        return tuple(self.add) + tuple(self.effects)

    @property
    def system_name(self) -> str:
        return self.system if isinstance(self.system, str) else self.system.name

    def to_dict(self) -> dict:
        d = {"name": self.system_name, "terms": dict(self.terms), "add": [dict(a) for a in self.add],
             "options": dict(self.options)}
        if self.effects:
            d["effects"] = [dict(a) for a in self.effects]
        return d
