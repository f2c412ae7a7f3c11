"""The model structure the loop grows: :class:`trms_id.models.registry.ModelSpec` plus the user file it came from."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..models.base import System
from ..models.registry import ModelSpec as _RegistrySpec
from ..models.registry import load_system_file


@dataclass(frozen=True)
class ModelSpec(_RegistrySpec):
    """A model structure (system, slot terms, site additions, options, role effects) and its source file.

    ``file``: the user-model file the System was loaded from. A spec with a file pickles by path (the
    System of a user file lives in a module that worker processes cannot import), so that refits of user
    models run in parallel too.
    """

    file: str | None = None

    def to_dict(self) -> dict:
        d = super().to_dict()
        if self.file:
            d["file"] = self.file
        return d

    def __reduce__(self):
        state = (dict(self.terms), tuple(dict(a) for a in self.add), dict(self.options),
                 tuple(dict(e) for e in self.effects))
        if self.file is not None and not isinstance(self.system, str):
            return (_from_file, (self.file,) + state)
        return (ModelSpec, (self.system,) + state + (self.file,))


_LOADED: dict[str, System] = {}


def _from_file(file: str, terms, add, options, effects) -> ModelSpec:
    """Unpickle a spec of a user model: load its file once per process."""
    key = str(Path(file).resolve())
    if key not in _LOADED:
        _LOADED[key] = load_system_file(key)
    return ModelSpec(_LOADED[key], terms, add, options, effects, file)
