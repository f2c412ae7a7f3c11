"""How to build a model from a structure description, so that the loop can add and remove effect terms."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from ..errors import ModelError
from ..models.base import Model, System
from ..models.registry import build_model, load_system_file


@dataclass(frozen=True)
class ModelSpec:
    """A model structure: system (registry name or System), slot terms, added terms, options.

    Parameters
    ----------
    system : str or System
        Registry name (``"trms.newton"``) or a System instance (a user model).
    terms, add, options
        As ``build_model`` takes them.
    file : str, optional
        The user-model file the System was loaded from. A spec with a file pickles by path (the System of a
        user file lives in a module that worker processes cannot import), so refits can run in parallel.
    """

    system: str | System
    terms: Mapping[str, Any] = field(default_factory=dict)
    add: tuple[Mapping[str, Any], ...] = ()
    options: Mapping[str, Any] = field(default_factory=dict)
    file: str | None = None

    def build(self) -> Model:
        return build_model(self.system, terms=dict(self.terms), add=tuple(self.add), options=dict(self.options))

    def with_added(self, entry: Mapping[str, Any]) -> "ModelSpec":
        return replace(self, add=tuple(self.add) + (dict(entry),))

    def without(self, entry: Mapping[str, Any]) -> "ModelSpec":
        """The spec with the first ``add`` entry equal to ``entry`` removed (ModelError if there is none)."""
        adds = [dict(a) for a in self.add]
        target = dict(entry)
        for i, a in enumerate(adds):
            if a == target:
                return replace(self, add=tuple(adds[:i] + adds[i + 1:]))
        raise ModelError(f"model {self.system_name}: no added term {target!r} to remove")

    @property
    def system_name(self) -> str:
        return self.system if isinstance(self.system, str) else self.system.name

    def to_dict(self) -> dict:
        return {"name": self.system_name, "terms": dict(self.terms), "add": [dict(a) for a in self.add],
                "options": dict(self.options), **({"file": self.file} if self.file else {})}

    def __reduce__(self):
        if self.file is not None and not isinstance(self.system, str):
            return (_from_file, (self.file, dict(self.terms), tuple(dict(a) for a in self.add), dict(self.options)))
        return (ModelSpec, (self.system, dict(self.terms), tuple(dict(a) for a in self.add), dict(self.options),
                            self.file))


_LOADED: dict[str, System] = {}


def _from_file(file: str, terms, add, options) -> ModelSpec:
    """Unpickle a spec of a user model: load its file once per process."""
    key = str(Path(file).resolve())
    if key not in _LOADED:
        _LOADED[key] = load_system_file(key)
    return ModelSpec(_LOADED[key], terms, add, options, file)
