"""Output-space score (LM) test of a candidate effect from AD sensitivities ∂y/∂ξ at ξ = 0 (discovery.md §1.5).

For the nominal free-run residual r = (y − ŷ(θ̂₀, ξ = 0))/σ on the training experiments, the
sensitivities J₀ = ∂ŷ/∂(θ, x₀)/σ of the nominal free parameters and fitted initial states, and the
candidate's J_c = ∂ŷ/∂ξ_c/σ, the Gauss–Newton step of the candidate alone after projecting out J₀,

    β = (J_cᵀ P J_c)⁻¹ J_cᵀ P r,   P = I − J₀ J₀⁺,

gives the score statistic LM = ‖P r‖² − ‖P r − P J_c β‖² (χ²_k under "ξ_c = 0" with white residuals;
with β clipped to the physical bounds it is the drop of the residual sum of squares the admissible
part of the candidate can give, to first order). No refit is needed: one forward-sensitivity
simulation per grid point.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import ModelError
from ..estimation import Experiment
from ..integrators import IntegratorOptions, step_inputs, transition
from ..models.base import Model
from .accumulate import accumulate

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Sensitivities:
    """Normalised free-run residual and output sensitivities stacked over experiments (rows = sample, output)."""

    r: np.ndarray = field(repr=False)
    J0: np.ndarray = field(repr=False)  # nominal columns: fitted initial states (per experiment), free parameters
    Jc: np.ndarray = field(repr=False)  # candidate columns
    names_c: tuple[str, ...] = ()


def _sens_functions(model: Model, theta_idx: Sequence[int], h: float, integ: IntegratorOptions,
                    with_x0: bool = True):
    """mapaccum-able step of (x, S) and the output map with its Jacobians, S = ∂x/∂(x₀, θ) (∂x/∂θ only without
    ``with_x0``)."""
    step = transition(model, h, integ)
    if model.is_dae and model.explicit_algebraics() is None:
        raise ModelError(f"score test: {model.name} has implicit algebraic equations (not supported)")
    nth = len(theta_idx)
    nx0 = model.nx if with_x0 else 0
    ns = nx0 + nth
    try:
        x = ca.SX.sym("x", model.nx)
        u = ca.SX.sym("u", step.size1_in(2))  # the step's input: u_k, or [u_k; u_k+1] under a first-order hold
        p = ca.SX.sym("p", model.np)
        xf = step(x, ca.DM.zeros(model.nz), u, p)[0]
    except (RuntimeError, NotImplementedError):  # an MX-only step (rootfinder): use MX graphs
        x, u, p = ca.MX.sym("x", model.nx), ca.MX.sym("u", step.size1_in(2)), ca.MX.sym("p", model.np)
        xf = step(x, ca.DM.zeros(model.nz), u, p)[0]
    S = (ca.SX if isinstance(x, ca.SX) else ca.MX).sym("S", model.nx, ns)
    A = ca.jacobian(xf, x)
    Sf = ca.mtimes(A, S)
    if nth:
        B = ca.jacobian(xf, p)[:, list(theta_idx)]
        Sf = Sf + (ca.horzcat(ca.DM.zeros(model.nx, nx0), B) if nx0 else B)
    G = ca.Function("sens_step", [x, S, u, p], [xf, Sf])
    z = model.explicit_algebraics() if model.is_dae else None
    xs, us, ps = model.x, model.u, model.p
    zexpr = z if z is not None else ca.SX.zeros(model.nz)
    yexpr = model.f_out(xs, zexpr, us, ps)
    Hx = ca.jacobian(yexpr, xs)
    Hp = ca.jacobian(yexpr, ps)[:, list(theta_idx)] if nth else ca.SX.zeros(model.ny, 0)
    Y = ca.Function("y_sens", [xs, us, ps], [yexpr, Hx, Hp])
    return G, Y


def output_sensitivities(model: Model, params: np.ndarray, theta: Sequence[str], candidate: Sequence[str],
                         experiments: Sequence[Experiment], x0s: Sequence[Mapping[str, float]],
                         x0_free: Sequence[Sequence[str]], sigma: Mapping[str, float],
                         integrator: IntegratorOptions | None = None) -> Sensitivities:
    """Free-run residual and sensitivities of ``model`` at ``params`` (candidate parameters at their given value, 0).

    Parameters
    ----------
    theta : names of the nominal free parameters (unpenalised columns).
    candidate : names of the candidate's parameters.
    x0s : per experiment, the fitted initial state (state name -> value; others from the experiment / defaults).
    x0_free : per experiment, the names of the estimated initial states (their columns are nominal too).
    sigma : output -> noise σ (rows are divided by it).
    """
    integrator = integrator or IntegratorOptions()
    names = list(theta) + list(candidate)
    idx = [model.parameters.index(n) for n in names]
    rows_r, blocks0, blocks_c = [], [], []
    n_x0 = [len(f) for f in x0_free]
    total_x0 = sum(n_x0)
    off = 0
    for e, x0, free in zip(experiments, x0s, x0_free):
        integ = e.integrator(integrator)
        G, Yf = _sens_functions(model, idx, e.dt, integ)
        n = e.n
        X0 = np.array([x0.get(s.name, e.x0.get(s.name, s.initial)) for s in model.states], dtype=float)
        S0 = np.hstack([np.eye(model.nx), np.zeros((model.nx, len(idx)))])
        U = np.asarray(e.u, dtype=float).reshape(n, model.nu)
        Xf, Sf = accumulate(G, n - 1, [X0, S0], [step_inputs(U, integ.hold).T, np.asarray(params, dtype=float)])
        X = np.vstack([X0[None, :], np.asarray(Xf).T])
        Sf = np.asarray(Sf).reshape(model.nx, n - 1, S0.shape[1])  # (nx, n-1, ns)
        Sall = np.concatenate([S0[:, None, :], Sf], axis=1)  # (nx, n, ns)
        Ym, Hx, Hp = Yf.map(n)(X.T, U.T, ca.DM(params))
        Ym = np.asarray(Ym)  # (ny, n)
        Hx = np.asarray(Hx).reshape(model.ny, n, model.nx)
        Hp = np.asarray(Hp).reshape(model.ny, n, len(idx))
        dY = np.einsum("ink,kns->ins", Hx, Sall)  # (ny, n, ns)
        dY[:, :, model.nx:] += Hp
        oi = [model.output_names.index(o) for o in e.outputs]
        sig = np.array([sigma[o] for o in e.outputs])
        r = (np.asarray(e.y, dtype=float) - Ym[oi].T) / sig[None, :]  # (n, no)
        D = dY[oi] / sig[:, None, None]  # (no, n, ns)
        D = D.transpose(1, 0, 2).reshape(n * len(oi), -1)  # rows (sample, output)
        rows_r.append(r.reshape(-1))
        fi = [model.state_names.index(s) for s in free]
        Jx = np.zeros((D.shape[0], total_x0))
        Jx[:, off:off + len(fi)] = D[:, fi]
        off += len(fi)
        blocks0.append(np.hstack([Jx, D[:, model.nx:model.nx + len(theta)]]))
        blocks_c.append(D[:, model.nx + len(theta):])
    return Sensitivities(np.concatenate(rows_r), np.vstack(blocks0), np.vstack(blocks_c), tuple(candidate))


def candidate_columns(model: Model, params: np.ndarray, candidate: Sequence[str],
                      experiments: Sequence[Experiment], x0s: Sequence[Mapping[str, float]],
                      sigma: Mapping[str, float], integrator: IntegratorOptions | None = None) -> np.ndarray:
    """Only the candidate columns ∂ŷ/∂ξ_c/σ of :func:`output_sensitivities` (rows (sample, output)).

    At ξ_c = 0 the augmented model follows the nominal trajectory, so the nominal columns J₀ and the residual are
    those of the nominal model, computed once for all candidates; each candidate needs only the sensitivity of
    the states to its own parameters (k columns instead of nx + nθ + k).
    """
    integrator = integrator or IntegratorOptions()
    idx = [model.parameters.index(n) for n in candidate]
    blocks = []
    for e, x0 in zip(experiments, x0s):
        integ = e.integrator(integrator)
        G, Yf = _sens_functions(model, idx, e.dt, integ, with_x0=False)
        n = e.n
        X0 = np.array([x0.get(s.name, e.x0.get(s.name, s.initial)) for s in model.states], dtype=float)
        S0 = np.zeros((model.nx, len(idx)))
        U = np.asarray(e.u, dtype=float).reshape(n, model.nu)
        Xf, Sf = accumulate(G, n - 1, [X0, S0], [step_inputs(U, integ.hold).T, np.asarray(params, dtype=float)])
        X = np.vstack([X0[None, :], np.asarray(Xf).T])
        Sall = np.concatenate([S0[:, None, :], np.asarray(Sf).reshape(model.nx, n - 1, len(idx))], axis=1)
        _, Hx, Hp = Yf.map(n)(X.T, U.T, ca.DM(params))
        Hx = np.asarray(Hx).reshape(model.ny, n, model.nx)
        Hp = np.asarray(Hp).reshape(model.ny, n, len(idx))
        dY = np.einsum("ink,kns->ins", Hx, Sall) + Hp
        oi = [model.output_names.index(o) for o in e.outputs]
        sig = np.array([sigma[o] for o in e.outputs])
        D = (dY[oi] / sig[:, None, None]).transpose(1, 0, 2).reshape(n * len(oi), -1)
        blocks.append(D)
    return np.vstack(blocks)


def projector(A: np.ndarray):
    """v ↦ (I − A A⁺) v with column-normalised A and a rank cut (numerically rank-deficient J₀ is common)."""
    if A.shape[1] == 0:
        return lambda v: v
    norms = np.linalg.norm(A, axis=0)
    keep = norms > 0
    As = A[:, keep] / norms[keep]
    U, s, _ = np.linalg.svd(As, full_matrices=False)
    q = U[:, s > 1e-8 * (s[0] if s.size else 1.0)]
    return lambda v: v - q @ (q.T @ v)


@dataclass(frozen=True)
class ScoreTest:
    """Result of the score test of one candidate (one grid point)."""

    lm: float  # drop of Σ((y−ŷ)/σ)² the admissible Gauss–Newton step gives (χ²_k-like)
    beta: tuple[float, ...]  # Gauss–Newton estimate of the candidate parameters (clipped to bounds)
    admissible: bool  # unclipped step inside the physical bounds (the physical sign)
    column: np.ndarray = field(repr=False, compare=False)  # P·J_c·β: the projected output signature


def bounded_estimate(beta: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                     physical_upper: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """(β clipped to [lower, upper], whether the unclipped β lies inside the physical bounds [lower, physical_upper]).

    The physical sign is a bound, so only the admissible part of a step is scored. ``physical_upper`` (default
    ``upper``) is +inf where the upper bound only limits the scored form (see :func:`score_test`)."""
    top = upper if physical_upper is None else physical_upper
    admissible = bool(np.all((beta >= lower) & (beta <= top)))
    if not np.all((beta >= lower) & (beta <= upper)):
        beta = np.clip(beta, lower, upper)
    return beta, admissible


def score_test(sens: Sensitivities, lower: np.ndarray, upper: np.ndarray, proj=None,
               physical_upper: np.ndarray | None = None) -> ScoreTest:
    """LM statistic of the candidate columns after projecting out the nominal ones; β clipped to [lower, upper].

    ``admissible`` asks whether β lies inside the *physical* bounds: [lower, physical_upper] (default
    ``upper``). An upper bound that only limits the scored form — the interpolation weight of a delay scored on
    [0, τ], which the refit replaces by the delay itself — is not physical: an estimate beyond it says "longer
    than this grid point", not "the wrong sign"."""
    proj = proj or projector(sens.J0)
    r = proj(sens.r)
    Cp = np.column_stack([proj(sens.Jc[:, j]) for j in range(sens.Jc.shape[1])])
    if not np.all(np.isfinite(Cp)) or not np.all(np.isfinite(r)) or np.linalg.norm(Cp) == 0:
        return ScoreTest(0.0, tuple(0.0 for _ in range(sens.Jc.shape[1])), False, np.zeros_like(r))
    beta, admissible = bounded_estimate(np.linalg.lstsq(Cp, r, rcond=None)[0], lower, upper, physical_upper)
    fitted = Cp @ beta
    lm = float(r @ r - np.sum((r - fitted) ** 2))
    return ScoreTest(max(lm, 0.0) if math.isfinite(lm) else 0.0, tuple(float(b) for b in beta), admissible, fitted)
