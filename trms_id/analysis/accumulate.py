"""Recurrences over long records, evaluated in chunks: ``f.mapaccum(N)`` without building an N-step function.

Building ``casadi.Function.mapaccum`` for the N steps of a long record (12 400 samples of EMPS) costs seconds
per call and is repeated for every candidate the discovery loop scores; the same recurrence evaluated by a
``chunk``-step mapaccum called ⌈N/chunk⌉ times gives the same numbers at a fraction of the cost.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

CHUNK = 512  # steps per mapaccum: construction cost grows with it, Python call overhead shrinks


def _dense(v) -> np.ndarray:
    return np.asarray(v.full() if hasattr(v, "full") else v, dtype=float)


def accumulate(f: ca.Function, n: int, init: Sequence[np.ndarray], seq: Sequence[np.ndarray],
               chunk: int = CHUNK) -> list[np.ndarray]:
    """The outputs of ``f.mapaccum(n, accumulated = the first len(init) inputs/outputs)`` applied to ``init, *seq``.

    Parameters
    ----------
    f : casadi.Function
        One step: inputs (accumulated..., per-step...), outputs (accumulated..., others...).
    n : int
        Number of steps.
    init : sequence of arrays
        Initial values of the accumulated inputs.
    seq : sequence of arrays
        Per-step inputs, ``(rows, n·cols)`` horizontally stacked, or one ``(rows, cols)`` block that is the same
        for every step (broadcast, like a parameter vector).

    Returns
    -------
    list of (rows, n·cols) arrays
        Every output of every step, stacked horizontally as ``mapaccum`` stacks them.
    """
    n_acc = len(init)
    widths = [f.size2_in(i) for i in range(f.n_in())]
    state = [np.asarray(v, dtype=float).reshape(f.size1_in(i), widths[i], order="F") for i, v in enumerate(init)]
    outs: list[list[np.ndarray]] = [[] for _ in range(f.n_out())]
    fns: dict[int, ca.Function] = {}
    start = 0
    while start < n:
        k = min(chunk, n - start)
        if k not in fns:
            fns[k] = f.mapaccum(f"{f.name()}_acc{k}", k, list(range(n_acc)), list(range(n_acc)))
        args = list(state)
        for j, s in enumerate(seq):
            s = np.asarray(s, dtype=float)
            w = widths[n_acc + j]
            if s.ndim == 1:
                s = s.reshape(-1, 1)
            args.append(s if s.shape[1] == w else s[:, start * w:(start + k) * w])
        res = fns[k](*args)
        res = res if isinstance(res, (list, tuple)) else [res]
        for i, r in enumerate(res):
            outs[i].append(_dense(r))
        state = [outs[i][-1][:, -widths[i]:] for i in range(n_acc)]
        start += k
    return [np.hstack(o) if o else np.zeros((f.size1_out(i), 0)) for i, o in enumerate(outs)]
