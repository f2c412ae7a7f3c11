"""Deterministic input signals on a uniform time grid, and the named experiments of the seed papers."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import ConfigError

DEFAULT_DT = 0.001
"""Default sample time in s: the sampling interval of the rig and of the models (Rahideh §2.2)."""

# Grid times such as 0.001*k carry rounding errors of ~1e-16 s; an edge (step, square-wave flank,
# PRBS bit boundary) that falls on a sample must belong to the new level on every machine, so edge
# comparisons are shifted by this tolerance, far below any sensible sample time.
_EDGE_TOL = 1e-9

_COMMON = {"type": None, "amplitude": 1.0, "offset": 0.0, "start": 0.0, "stop": None}
_KEYS: dict[str, dict[str, Any]] = {
    "constant": {"type": None, "value": 0.0},
    "step": dict(_COMMON),
    "sine": {**_COMMON, "frequency": None, "phase": 0.0},
    "square": {**_COMMON, "frequency": None, "duty": 0.5},
    "chirp": {**_COMMON, "f0": None, "f1": None, "sweep_time": None, "method": "linear"},
    "multisine": {**_COMMON, "band": None, "period": 10.0, "phases": "random", "seed": 0},
    "prbs": {**_COMMON, "frequency": None, "order": 10, "seed": 0},
}
"""Allowed keys of each input type with their defaults (``None``: required, or unbounded ``stop``)."""

INPUT_TYPES = tuple(_KEYS)

# Maximal-length Fibonacci LFSR feedback taps x^n + ... + 1, one per register length
# (Xilinx XAPP 052 table; maximality is verified in tests/test_inputs.py).
_LFSR_TAPS = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5),
    10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1), 14: (14, 5, 3, 1), 15: (15, 14),
    16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11), 19: (19, 6, 2, 1), 20: (20, 17),
}


def time_grid(duration: float, dt: float = DEFAULT_DT) -> np.ndarray:
    """Uniform grid ``t_k = k·dt`` (s), k = 0 … round(duration/dt), so the last sample is ≈ ``duration``.

    Parameters
    ----------
    duration : float
        Record length in s (> 0).
    dt : float
        Sample time in s (> 0).
    """
    duration = _number(duration, "duration", positive=True)
    dt = _number(dt, "dt", positive=True)
    n = int(round(duration / dt)) + 1
    if n < 2:
        raise ConfigError(f"duration ({duration:g} s) must be at least one sample time dt ({dt:g} s)")
    # k·dt (not cumulative sums) keeps every sample time exact to one rounding.
    return np.arange(n, dtype=float) * dt


def generate(spec: Mapping[str, Any] | list | tuple | float | int, t: np.ndarray, where: str = "input") -> np.ndarray:
    """Evaluate an input specification on the time grid ``t``.

    Parameters
    ----------
    spec : mapping, list of mappings, or number
        ``{"type": <type>, <keys>}`` with ``type`` one of :data:`INPUT_TYPES`; a list is the sum of
        its entries; a number is a constant. Keys (units in brackets) shared by all types except
        ``constant``: ``amplitude`` [V, or the input's unit] (peak value; the step height for
        ``step``), ``offset`` (value outside the active window and mean level), ``start`` [s] and
        ``stop`` [s] (active window ``start <= t < stop``; the signal's own time is ``t - start``).
        Type-specific keys:

        - ``constant``: ``value``.
        - ``sine``: ``frequency`` [Hz], ``phase`` [rad]; ``offset + amplitude·sin(2π f τ + phase)``.
        - ``square``: ``frequency`` [Hz], ``duty`` (fraction of the period at ``+amplitude``, first).
        - ``chirp``: ``f0``, ``f1`` [Hz], ``sweep_time`` [s], ``method`` (``linear`` or ``logarithmic``);
          a sine whose frequency sweeps f0 → f1 over ``sweep_time`` and then stays at f1 (phase-continuous).
        - ``multisine``: ``band`` [f_lo, f_hi] in Hz, ``period`` [s], ``phases`` (``random`` or
          ``schroeder``), ``seed``; all harmonics k/period inside the band with equal amplitude,
          scaled so that the peak over one period is ``amplitude``.
        - ``prbs``: ``frequency`` [Hz] (bit rate), ``order`` (LFSR length n, 2–20; period 2^n − 1 bits),
          ``seed`` (picks the initial register); values ``offset ± amplitude``.
    t : (N,) array
        Sample times in s.
    where : str
        Config path used in error messages.

    Returns
    -------
    (N,) array
        The signal at ``t``.
    """
    t = np.asarray(t, dtype=float).ravel()
    if isinstance(spec, (list, tuple)):
        if not spec:
            raise ConfigError(f"{where}: an empty list is not an input signal")
        return sum((generate(s, t, f"{where}[{k}]") for k, s in enumerate(spec)), np.zeros(t.size))
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return np.full(t.size, _number(spec, where))
    cfg = parse_spec(spec, where)
    kind = cfg["type"]
    if kind == "constant":
        return np.full(t.size, cfg["value"])
    tau = t - cfg["start"]
    active = tau >= -_EDGE_TOL
    if cfg["stop"] is not None:
        active &= t < cfg["stop"] - _EDGE_TOL
    shape = _SHAPES[kind](np.where(active, tau, 0.0), cfg)
    return cfg["offset"] + np.where(active, cfg["amplitude"] * shape, 0.0)


def parse_spec(spec: Mapping[str, Any], where: str = "input") -> dict[str, Any]:
    """Validated copy of one input spec with all defaults filled in; errors name ``where.<key>``."""
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{where}: expected a mapping with a 'type' key, a list or a number, got {spec!r}")
    if "type" not in spec:
        raise ConfigError(f"{where}: missing key 'type' (one of {', '.join(INPUT_TYPES)})")
    kind = spec["type"]
    if kind not in _KEYS:
        raise ConfigError(f"{where}.type: unknown input type {kind!r} (known: {', '.join(INPUT_TYPES)})")
    allowed = _KEYS[kind]
    for key in spec:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}: unknown key for a {kind} input "
                              f"(allowed: {', '.join(k for k in allowed if k != 'type')})")
    cfg = {**allowed, **spec}
    for key, value in cfg.items():
        if key != "type" and value is None and key != "stop":
            raise ConfigError(f"{where}.{key}: required for a {kind} input")
    for key in ("value", "amplitude", "offset", "start", "phase"):
        if key in cfg:
            cfg[key] = _number(cfg[key], f"{where}.{key}")
    if cfg.get("stop") is not None:
        cfg["stop"] = _number(cfg["stop"], f"{where}.stop")
        if cfg["stop"] <= cfg["start"]:
            raise ConfigError(f"{where}.stop: must be after start ({cfg['start']:g} s), got {cfg['stop']:g}")
    for key in ("frequency", "f0", "f1", "sweep_time", "period"):
        if key in cfg:
            cfg[key] = _number(cfg[key], f"{where}.{key}", positive=True)
    if kind == "square":
        cfg["duty"] = _number(cfg["duty"], f"{where}.duty")
        if not 0.0 < cfg["duty"] < 1.0:
            raise ConfigError(f"{where}.duty: must lie strictly between 0 and 1, got {cfg['duty']:g}")
    if kind == "chirp" and cfg["method"] not in ("linear", "logarithmic"):
        raise ConfigError(f"{where}.method: must be 'linear' or 'logarithmic', got {cfg['method']!r}")
    if kind == "multisine":
        band = cfg["band"]
        if (not isinstance(band, (list, tuple)) or len(band) != 2):
            raise ConfigError(f"{where}.band: expected [f_lo, f_hi] in Hz, got {band!r}")
        lo = _number(band[0], f"{where}.band[0]")
        hi = _number(band[1], f"{where}.band[1]", positive=True)
        if not 0.0 <= lo <= hi:
            raise ConfigError(f"{where}.band: need 0 <= f_lo <= f_hi, got [{lo:g}, {hi:g}]")
        cfg["band"] = [lo, hi]
        if cfg["phases"] not in ("random", "schroeder"):
            raise ConfigError(f"{where}.phases: must be 'random' or 'schroeder', got {cfg['phases']!r}")
        if not _harmonics(cfg).size:
            raise ConfigError(f"{where}.band: no harmonic k/period (period {cfg['period']:g} s) lies in "
                              f"[{lo:g}, {hi:g}] Hz; widen the band or lengthen the period")
    if "seed" in cfg:
        cfg["seed"] = _integer(cfg["seed"], f"{where}.seed", minimum=0)
    if kind == "prbs":
        cfg["order"] = _integer(cfg["order"], f"{where}.order", minimum=2)
        if cfg["order"] not in _LFSR_TAPS:
            raise ConfigError(f"{where}.order: PRBS register length must be in 2..{max(_LFSR_TAPS)}, "
                              f"got {cfg['order']}")
    return cfg


# --- waveform shapes: unit amplitude, of the signal's own time tau >= 0 -------------------------
def _sine(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    return np.sin(2.0 * math.pi * cfg["frequency"] * tau + cfg["phase"])


def _cycles(tau: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Whole cycles elapsed and the fraction of the current one, with edges on samples counted forward."""
    x = tau * rate
    n = np.floor(x + _EDGE_TOL * rate)
    return n, np.clip(x - n, 0.0, 1.0)


def _square(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    _, frac = _cycles(tau, cfg["frequency"])
    return np.where(frac < cfg["duty"] - _EDGE_TOL * cfg["frequency"], 1.0, -1.0)


def _step(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    return np.ones_like(tau)


def _chirp(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    f0, f1, T = cfg["f0"], cfg["f1"], cfg["sweep_time"]
    s = np.minimum(tau, T)
    if cfg["method"] == "linear" or f0 == f1:
        cyc = f0 * s + (f1 - f0) * s ** 2 / (2.0 * T)
    else:
        k = f1 / f0
        cyc = f0 * T / math.log(k) * (k ** (s / T) - 1.0)
    cyc = cyc + f1 * np.maximum(tau - T, 0.0)  # hold f1 after the sweep, phase-continuous
    return np.sin(2.0 * math.pi * cyc)


def _harmonics(cfg: Mapping) -> np.ndarray:
    P = cfg["period"]
    lo, hi = cfg["band"]
    k = np.arange(max(1, math.ceil(lo * P - 1e-9)), math.floor(hi * P + 1e-9) + 1)
    return k.astype(float)


def _multisine_raw(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    k = _harmonics(cfg)
    if cfg["phases"] == "schroeder":
        j = np.arange(1, k.size + 1)
        phi = -math.pi * j * (j - 1) / k.size
    else:
        phi = np.random.default_rng(cfg["seed"]).uniform(0.0, 2.0 * math.pi, k.size)
    w = 2.0 * math.pi * k / cfg["period"]
    out = np.zeros_like(tau)
    for wk, pk in zip(w, phi):  # a loop over lines keeps memory at O(N), not O(N·lines)
        out += np.cos(wk * tau + pk)
    return out


def _multisine(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    # The peak is measured on a fixed dense grid over one period (40 points per period of the
    # highest line), so the scaling does not depend on the caller's grid and prefixes agree.
    k_max = _harmonics(cfg)[-1]
    m = int(max(2048, 40 * k_max))
    peak = np.max(np.abs(_multisine_raw(np.arange(m) * (cfg["period"] / m), cfg)))
    return _multisine_raw(tau, cfg) / peak


def prbs_bits(order: int, count: int, seed: int = 0) -> np.ndarray:
    """The first ``count`` bits (0/1) of the maximal-length LFSR sequence of length 2^order − 1.

    ``seed`` selects the (nonzero) initial register, i.e. a cyclic shift of the sequence.
    """
    taps = _LFSR_TAPS[order]
    period = (1 << order) - 1
    state = 1 + int(np.random.default_rng(seed).integers(period))
    n = min(count, period)
    bits = np.empty(n, dtype=np.int8)
    for i in range(n):
        bits[i] = state & 1
        fb = 0
        for tap in taps:
            fb ^= (state >> (order - tap)) & 1
        state = (state >> 1) | (fb << (order - 1))
    if count > period:
        bits = np.resize(bits, count)  # the sequence is periodic
    return bits


def _prbs(tau: np.ndarray, cfg: Mapping) -> np.ndarray:
    idx, _ = _cycles(tau, cfg["frequency"])
    idx = idx.astype(np.int64)
    bits = prbs_bits(cfg["order"], int(idx.max()) + 1 if idx.size else 1, cfg["seed"])
    return 2.0 * bits[idx] - 1.0


_SHAPES = {"step": _step, "sine": _sine, "square": _square, "chirp": _chirp, "multisine": _multisine,
           "prbs": _prbs}


# --- named experiments of the seeds ------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    """A named input experiment.

    Attributes
    ----------
    name : str
        Registry name (``rahideh_mode_1``, ``yaw_sine``, ...).
    inputs : mapping input name → spec
        One :func:`generate` spec per TRMS input (``u_v`` main, ``u_h`` tail voltage, V).
    duration : float
        Default record length in s. The seeds do not state record lengths; these are chosen
        defaults (a few periods of the slowest component).
    model : str
        The registry model the experiment was run on in the seed.
    source : str
        Table row or figure of the seed that defines it.
    description : str
        One line: what is applied to which input.
    notes : str
        The assumptions made where the seed is silent (offsets, phases, step times, durations).
    """

    name: str
    inputs: Mapping[str, Any]
    duration: float
    model: str
    source: str
    description: str = ""
    notes: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "inputs": copy.deepcopy(dict(self.inputs)), "duration": self.duration,
                "model": self.model, "source": self.source, "description": self.description, "notes": self.notes}


_OFFSET_NOTE = ("offset 0 V and zero phase assumed: the seed gives only type, frequency and amplitude; "
                "square waves start with the +amplitude half-period")


def _wave(kind: str, frequency: float, amplitude: float) -> dict:
    return {"type": kind, "frequency": frequency, "amplitude": amplitude}


def _zero() -> dict:
    return {"type": "constant", "value": 0.0}


# Rahideh Table 3 ("Characteristics of the sets of inputs"): (main type, f Hz, amp V, tail type, f Hz, amp V).
_TABLE3 = {
    1: ("sine", 0.5, 1.0, "sine", 0.5, 0.5),
    2: ("sine", 1.0, 2.5, "sine", 1.0, 2.5),
    3: ("square", 0.2, 1.0, "square", 0.5, 1.5),
    4: ("sine", 0.5, 1.5, "square", 0.5, 1.5),
    5: ("square", 0.2, 1.0, "sine", 0.5, 2.0),
}

_EXPERIMENTS: dict[str, Experiment] = {}
for _mode, (_mt, _mf, _ma, _tt, _tf, _ta) in _TABLE3.items():
    _EXPERIMENTS[f"rahideh_mode_{_mode}"] = Experiment(
        name=f"rahideh_mode_{_mode}",
        inputs={"u_v": _wave(_mt, _mf, _ma), "u_h": _wave(_tt, _tf, _ta)},
        duration=20.0,  # default, not in the seed: 4 periods of the slowest (0.2 Hz) component
        model="trms.newton",
        source=f"Rahideh Table 3, mode {_mode}",
        description=f"2-DOF validation input, mode {_mode}: main {_mt} {_mf:g} Hz {_ma:g} V, "
                    f"tail {_tt} {_tf:g} Hz {_ta:g} V",
        notes=_OFFSET_NOTE,
    )
_EXPERIMENTS.update({
    "yaw_sine": Experiment(
        "yaw_sine", {"u_v": _zero(), "u_h": _wave("sine", 0.2, 1.0)}, 20.0, "trms.horizontal",
        "Rahideh Fig. 11", "1-DOF horizontal: tail sine 0.2 Hz, 1 V (main rotor off)", _OFFSET_NOTE),
    "yaw_square": Experiment(
        "yaw_square", {"u_v": _zero(), "u_h": _wave("square", 0.1, 0.3)}, 20.0, "trms.horizontal",
        "Rahideh Fig. 12", "1-DOF horizontal: tail square 0.1 Hz, 0.3 V (main rotor off)", _OFFSET_NOTE),
    "pitch_sine": Experiment(
        "pitch_sine", {"u_v": _wave("sine", 0.02, 1.0), "u_h": _zero()}, 50.0, "trms.vertical",
        "Rahideh Fig. 13", "1-DOF vertical: main sine 0.02 Hz, 1 V (tail rotor off)",
        _OFFSET_NOTE + "; default duration 50 s is one period"),
    "pitch_square": Experiment(
        "pitch_square", {"u_v": _wave("square", 0.1, 1.0), "u_h": _zero()}, 20.0, "trms.vertical",
        "Rahideh Fig. 14", "1-DOF vertical: main square 0.1 Hz, 1 V (tail rotor off)", _OFFSET_NOTE),
    "chalupa_main_step": Experiment(
        "chalupa_main_step", {"u_v": {"type": "step", "amplitude": 1.0, "start": 1.0}, "u_h": _zero()},
        20.0, "trms.newton", "Chalupa Fig. 5", "main voltage step 0 → +1 V, tail at 0 V",
        "step time 1 s and duration 20 s are defaults; the seed does not give them"),
    "chalupa_tail_step": Experiment(
        "chalupa_tail_step", {"u_v": _zero(), "u_h": {"type": "step", "amplitude": 2.0, "start": 1.0}},
        20.0, "trms.newton", "Chalupa Fig. 6",
        "tail voltage step 0 → 2 V, main at 0 V (the real beam hit the yaw stopper)",
        "step time 1 s and duration 20 s are defaults; the seed does not give them"),
})


def list_experiments() -> list[str]:
    """Names of the named experiments, in definition order."""
    return list(_EXPERIMENTS)


def get_experiment(name: str) -> Experiment:
    """A copy of the :class:`Experiment` called ``name``; an unknown name is a ConfigError listing the known ones."""
    try:
        return copy.deepcopy(_EXPERIMENTS[name])  # a copy: callers may edit specs without touching the registry
    except (KeyError, TypeError):
        raise ConfigError(f"unknown experiment {name!r} (known: {', '.join(_EXPERIMENTS)})") from None


def experiment_inputs(name: str, duration: float | None = None,
                      dt: float = DEFAULT_DT) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time grid and input signals of a named experiment.

    Parameters
    ----------
    name : str
        One of :func:`list_experiments`.
    duration : float, optional
        Record length in s (default: the experiment's default duration).
    dt : float
        Sample time in s.

    Returns
    -------
    t : (N,) array
        Sample times in s.
    inputs : dict
        ``{"u_v": (N,) array, "u_h": (N,) array}`` in V.
    """
    exp = get_experiment(name)
    t = time_grid(exp.duration if duration is None else duration, dt)
    return t, {k: generate(spec, t, f"{name}.{k}") for k, spec in exp.inputs.items()}


# --- small validators --------------------------------------------------------------------------
def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if positive and not v > 0:
        raise ConfigError(f"{where}: must be positive, got {value!r}")
    return v


def _integer(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    return int(value)
