"""Unit names the tool understands and their conversion to SI (multiplicative, no offsets).

The table covers what rigs log: angles in deg or rev, rates in deg/s or rpm, duty cycles in %, voltages in
mV, time stamps in ms or µs, accelerations in g, levels in cm, pressures in kPa or bar, flows in l/min,
temperatures in K or °C (not converted into each other: that needs an offset).
Encoder counts have no fixed factor: :func:`count_conversion` turns them into an angle (or a length) given
the encoder's stated resolution.
"""

from __future__ import annotations

import math
import re

from ..errors import ConfigError

STANDARD_GRAVITY = 9.80665
"""m/s² per g (CGPM 1901 conventional value); used for accelerometers that log in g."""

# unit → (SI unit, factor): value_SI = factor · value
_TO_SI: dict[str, tuple[str, float]] = {
    # time
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6), "µs": ("s", 1e-6), "ns": ("s", 1e-9),
    "min": ("s", 60.0), "h": ("s", 3600.0),
    # angle, angular rate and acceleration
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0), "mrad": ("rad", 1e-3),
    "rev": ("rad", 2.0 * math.pi),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0), "rpm": ("rad/s", 2.0 * math.pi / 60.0),
    "rev/min": ("rad/s", 2.0 * math.pi / 60.0), "rev/s": ("rad/s", 2.0 * math.pi), "mrad/s": ("rad/s", 1e-3),
    "Hz": ("Hz", 1.0), "kHz": ("Hz", 1e3),
    "rad/s^2": ("rad/s^2", 1.0), "deg/s^2": ("rad/s^2", math.pi / 180.0),
    # length, velocity, acceleration
    "m": ("m", 1.0), "mm": ("m", 1e-3), "cm": ("m", 1e-2), "um": ("m", 1e-6), "µm": ("m", 1e-6),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3), "cm/s": ("m/s", 1e-2),
    "m/s^2": ("m/s^2", 1.0), "mm/s^2": ("m/s^2", 1e-3), "g": ("m/s^2", STANDARD_GRAVITY),
    # electrical
    "V": ("V", 1.0), "mV": ("V", 1e-3), "uV": ("V", 1e-6), "kV": ("V", 1e3),
    "A": ("A", 1.0), "mA": ("A", 1e-3), "uA": ("A", 1e-6),
    "W": ("W", 1.0), "mW": ("W", 1e-3), "kW": ("W", 1e3), "ohm": ("ohm", 1.0),
    # force and torque
    "N": ("N", 1.0), "mN": ("N", 1e-3), "kN": ("N", 1e3),
    "N·m": ("N·m", 1.0), "Nm": ("N·m", 1.0), "N*m": ("N·m", 1.0), "mN·m": ("N·m", 1e-3), "mNm": ("N·m", 1e-3),
    # process plants: pressure, volume, flow
    "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "bar": ("Pa", 1e5), "mbar": ("Pa", 1e2),
    "psi": ("Pa", 6894.757293168361),  # 1 lbf/in² (NIST SP 811, B.8)
    "m^3": ("m^3", 1.0), "l": ("m^3", 1e-3), "ml": ("m^3", 1e-6),
    "m^3/s": ("m^3/s", 1.0), "l/s": ("m^3/s", 1e-3), "l/min": ("m^3/s", 1e-3 / 60.0),
    "ml/s": ("m^3/s", 1e-6), "ml/min": ("m^3/s", 1e-6 / 60.0),
    # temperature: kelvin, and degrees Celsius kept as their own unit (an offset, not a factor, separates
    # them, and this table converts by factors only; thermal models are usually written in °C)
    "K": ("K", 1.0), "mK": ("K", 1e-3), "degC": ("degC", 1.0), "°C": ("degC", 1.0),
    # mass and mass flow
    "kg": ("kg", 1.0), "kg/s": ("kg/s", 1.0), "kg/h": ("kg/s", 1.0 / 3600.0),
    # dimensionless
    "-": ("-", 1.0), "1": ("-", 1.0), "%": ("-", 1e-2), "permille": ("-", 1e-3), "ppm": ("-", 1e-6),
    # raw sensor units: no factor of their own (see count_conversion)
    "counts": ("counts", 1.0), "counts/s": ("counts/s", 1.0),
    "MU": ("MU", 1.0),  # raw encoder "machine units" of the Feedback TRMS (Chalupa §4)
}

