"""Non-uniform time to a uniform grid: zero-order hold for inputs, interpolation for outputs, gaps found.

Logged recordings carry host time stamps with jitter (a 10 ms loop stamped at 7–14 ms) and the odd gap (a
dropped serial packet). The estimator needs a uniform grid, and the two kinds of signal need different
treatment: an input is what the rig *applied*, held until the next command, so its value at a grid point is
the last sample at or before it (zero-order hold); an output is a sampled continuous quantity, so it is
interpolated linearly between the neighbouring samples. A gap (a step longer than ``max_gap``) is not
bridged: the record is refused, or split into segments that are regularised separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from ..errors import DataError

GAP_POLICIES = ("refuse", "split")

DEFAULT_GAP_FACTOR = 3.0
"""Default ``max_gap``: this many times the larger of the grid step and the median recorded step."""

UNIFORM_RTOL = 1e-6
"""A record whose steps agree with their median to this relative tolerance counts as uniform."""


@dataclass(frozen=True)
class ResampleSpec:
    """How to bring a record onto a uniform grid.

    Parameters
    ----------
    dt : float
        Grid step in s.
    max_gap : float, optional
        A recorded step longer than this (s) is a gap; default ``DEFAULT_GAP_FACTOR`` times the larger of
        ``dt`` and the median recorded step.
    gaps : {"refuse", "split"}
        What a gap does: a DataError naming it, or one segment per gap-free stretch.
    """

    dt: float
    max_gap: float | None = None
    gaps: str = "refuse"

    def __post_init__(self) -> None:
        if isinstance(self.dt, bool) or not isinstance(self.dt, (int, float)) or not (math.isfinite(self.dt)
                                                                                  and self.dt > 0):
            raise DataError(f"resample: dt must be a positive number of seconds, got {self.dt!r}")
        if self.max_gap is not None and not (math.isfinite(self.max_gap) and self.max_gap > 0):
            raise DataError(f"resample: max_gap must be a positive number of seconds, got {self.max_gap!r}")
        if self.gaps not in GAP_POLICIES:
            raise DataError(f"resample: gaps must be one of {', '.join(GAP_POLICIES)}, got {self.gaps!r}")

    def to_dict(self) -> dict:
        return {"dt": self.dt, **({"max_gap": self.max_gap} if self.max_gap is not None else {}),
                "gaps": self.gaps}


@dataclass(frozen=True)
class TimeBaseReport:
    """What the recorded time base looked like and what was done to it (all times in s)."""

    samples: int
    median_step: float
    min_step: float
    max_step: float
    uniform: bool
    repeated_stamps: int
    max_gap: float
    gaps: tuple[tuple[float, float], ...] = ()
    segments: tuple[tuple[float, float, int], ...] = ()
    methods: Mapping[str, str] = field(default_factory=dict)
    dt: float | None = None

    def to_dict(self) -> dict:
        return {"samples": self.samples, "median_step": self.median_step, "min_step": self.min_step,
                "max_step": self.max_step, "uniform": self.uniform, "repeated_stamps": self.repeated_stamps,
                "max_gap": self.max_gap, "gaps": [list(g) for g in self.gaps],
                "segments": [list(s) for s in self.segments], "methods": dict(self.methods), "dt": self.dt}

    def summary(self) -> str:
        jitter = "uniform" if self.uniform else (f"steps {self.min_step * 1e3:.4g}–{self.max_step * 1e3:.4g} ms "
                                                 f"(median {self.median_step * 1e3:.4g} ms)")
        text = f"{self.samples} samples, {jitter}"
        if self.repeated_stamps:
            text += f", {self.repeated_stamps} repeated time stamp(s) (earlier sample dropped)"
        if self.gaps:
            text += f", {len(self.gaps)} gap(s) > {self.max_gap:g} s: " + ", ".join(
                f"{a:.6g}–{b:.6g} s" for a, b in self.gaps[:5]) + (" …" if len(self.gaps) > 5 else "")
        if self.dt is not None:
            text += f"; grid {self.dt:g} s, {len(self.segments)} segment(s)"
        return text


def time_steps(t: np.ndarray, where: str) -> np.ndarray:
    """Steps of a recorded time vector; NaN or decreasing time is a DataError naming the sample."""
    t = np.asarray(t, dtype=float)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise DataError(f"{where}: column 't', sample {int(bad[0]) + 1}: time {float(t[bad[0]])!r} is not finite")
    if t.size < 2:
        raise DataError(f"{where}: has {t.size} sample(s); a record needs at least 2")
    d = np.diff(t)
    back = np.flatnonzero(d < 0)
    if back.size:
        k = int(back[0]) + 1
        raise DataError(f"{where}: column 't', sample {k + 1}: time {t[k]!r} s goes backwards (previous sample "
                        f"{t[k - 1]!r} s)")
    return d


def is_uniform(t: np.ndarray, rtol: float = UNIFORM_RTOL) -> bool:
    """True when every step is positive and equals the median step to ``rtol``."""
    d = np.diff(np.asarray(t, dtype=float))
    if d.size == 0 or not np.all(d > 0):
        return False
    h = float(np.median(d))
    return bool(np.all(np.abs(d - h) <= rtol * h))


def regularize(t: np.ndarray, signals: Mapping[str, np.ndarray], spec: ResampleSpec, *,
               hold: Iterable[str] = (), where: str = "record") -> tuple[list[tuple[np.ndarray, dict]],
                                                                        TimeBaseReport]:
    """Bring a record onto the uniform grid ``t0 + k·dt`` of each gap-free segment.

    Parameters
    ----------
    t : (N,) array
        Recorded times in s, non-decreasing (a repeated stamp keeps its last sample).
    signals : mapping name → (N,) array
    spec : ResampleSpec
    hold : iterable of str
        Signals resampled by zero-order hold (the inputs); every other one is interpolated linearly.
    where : str
        Names the record in messages.

    Returns
    -------
    segments : list of (t_grid, signals)
        One entry per gap-free stretch (a single one without gaps); stretches shorter than two grid
        steps are dropped (and reported).
    report : TimeBaseReport

    Notes
    -----
    A uniform record whose step divides ``dt`` is decimated (every k-th sample, exactly as recorded), which
    is what both hold and interpolation give on that grid, without rounding.
    """
    t = np.asarray(t, dtype=float)
    d = time_steps(t, where)
    hold = set(hold)
    signals = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
    repeated = int(np.sum(d == 0))
    if repeated:
        # the later sample of a repeated stamp is the newer reading of the same instant
        keep = np.append(d > 0, True)
        t, signals = t[keep], {k: v[keep] for k, v in signals.items()}
        d = np.diff(t)
        if t.size < 2:
            raise DataError(f"{where}: fewer than 2 distinct time stamps")
    median = float(np.median(d))
    max_gap = spec.max_gap if spec.max_gap is not None else DEFAULT_GAP_FACTOR * max(spec.dt, median)
    uniform = bool(np.all(np.abs(d - median) <= UNIFORM_RTOL * median))
    gap_idx = np.flatnonzero(d > max_gap)
    gaps = tuple((float(t[i]), float(t[i + 1])) for i in gap_idx)
    if gaps and spec.gaps == "refuse":
        i = int(gap_idx[0])
        raise DataError(f"{where}: time gap of {d[i]:.6g} s between t = {t[i]:.9g} s and t = {t[i + 1]:.9g} s "
                        f"(sample {i + 2}), more than max_gap = {max_gap:.6g} s ({gap_idx.size} gap(s) in all); "
                        "split the record at its gaps (gaps: split) or raise max_gap")
    bounds = np.concatenate([[0], gap_idx + 1, [t.size]])
    segments: list[tuple[np.ndarray, dict]] = []
    seg_info: list[tuple[float, float, int]] = []
    methods: dict[str, str] = {}
    ratio = spec.dt / median
    k = round(ratio)
    decimate = uniform and k >= 1 and abs(ratio - k) < 1e-6
    if (uniform and ratio < 1 - 1e-9) or ratio < 0.5:
        # a finer grid invents samples; a jittered record's nominal step may sit a little below its median step
        raise DataError(f"{where}: resample step {spec.dt:g} s is finer than the recorded step {median:g} s")
    for a, b in zip(bounds[:-1], bounds[1:]):
        ts = t[a:b]
        if ts.size < 2 or ts[-1] - ts[0] < spec.dt * (1 - 1e-9):
            continue
        if decimate:
            idx = np.arange(0, ts.size, k)
            grid = ts[idx]
            out = {n: v[a:b][idx] for n, v in signals.items()}
            methods = {n: "decimate" if k > 1 else "as recorded" for n in signals}
        else:
            n_grid = int(math.floor((ts[-1] - ts[0]) / spec.dt * (1 + 1e-12) + 1e-9)) + 1
            grid = ts[0] + spec.dt * np.arange(n_grid)
            # a grid point within rounding of a sample takes that sample, not the one before
            j = np.searchsorted(ts, grid + 1e-9 * spec.dt, side="right") - 1
            out = {}
            for n, v in signals.items():
                vs = v[a:b]
                if n in hold:
                    out[n] = vs[j]
                    methods[n] = "zero-order hold"
                else:
                    out[n] = np.interp(grid, ts, vs)
                    methods[n] = "linear interpolation"
        segments.append((grid, out))
        seg_info.append((float(grid[0]), float(grid[-1]), int(grid.size)))
    if not segments:
        raise DataError(f"{where}: no stretch between gaps is longer than one grid step {spec.dt:g} s")
    report = TimeBaseReport(samples=int(t.size + repeated), median_step=median, min_step=float(d.min()),
                            max_step=float(d.max()), uniform=uniform, repeated_stamps=repeated,
                            max_gap=float(max_gap), gaps=gaps, segments=tuple(seg_info), methods=methods,
                            dt=float(spec.dt))
    return segments, report


def describe_time(t: np.ndarray, where: str, max_gap: float | None = None) -> TimeBaseReport:
    """The time-base findings of a record without changing it (for the import summary)."""
    t = np.asarray(t, dtype=float)
    d = time_steps(t, where)
    pos = d[d > 0]
    median = float(np.median(pos)) if pos.size else 0.0
    gap = max_gap if max_gap is not None else DEFAULT_GAP_FACTOR * median
    gi = np.flatnonzero(d > gap)
    return TimeBaseReport(samples=int(t.size), median_step=median, min_step=float(d.min()), max_step=float(d.max()),
                          uniform=is_uniform(t), repeated_stamps=int(np.sum(d == 0)), max_gap=float(gap),
                          gaps=tuple((float(t[i]), float(t[i + 1])) for i in gi))
