"""Units of the signals a term reads, for terms that derive their parameter units from the model."""

from __future__ import annotations

from ..base import ModelBuilder


def signal_unit(b: ModelBuilder, name: str) -> str:
    """The declared unit of state/input/algebraic ``name`` (``-`` for a named intermediate signal).

    A role builder (:class:`~trms_id.models.augment.AugmentBuilder`) knows the built model's units; a
    system's builder is asked for the signals declared so far (the builder keeps them in its private
    lists: this is the one place outside ``base.py`` that reads them).
    """
    if hasattr(b, "unit"):
        return b.unit(name)
    for group in (b._states, b._inputs, b._alg):  # noqa: SLF001 - see docstring
        for s, _ in group:
            if s.name == name:
                return s.unit
    return "-"


def cubed(unit: str) -> str:
    return f"({unit})³" if "/" in unit or "·" in unit else f"{unit}³"


def ratio_unit(num: str, den: str) -> str:
    """The unit num/den, simplified where the numerator is the denominator per second (or per s²)."""
    for tail in ("/s", "/s²", "/s^2"):
        if num == f"{den}{tail}":
            return f"1{tail}"
    if den in ("-", "", "1"):
        return num
    n = f"({num})" if "/" in num else num
    d = f"({den})" if ("/" in den or "·" in den) and not den.startswith("(") else den
    return f"{n}/{d}"