# What a count becomes when the resolution is stated per revolution.
_COUNT_PER_REV = {"counts": "rad", "counts/s": "rad/s"}


def known_units() -> tuple[str, ...]:
    return tuple(_TO_SI)


def to_si(unit: str, where: str = "unit") -> tuple[str, float]:
    """(SI unit, factor) for ``unit``; an unknown unit is a ConfigError naming ``where``."""
    try:
        return _TO_SI[unit]
    except (KeyError, TypeError):
        raise ConfigError(f"{where}: unknown unit {unit!r} (known: {', '.join(sorted(_TO_SI))})") from None


def conversion_factor(unit_from: str, unit_to: str, where: str = "unit") -> float:
    """Factor f with value[unit_to] = f · value[unit_from]; incompatible units raise ConfigError."""
    si_from, f_from = to_si(unit_from, where)
    si_to, f_to = to_si(unit_to, where)
    if si_from != si_to:
        raise ConfigError(f"{where}: cannot convert {unit_from!r} to {unit_to!r} ({si_from} vs {si_to})")
    return f_from / f_to


_QUANTITY = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S+)\s*$")


def parse_quantity(text: str, where: str) -> tuple[float, str]:
    """``"0.088 deg"`` → ``(0.088, "deg")``; anything else is a ConfigError naming ``where``."""
    m = _QUANTITY.match(text) if isinstance(text, str) else None
    if m is None:
        raise ConfigError(f"{where}: expected '<number> <unit>' (e.g. '0.088 deg'), got {text!r}")
    value = float(m.group(1))
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{where}: the value must be positive, got {text!r}")
    to_si(m.group(2), where)
    return value, m.group(2)


def count_conversion(unit: str, *, counts_per_rev: float | None = None, resolution: str | None = None,
                     where: str = "unit") -> tuple[str, float]:
    """(SI unit, factor) of a recorded unit, with encoder counts resolved by their stated resolution.

    Parameters
    ----------
    unit : str
        The recorded unit (any name of the table; ``counts`` or ``counts/s`` need a resolution).
    counts_per_rev : float, optional
        Encoder counts per revolution: ``counts`` → rad, ``counts/s`` → rad/s.
    resolution : str, optional
        What one count is, ``"<number> <unit>"`` (e.g. ``"0.01 mm"``): ``counts`` → that unit's SI unit,
        ``counts/s`` → the same per second (the unit must be an angle or a length).
    where : str
        Names the field in error messages.

    Raises
    ------
    ConfigError
        Unknown unit, both or neither resolution for counts, a resolution for a unit that is not counts.
    """
    si, factor = to_si(unit, where)
    if counts_per_rev is None and resolution is None:
        return si, factor
    if si not in _COUNT_PER_REV:
        raise ConfigError(f"{where}: a resolution (counts_per_rev/resolution) is only for 'counts' or 'counts/s', "
                          f"the unit is {unit!r}")
    if counts_per_rev is not None and resolution is not None:
        raise ConfigError(f"{where}: give counts_per_rev or resolution, not both")
    if counts_per_rev is not None:
        if isinstance(counts_per_rev, bool) or not isinstance(counts_per_rev, (int, float)) \
                or not (math.isfinite(counts_per_rev) and counts_per_rev > 0):
            raise ConfigError(f"{where}: counts_per_rev must be a positive number, got {counts_per_rev!r}")
        return _COUNT_PER_REV[si], 2.0 * math.pi / float(counts_per_rev)
    value, per = parse_quantity(resolution, f"{where} resolution")
    per_si, per_factor = to_si(per)
    if per_si not in ("rad", "m"):
        raise ConfigError(f"{where}: resolution {resolution!r} must be an angle or a length per count")
    return (per_si if si == "counts" else f"{per_si}/s"), value * per_factor


def split_unit_suffix(label: str) -> tuple[str, str | None]:
    """``"Angle [deg]"`` or ``"Angle (deg)"`` → ``("Angle", "deg")`` when the bracketed text is a known unit.

    Headers of logged files often carry the unit; an unknown bracketed text is left in the name.
    """
    m = re.match(r"^(.*?)\s*[\[(]\s*([^\[\]()]+?)\s*[\])]\s*$", label)
    if m and m.group(2) in _TO_SI and m.group(1).strip():
        return m.group(1).strip(), m.group(2)
    return label, None
