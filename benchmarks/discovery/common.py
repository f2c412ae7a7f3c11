"""Pieces the benchmark suites share: seeded streams, sizing an effect to a strength, the free-parameter set."""

from __future__ import annotations

import json
import math
import os
import zlib
from typing import Callable, Sequence

import numpy as np


def stream(seed: int, *tags: str) -> np.random.Generator:
    """An independent random stream per (seed, purpose), e.g. ``('rig',)`` or ``('noise', kind, record)``.

    Streams are keyed by CRC-32 of the tags, so adding a purpose never shifts the numbers of another: the
    effect cases and the null cases of one seed share the rig, its parameters and its inputs.
    """
    return np.random.default_rng([int(seed)] + [zlib.crc32(t.encode()) for t in tags])


def size_to_strength(strength_of: Callable[[float], float], theta0: float, target: float, *,
                     upper: float | None = None, rel_tol: float = 0.02, max_iter: int = 30) -> tuple[float, float]:
    """θ > 0 with ``strength_of(θ)`` within ``rel_tol`` of ``target`` for a strength that grows with θ.

    Secant steps on (log θ, log s) while the target is not bracketed (θ capped at ``upper``), then
    interpolation inside the bracket (falling back to bisection in log θ). Returns ``(θ, strength)`` of the
    closest point found (the record keeps the realised strength, so a miss is visible, never hidden).
    """
    lo: tuple[float, float] | None = None
    hi: tuple[float, float] | None = None
    best = (theta0, math.inf, 0.0)
    th = theta0
    for _ in range(max_iter):
        s = float(strength_of(th))
        err = abs(s / target - 1.0) if s > 0 else math.inf
        if err < best[1]:
            best = (th, err, s)
        if err < rel_tol:
            break
        if s < target:
            lo = (th, s) if lo is None or th > lo[0] else lo
        else:
            hi = (th, s) if hi is None or th < hi[0] else hi
        if lo is not None and hi is not None:
            la, lb = math.log(lo[0]), math.log(hi[0])
            if lo[1] > 0 and hi[1] > lo[1]:
                f = (math.log(target) - math.log(lo[1])) / (math.log(hi[1]) - math.log(lo[1]))
                f = min(max(f, 0.1), 0.9)  # stay inside the bracket
            else:
                f = 0.5
            th = math.exp(la + f * (lb - la))
        elif lo is not None:
            th = th * (target / s if s > 0 else 10.0)
            if upper is not None:
                th = min(th, 0.5 * (lo[0] + upper) if th >= upper else th)
        else:
            th = th * (target / s)
    return float(best[0]), float(best[2])


def fix_all_but(parameters, free: Sequence[str]):
    """The parameter set with every parameter not named in ``free`` fixed (``vary=False``)."""
    P = parameters
    for p in P:
        if p.vary and p.name not in free:
            P = P.updated(p.name, vary=False)
    return P


def discovery_options_class():
    """``DiscoveryOptions`` of the installed loop (``trms_id.discovery``; main before issue 13 had it in
    ``trms_id.analysis.discovery`` — the baseline row runs this harness on that code)."""
    try:
        from trms_id.discovery import DiscoveryOptions
    except ImportError:
        from trms_id.analysis.discovery import DiscoveryOptions
    return DiscoveryOptions


#: Environment variable carrying ``run.py --set`` option overrides (JSON) to the worker processes.
OVERRIDES_ENV = "TRMS_ID_BENCH_SET"


def option_overrides() -> dict:
    """Discovery options a sensitivity run sets (``run.py --set KEY=VALUE``); empty for the committed suites."""
    raw = os.environ.get(OVERRIDES_ENV, "")
    return dict(json.loads(raw)) if raw else {}


def loop_options(**values):
    """The loop's options with ``values`` and any ``--set`` overrides, and one refit worker (the harness runs
    one case per core)."""
    cls = discovery_options_class()
    values = {**values, **option_overrides()}
    if "workers" in cls.__dataclass_fields__:
        values.setdefault("workers", 1)
    return cls(**values)
