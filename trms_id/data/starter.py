"""A starter fit config for imported datasets: the signals listed, mapped to a model's inputs and outputs.

The mapping is by name first (exact, then ignoring case and underscores), then by unit when exactly one
unmapped column has the SI unit of exactly one unmapped model signal; every unit-based choice is marked
in the file for the user to check. The model is described by plain (name, unit) pairs so this module needs
nothing from :mod:`trms_id.models`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import yaml

from .units import known_units, to_si


@dataclass(frozen=True)
class SignalMapping:
    """Model signal → dataset column, with how each pair was found and what was left over."""

    columns: Mapping[str, str] = field(default_factory=dict)
    how: Mapping[str, str] = field(default_factory=dict)  # signal → "name" | "unit"
    unmapped_inputs: tuple[str, ...] = ()
    unmapped_outputs: tuple[str, ...] = ()
    unused_columns: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"columns": dict(self.columns), "how": dict(self.how), "unmapped_inputs": list(self.unmapped_inputs),
                "unmapped_outputs": list(self.unmapped_outputs), "unused_columns": list(self.unused_columns)}


def _norm(name: str) -> str:
    return name.lower().replace("_", "").replace("-", "")


def _si(unit: str) -> str:
    return to_si(unit)[0] if unit in known_units() else unit


def map_signals(columns: Mapping[str, str], inputs: Sequence[tuple[str, str]],
                outputs: Sequence[tuple[str, str]]) -> SignalMapping:
    """Map model signals to dataset columns.

    Parameters
    ----------
    columns : mapping column → SI unit
        The dataset's signals.
    inputs, outputs : sequence of (name, unit)
        The model's inputs and outputs with their units.
    """
    free = dict(columns)
    found: dict[str, str] = {}
    how: dict[str, str] = {}
    signals = list(inputs) + list(outputs)
    for name, _ in signals:  # exact names
        if name in free:
            found[name] = name
            how[name] = "name"
            del free[name]
    for name, _ in signals:  # names ignoring case and underscores
        if name in found:
            continue
        hits = [c for c in free if _norm(c) == _norm(name)]
        if len(hits) == 1:
            found[name] = hits[0]
            how[name] = "name"
            del free[hits[0]]
    # units: only a one-to-one match is a suggestion worth writing down
    left = [(n, _si(u)) for n, u in signals if n not in found]
    for name, unit in left:
        same_signal = [n for n, u in left if u == unit and n not in found]
        same_column = [c for c, u in free.items() if u == unit]
        if len(same_signal) == 1 and len(same_column) == 1 and unit != "-":
            found[name] = same_column[0]
            how[name] = "unit"
            del free[same_column[0]]
    return SignalMapping(found, how, tuple(n for n, _ in inputs if n not in found),
                         tuple(n for n, _ in outputs if n not in found), tuple(free))


def starter_config(name: str, files: Sequence[str], columns: Mapping[str, str], *, model: str | None = None,
                   inputs: Sequence[tuple[str, str]] = (), outputs: Sequence[tuple[str, str]] = (),
                   import_spec: Mapping | None = None, notes: Sequence[str] = ()) -> str:
    """The text of a fit config for ``files`` (paths relative to where the config is written).

    Without a model the signals are listed and the model left for the user to choose; with one,
    columns are mapped to its signals (:func:`map_signals`), unmapped inputs are held constant at 0
    with a comment saying so, and unmapped outputs are left out of ``data.outputs``.
    """
    lines = [f"# Starter fit config written by 'trms-id import' for {', '.join(files)}.",
             "# Edit it, then run: trms-id fit <this file>",
             "# Signals in the data (SI units):"]
    width = max((len(c) for c in columns), default=0)
    for c, u in columns.items():
        lines.append(f"#   {c:<{width}}  [{u}]")
    for n in notes:
        lines.append(f"# note: {n}")
    doc: dict = {"name": name}
    data: dict = {}
    mapping = None
    if model is None:
        lines.append("# Choose a model: 'trms-id models' lists them; a user model is {file: my_model.py}.")
        doc["model"] = "CHOOSE_A_MODEL"
    else:
        doc["model"] = {"file": model} if model.endswith(".py") else model
        mapping = map_signals(columns, inputs, outputs)
        for s, how in mapping.how.items():
            if how == "unit":
                lines.append(f"# check: {s} <- column {mapping.columns[s]!r} was matched by unit only")
        if mapping.unmapped_outputs:
            lines.append(f"# no column found for output(s) {', '.join(mapping.unmapped_outputs)}: not measured")
        if mapping.unmapped_inputs:
            lines.append(f"# no column found for input(s) {', '.join(mapping.unmapped_inputs)}: held at 0 below "
                         "(data.inputs); map a column instead if the rig applied it")
        if mapping.unused_columns:
            lines.append(f"# columns not used by the model: {', '.join(mapping.unused_columns)}")
    entry = [{"file": f} for f in files]
    if import_spec:
        entry = [{"file": f, "import": dict(import_spec)} for f in files]
    data["train"] = entry[:-1] if len(entry) > 1 else entry
    if len(entry) > 1:
        data["validation"] = entry[-1:]
        lines.append("# the last record is held out for validation")
    if mapping is not None:
        measured = [o for o, _ in outputs if o in mapping.columns]
        if measured:
            data["outputs"] = measured
        cols = {s: c for s, c in mapping.columns.items() if s != c}
        if cols:
            data["columns"] = cols
        if mapping.unmapped_inputs:
            data["inputs"] = {n: 0.0 for n in mapping.unmapped_inputs}
    doc["data"] = data
    doc["estimation"] = {"initial_states": {"default": "estimate"}}
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, default_flow_style=False, width=100)
    return "\n".join(lines) + "\n" + text
