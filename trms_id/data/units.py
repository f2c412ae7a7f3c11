"""Unit names the tool understands and their conversion to SI (multiplicative, no offsets)."""

from __future__ import annotations

import math

from ..errors import ConfigError

# unit → (SI unit, factor): value_SI = factor · value
_TO_SI: dict[str, tuple[str, float]] = {
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0), "mrad": ("rad", 1e-3),
    "rev": ("rad", 2.0 * math.pi),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0), "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "rev/s": ("rad/s", 2.0 * math.pi), "Hz": ("Hz", 1.0),
    "rad/s^2": ("rad/s^2", 1.0), "deg/s^2": ("rad/s^2", math.pi / 180.0),
    "m": ("m", 1.0), "mm": ("m", 1e-3), "cm": ("m", 1e-2), "um": ("m", 1e-6),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3),
    "m/s^2": ("m/s^2", 1.0), "g": ("m/s^2", 9.80665),
    "V": ("V", 1.0), "mV": ("V", 1e-3), "A": ("A", 1.0), "mA": ("A", 1e-3),
    "N": ("N", 1.0), "N·m": ("N·m", 1.0), "Nm": ("N·m", 1.0), "N*m": ("N·m", 1.0),
    "-": ("-", 1.0), "1": ("-", 1.0), "counts": ("counts", 1.0), "counts/s": ("counts/s", 1.0),
    "MU": ("MU", 1.0),  # raw encoder "machine units" of the Feedback TRMS (Chalupa §4)
}


def known_units() -> tuple[str, ...]:
    return tuple(_TO_SI)


def to_si(unit: str, where: str = "unit") -> tuple[str, float]:
    """(SI unit, factor) for ``unit``; an unknown unit is a ConfigError naming ``where``."""
    try:
        return _TO_SI[unit]
    except KeyError:
        raise ConfigError(f"{where}: unknown unit {unit!r} (known: {', '.join(sorted(_TO_SI))})") from None


def conversion_factor(unit_from: str, unit_to: str, where: str = "unit") -> float:
    """Factor f with value[unit_to] = f · value[unit_from]; incompatible units raise ConfigError."""
    si_from, f_from = to_si(unit_from, where)
    si_to, f_to = to_si(unit_to, where)
    if si_from != si_to:
        raise ConfigError(f"{where}: cannot convert {unit_from!r} to {unit_to!r} ({si_from} vs {si_to})")
    return f_from / f_to
