"""Measurement corruption: white, AR(1) coloured and slow-drift Gaussian noise, and encoder quantisation, from a seed."""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from scipy.signal import lfilter

from ..errors import ConfigError

_KEYS = ("sigma", "ar1_sigma", "ar1_phi", "ar1_tau", "drift_amplitude", "drift_period", "walk_sigma",
         "counts_per_rev", "quant_step")


@dataclass(frozen=True)
class SignalNoise:
    """How one measured signal is corrupted, in the order applied.

    ``y = Q(y_true + w + c + d)``: white noise ``w``, coloured noise ``c``, slow drift ``d``, then the
    quantiser ``Q`` (the last stage of a measurement chain, as in an encoder or ADC).

    Parameters
    ----------
    sigma : float
        Standard deviation of the white Gaussian noise, in the signal's unit.
    ar1_sigma : float
        Stationary standard deviation of the AR(1) noise ``c[k] = φ·c[k-1] + e[k]`` (signal unit);
        the innovation σ is ``ar1_sigma·sqrt(1 − φ²)`` and ``c[0]`` is drawn from the stationary law.
    ar1_phi : float or None
        Pole φ in [0, 1) per sample.
    ar1_tau : float or None
        Correlation time in s instead of φ: ``φ = exp(−dt/τ)`` at the dataset's sample time, so
        the colour does not change with decimation. Give at most one of ``ar1_phi``, ``ar1_tau``.
    drift_amplitude : float
        Amplitude of a slow sinusoidal drift ``A·sin(2π·t/T + ψ)`` (signal unit), phase ψ uniform in
        [0, 2π) from the seed: a thermal or mounting drift slower than the record, which a fit cannot
        tell from a slowly varying offset.
    drift_period : float or None
        Its period T in s (required with ``drift_amplitude``).
    walk_sigma : float
        Random-walk drift ``d[k] = d[k-1] + walk_sigma·sqrt(dt)·e[k]``, ``d[0] = 0`` (signal unit per √s): a
        non-stationary drift, as of an integrating gyro bias.
    counts_per_rev : int or None
        Encoder resolution; the quantisation step is 2π/counts (rad).
    quant_step : float or None
        Quantisation step in the signal's unit (instead of ``counts_per_rev``).
    """

    sigma: float = 0.0
    ar1_sigma: float = 0.0
    ar1_phi: float | None = None
    ar1_tau: float | None = None
    drift_amplitude: float = 0.0
    drift_period: float | None = None
    walk_sigma: float = 0.0
    counts_per_rev: int | None = None
    quant_step: float | None = None

    @classmethod
    def from_mapping(cls, spec: Mapping[str, Any], where: str = "noise") -> "SignalNoise":
        """Validated noise of one signal; unknown keys and bad values are ConfigErrors naming ``where.key``."""
        if not isinstance(spec, Mapping):
            raise ConfigError(f"{where}: expected a mapping with keys among {', '.join(_KEYS)}, got {spec!r}")
        for key in spec:
            if key not in _KEYS:
                raise ConfigError(f"{where}.{key}: unknown noise key (allowed: {', '.join(_KEYS)})")
        out: dict[str, Any] = {}
        for key in ("sigma", "ar1_sigma", "drift_amplitude", "walk_sigma"):
            if key in spec:
                out[key] = _nonneg(spec[key], f"{where}.{key}")
        if "ar1_phi" in spec and "ar1_tau" in spec:
            raise ConfigError(f"{where}.ar1_tau: give either ar1_phi or ar1_tau, not both")
        if "ar1_phi" in spec:
            phi = _nonneg(spec["ar1_phi"], f"{where}.ar1_phi")
            if not phi < 1.0:
                raise ConfigError(f"{where}.ar1_phi: must lie in [0, 1) for a stationary AR(1), got {phi:g}")
            out["ar1_phi"] = phi
        if "ar1_tau" in spec:
            out["ar1_tau"] = _nonneg(spec["ar1_tau"], f"{where}.ar1_tau", strict=True)
        if out.get("ar1_sigma", 0.0) > 0 and "ar1_phi" not in out and "ar1_tau" not in out:
            raise ConfigError(f"{where}.ar1_sigma: coloured noise needs ar1_phi or ar1_tau")
        if "drift_period" in spec:
            out["drift_period"] = _nonneg(spec["drift_period"], f"{where}.drift_period", strict=True)
        if out.get("drift_amplitude", 0.0) > 0 and "drift_period" not in out:
            raise ConfigError(f"{where}.drift_amplitude: a sinusoidal drift needs drift_period (s)")
        if "counts_per_rev" in spec and "quant_step" in spec:
            raise ConfigError(f"{where}.quant_step: give either counts_per_rev or quant_step, not both")
        if "counts_per_rev" in spec:
            c = spec["counts_per_rev"]
            if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1:
                raise ConfigError(f"{where}.counts_per_rev: expected a positive integer, got {c!r}")
            out["counts_per_rev"] = int(c)
        if "quant_step" in spec:
            out["quant_step"] = _nonneg(spec["quant_step"], f"{where}.quant_step", strict=True)
        return cls(**out)

    @property
    def step(self) -> float | None:
        """Quantisation step in the signal's unit (rad for an encoder), or None."""
        if self.counts_per_rev is not None:
            return 2.0 * math.pi / self.counts_per_rev
        return self.quant_step

    def phi(self, dt: float) -> float:
        """AR(1) pole per sample at sample time ``dt`` (s)."""
        if self.ar1_tau is not None:
            return math.exp(-dt / self.ar1_tau)
        return 0.0 if self.ar1_phi is None else self.ar1_phi

    def to_dict(self) -> dict:
        """The non-default fields (JSON/YAML-safe)."""
        return {k: getattr(self, k) for k in _KEYS if getattr(self, k) not in (None, 0.0)}


