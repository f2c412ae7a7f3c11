"""Per-sample scores ``s_t = J_tᵀ r_t`` of the free-run least-squares problem, for sandwich and HAC covariances.

The Gauss–Newton matrix only needs ``JᵀJ``, which the interval functions condense inside each
shooting interval; a robust covariance needs the *sequence* of scores, one per sample (summed over
the outputs measured at that sample, which share the sample's disturbance). They are computed by a
forward-sensitivity sweep of the free run: one sample of the model (the estimator's own
one-sample residual function, so weights, scaling and integrator are identical) is differentiated
once, and ``mapaccum`` chains ``S_{t+1} = A_x S_t + A_θ P`` over the record, where ``S_t`` is the
sensitivity of the scaled state to the single-shooting variables ``w = [θ/typical; free x0/x_scale]``.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..integrators import sample_step_inputs
from .shooting import SingleShootingNLP

#: Samples per evaluation of the score sweep (see :func:`sample_scores`).
CHUNK = 128


def _sweep(fns, n_free_x0: int, free_index: np.ndarray) -> ca.Function:
    """One-sample step ``(acc = [xs; vec S], th, u, y, c) -> (acc_next, score)`` of an experiment type
    (``c``: the interval functions' runtime constants, :attr:`IntervalFunctions.constants`)."""
    f1 = fns.residuals(1)
    sym = fns.sym
    nx, nth = fns.nx, fns.nth
    nw = nth + n_free_x0
    nu = fns.nu_step  # the step's input size (2·nu under a first-order hold)
    acc = sym.sym("acc", nx + nx * nw)
    th = sym.sym("th", nth)
    u = sym.sym("u", nu, 1)
    y = sym.sym("y", fns.ny, 1)
    c = sym.sym("c", fns.nc, 1)
    S = ca.reshape(acc[nx:], nx, nw)
    if sym is ca.MX:
        # an MX graph (the CVODES interval functions) cannot be differentiated with respect to the slice
        # acc[:nx] ("Xfunction input arguments must be purely symbolic"; every HAC analysis failed under
        # CVODES): the Jacobians are taken in an inner function of plain symbols, evaluated at the slice
        x_s = sym.sym("x", nx)
        xf_s, e_s = f1(x_s, th, u, y, c)
        v = ca.vertcat(x_s, th)
        lin = ca.Function("score_lin", [x_s, th, u, y, c], [xf_s, e_s, ca.jacobian(xf_s, v), ca.jacobian(e_s, v)])
        xf, e, A, E = lin(acc[:nx], th, u, y, c)
    else:
        xs = acc[:nx]
        xf, e = f1(xs, th, u, y, c)
        v = ca.vertcat(xs, th)
        A = ca.jacobian(xf, v)
        E = ca.jacobian(e, v)
    P = ca.horzcat(ca.DM.eye(nth), ca.DM.zeros(nth, n_free_x0)) if nth else ca.DM.zeros(0, nw)
    S_next = ca.mtimes(A[:, :nx], S) + (ca.mtimes(A[:, nx:], P) if nth else 0)
    Je = ca.mtimes(E[:, :nx], S) + (ca.mtimes(E[:, nx:], P) if nth else 0)
    score = ca.mtimes(Je.T, e)
    return ca.Function("score_step", [acc, th, u, y, c], [ca.vertcat(xf, ca.vec(S_next)), score])


def sample_scores(nlp: SingleShootingNLP, w: np.ndarray) -> list[np.ndarray]:
    """Per experiment, the (N_e, n) per-sample scores in the variable order of ``nlp`` (zero columns elsewhere).

    Parameters
    ----------
    nlp : SingleShootingNLP
        The estimator's single-shooting problem (the one its covariance analysis uses).
    w : (n,) array
        Scaled single-shooting variables at the estimate.
    """
    w = np.asarray(w, dtype=float)
    th = w[:nlp.nth]
    out = []
    cache: dict = {}
    for e, g in enumerate(nlp.grids):
        fns = g.fns
        free = nlp.free_index[e]
        key = (id(fns), free.size)
        if key not in cache:
            # compiled with the interval functions (``compile``): the sweep is one sequential pass over
            # every sample, most of the covariance analysis of a long record
            cache[key] = fns.compiled(_sweep(fns, free.size, free))
        step = cache[key]
        nx, nw = fns.nx, nlp.nth + free.size
        S0 = np.zeros((nx, nw))
        S0[free, nlp.nth + np.arange(free.size)] = 1.0
        acc = ca.DM(np.concatenate([nlp.x0(w, e), S0.ravel(order="F")]))
        N = g.N
        # mapaccum over the whole record costs superlinear build time in N (1 s for 1000 samples of a
        # 2-DOF model); a fixed chunk built once and called N/CHUNK times costs milliseconds. The last
        # chunk is padded with zeros: the sweep is causal, so padding does not change earlier scores.
        key_run = (key, "run")
        if key_run not in cache:
            cache[key_run] = step.mapaccum("score_sweep", CHUNK)
        run = cache[key_run]
        n_pad = -N % CHUNK
        Us = sample_step_inputs(g.exp.u, fns.hold)  # the step's inputs (u_k, or [u_k; u_k+1] under foh)
        U = np.ascontiguousarray(Us.T) if Us.shape[1] else np.zeros((0, N))
        U = np.pad(U, ((0, 0), (0, n_pad)))
        Y = np.pad(np.ascontiguousarray(g.exp.y.T), ((0, 0), (0, n_pad)))
        TH = ca.repmat(ca.DM(th), 1, CHUNK)
        C = ca.repmat(ca.DM(fns.constants), 1, CHUNK)
        parts = []
        for k in range(0, N + n_pad, CHUNK):
            accs, sc = run(acc, TH, U[:, k:k + CHUNK], Y[:, k:k + CHUNK], C)
            acc = accs[:, -1]
            parts.append(np.asarray(sc, dtype=float))
        sc = np.hstack(parts)[:, :N].T  # (N, nw)
        full = np.zeros((N, nlp.n))
        full[:, :nlp.nth] = sc[:, :nlp.nth]
        o = nlp.offsets[e]
        full[:, o:o + free.size] = sc[:, nlp.nth:]
        out.append(full)
    return out


def check_scores(nlp: SingleShootingNLP, w: np.ndarray, scores: Sequence[np.ndarray]) -> float:
    """Relative difference between ``Σ_t s_t`` and the single-shooting gradient ``Jᵀr`` (a self-check)."""
    _, grad, _ = nlp.fisher(w)
    total = sum(np.sum(s, axis=0) for s in scores)
    return float(np.linalg.norm(total - grad) / max(np.linalg.norm(grad), 1e-300))