def parse_noise(spec: Mapping[str, Any] | None, where: str = "noise") -> dict[str, SignalNoise]:
    """``{signal: SignalNoise}`` from ``{signal: {sigma: ..., ...}}`` (``None`` → no noise)."""
    if spec is None:
        return {}
    if not isinstance(spec, Mapping):
        raise ConfigError(f"{where}: expected a mapping signal name → noise settings, got {spec!r}")
    return {str(name): (s if isinstance(s, SignalNoise) else SignalNoise.from_mapping(s, f"{where}.{name}"))
            for name, s in spec.items()}


def signal_rng(seed: int, name: str) -> np.random.Generator:
    """The generator of one signal's noise: a stream keyed by (seed, name).

    Keying by the name (CRC-32, stable across runs and platforms) means adding noise to another
    signal, or reordering signals, leaves this signal's noise unchanged.
    """
    return np.random.default_rng([int(seed), zlib.crc32(name.encode("utf-8"))])


def corrupt(signals: Mapping[str, np.ndarray], noise: Mapping[str, Any] | None, seed: int,
            dt: float) -> dict[str, np.ndarray]:
    """Noisy copies of the signals named in ``noise``; the others are returned unchanged.

    Parameters
    ----------
    signals : mapping name → (N,) array
        Clean signals, sampled every ``dt`` seconds.
    noise : mapping name → SignalNoise or mapping
        Noise per signal (see :class:`SignalNoise`); a name not in ``signals`` is a ConfigError.
    seed : int
        Non-negative seed; the same seed gives the same noise bit for bit.
    dt : float
        Sample time in s (used by ``ar1_tau``).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"noise seed must be a non-negative integer, got {seed!r}")
    spec = parse_noise(noise)
    missing = [k for k in spec if k not in signals]
    if missing:
        raise ConfigError(f"noise.{missing[0]}: no such signal (signals: {', '.join(signals)})")
    out = {k: np.array(v, dtype=float) for k, v in signals.items()}
    for name, sn in spec.items():
        y = out[name]
        rng = signal_rng(seed, name)
        # Draw both streams always, in a fixed order, so switching one component on or off
        # does not shift the random numbers of the other.
        white = rng.standard_normal(y.size)
        colour = rng.standard_normal(y.size + 1)
        # The drift streams come after: adding them left every earlier seed's white and AR(1) noise as it was.
        phase = rng.uniform(0.0, 2.0 * math.pi)
        walk = rng.standard_normal(y.size - 1) if y.size > 1 else np.zeros(0)
        y = y + sn.sigma * white
        if sn.ar1_sigma > 0:
            phi = sn.phi(dt)
            innov = sn.ar1_sigma * math.sqrt(1.0 - phi * phi) * colour[1:]
            c_prev = sn.ar1_sigma * colour[0]  # c[-1] from the stationary law, so c is stationary
            y = y + lfilter([1.0], [1.0, -phi], innov, zi=[phi * c_prev])[0]
        if sn.drift_amplitude > 0:
            tk = np.arange(y.size) * dt
            y = y + sn.drift_amplitude * np.sin(2.0 * math.pi * tk / sn.drift_period + phase)
        if sn.walk_sigma > 0:
            y = y + np.r_[0.0, np.cumsum(sn.walk_sigma * math.sqrt(dt) * walk)]
        step = sn.step
        if step is not None:
            y = step * np.round(y / step)
        out[name] = y
    return out


def noise_meta(noise: Mapping[str, Any] | None, seed: int) -> dict:
    """Provenance record of the noise for a dataset's meta: seed and the settings per signal."""
    return {"seed": int(seed), "signals": {k: v.to_dict() for k, v in parse_noise(noise).items()}}


def _nonneg(value: Any, where: str, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or (strict and v == 0):
        raise ConfigError(f"{where}: must be a finite {'positive' if strict else 'non-negative'} number, got {value!r}")
    return v
