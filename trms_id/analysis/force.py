"""Residual-force extraction: a piecewise-constant disturbance on the measured equations (discovery.md §1.3, §5).

For fixed parameters p̂ and each training experiment, the disturbance w_j (constant over shooting interval j
of M samples) is added to one equation per measured output: the acceleration equation of its rate state when
the output is a position with a rate state (dx_i/dt = c·x_d), else the output state's own (first-order)
balance equation — never to hidden states. The problem

    min_{x₀, w}  ‖(y − ŷ(x₀, w))/σ‖² + λ·M·‖w / w_s‖²        (single shooting from x₀, explicit RK4)

is solved by two Gauss–Newton steps on its linearisation about (x̂₀, ŵ) — the disturbed model is nearly linear
in w — with the free initial states x₀ unpenalised (projected out) and w_s the RMS nominal rate of each
disturbed equation. λ follows the discrepancy principle: bisection on log λ over [1e-8, 1e6] for the mean
normalised output residual χ²/sample = 1 (the noise level), from one eigen-decomposition of the projected
Jacobian's Gram matrix.

``success`` is computed: every value finite, the last Gauss–Newton step small, and χ²/sample within a factor
``CHI2_TOL`` of the noise level. A disturbance that cannot bring the outputs near the noise level (χ² ≫ 1,
e.g. states far off) is not the missing force, and is reported as a failure with its reason. Non-finite
Jacobians (a diverging simulation) raise :class:`ForceError` instead of reaching the SVD.
ŵ is the missing generalised force (rate units per second) along the trajectory and x̂ the smoothed states.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from ..errors import EstimationError
from ..estimation import Experiment
from ..integrators import IntegratorOptions
from ..models.base import Model

log = logging.getLogger(__name__)

LAMBDAS = (1e6, 1e-8)  # search range of the relative penalty weight λ (bisection inside)
CHI2_TOL = 2.0  # χ²/sample above CHI2_TOL·1 (the noise level): the disturbance does not explain the outputs
STEP_TOL = 0.1  # relative size of the last Gauss–Newton step of w above which the linearisation is not trusted


class ForceError(EstimationError):
    """The residual force cannot be computed (non-finite sensitivities, no disturbable equation)."""


def mechanical_dofs(model: Model, outputs: Sequence[str]) -> list[tuple[str, int, int]]:
    """(output, angle state index, rate state index) for every measured output that is a state with a rate state."""
    dofs = []
    for o in outputs:
        yo = model.y[model.output_names.index(o)]
        for i in range(model.nx):
            if ca.is_equal(yo, model.x[i]):
                for d in range(model.nx):
                    if d != i and _is_rate_of(model, i, d):
                        dofs.append((o, i, d))
    return dofs


def measured_state(model: Model, output: str) -> int | None:
    """Index of the state an output measures (y = a·x_i + b, a ≠ 0 constant, no input dependence), else None."""
    yo = model.y[model.output_names.index(output)]
    for i in range(model.nx):
        if ca.is_equal(yo, model.x[i]):
            return i
    if not isinstance(yo, ca.SX) or (model.nu and ca.depends_on(yo, model.u)) or \
            (model.nz and ca.depends_on(yo, model.z)):
        return None
    J = ca.jacobian(yo, model.x)
    if not J.is_constant():
        return None
    Jv = np.asarray(ca.DM(J)).ravel()
    nz = np.flatnonzero(Jv)
    return int(nz[0]) if nz.size == 1 else None


def force_equations(model: Model, outputs: Sequence[str]) -> list[tuple[str, int, int]]:
    """(output, measured state i, disturbed equation d) for every measured output that is a state.

    A position with a rate state (dx_i/dt = c·x_d) is disturbed in the rate's (acceleration) equation, d ≠ i;
    any other measured state — a first-order storage (a tank level, a temperature, a motor speed) — in its own
    balance equation, d = i. Outputs that are no single state get no disturbance.
    """
    out = []
    for o in outputs:
        i = measured_state(model, o)
        if i is None:
            continue
        rates = [d for d in range(model.nx) if d != i and _is_rate_of(model, i, d)]
        for d in rates or [i]:
            if all(d != e for _, _, e in out):
                out.append((o, i, d))
    return out


def _role_force_equations(model: Model, outputs: Sequence[str]) -> list[tuple[str, int, int]]:
    """(output, measured state, disturbed equation) from the model's roles (:func:`trms_id.models.roles.roles`:
    declared roles first, derived ones otherwise), restricted to the measured ``outputs``; the equations
    derived here (:func:`force_equations`) where the roles cannot be derived."""
    from ..errors import ModelError
    from ..models.roles import roles

    try:
        eqs = roles(model).force_equations
    except (ModelError, RuntimeError, NotImplementedError) as exc:
        log.info("roles of %s: %s; force equations derived from the outputs", model.name, exc)
        return force_equations(model, outputs)
    names = model.state_names
    out = [(f.output, names.index(f.measured_state), f.index) for f in eqs if f.output in outputs]
    return out


def _is_rate_of(model: Model, i: int, d: int) -> bool:
    """dx_i/dt = c·x_d with a constant c ≠ 0 (c = 1, or the time scale T of a time-scaled model)."""
    if ca.is_equal(model.ode[i], model.x[d]):
        return True
    expr = model.ode[i]
    if not isinstance(expr, ca.SX):
        return False
    J = ca.jacobian(expr, model.x)
    if not J.is_constant():
        return False
    Jv = np.asarray(ca.DM(J)).ravel()
    others = np.delete(Jv, d)
    if Jv[d] == 0 or np.any(others != 0):
        return False
    rest = ca.simplify(expr - Jv[d] * model.x[d])
    return bool(rest.is_zero()) and not ca.depends_on(expr, ca.vertcat(model.u, model.p))


def explicit_rhs(model: Model) -> tuple[ca.SX, ca.SX]:
    """(xdot, y) as SX of (x, u, p) with algebraic variables eliminated."""
    if model.is_dae:
        return model.reduced_ode()
    return model.ode, model.y


@dataclass(frozen=True, eq=False)
class ForceFit:
    """The residual force of one experiment.

    Attributes
    ----------
    name : str
    t : (N',) array
        Sample times covered (whole intervals), s.
    x : (N', nx) array
        Smoothed states x̂.
    u : (N', nu) array
    y_fit : (N', ny) array
        Outputs of the disturbed model.
    w : (n_int, ndof) array
        Interval-constant disturbance (acceleration units of each rate state, e.g. rad/s²).
    interval : int
        Samples per interval M.
    """

    name: str
    t: np.ndarray = field(repr=False)
    x: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    y_fit: np.ndarray = field(repr=False)
    w: np.ndarray = field(repr=False)
    interval: int


@dataclass(frozen=True, eq=False)
class ForceResult:
    """Residual force over all training experiments and how it was obtained."""

    fits: tuple[ForceFit, ...]
    dofs: tuple[tuple[str, int, int], ...]
    lam: float
    chi2_per_sample: float
    w_scale: np.ndarray
    solves: int
    success: bool
    wall_time: float
    lam_path: tuple[tuple[float, float], ...] = ()
    failure: str = ""  # why ``success`` is False ("" when it is True)
    last_step: float = 0.0  # relative size of the last Gauss–Newton step of w

    def to_dict(self) -> dict:
        return {"lambda": self.lam, "chi2_per_sample": self.chi2_per_sample, "solves": self.solves,
                "success": self.success, "failure": self.failure, "last_step": self.last_step,
                "wall_time": self.wall_time,
                "dofs": [{"output": o, "angle_state": i, "rate_state": d} for o, i, d in self.dofs],
                "w_scale": [float(v) for v in self.w_scale],
                "lambda_path": [{"lambda": a, "chi2_per_sample": b} for a, b in self.lam_path],
                "w_rms": [float(np.sqrt(np.mean(np.concatenate([f.w[:, j] for f in self.fits]) ** 2)))
                          for j in range(len(self.dofs))]}


def _step(model: Model, xdot: ca.SX, h: float, substeps: int, dof_rates: Sequence[int]) -> ca.Function:
    w = ca.SX.sym("w", len(dof_rates))
    e = np.zeros((model.nx, len(dof_rates)))
    for j, d in enumerate(dof_rates):
        e[d, j] = 1.0
    f = ca.Function("f_w", [model.x, model.u, model.p, w], [xdot + ca.mtimes(ca.DM(e), w)])
    x0 = ca.SX.sym("x0", model.nx)
    u = ca.SX.sym("u", model.nu)
    p = ca.SX.sym("p", model.np)
    dt = h / substeps
    x = x0
    for _ in range(substeps):
        k1 = f(x, u, p, w)
        k2 = f(x + dt / 2 * k1, u, p, w)
        k3 = f(x + dt / 2 * k2, u, p, w)
        k4 = f(x + dt * k3, u, p, w)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("step_w", [x0, u, p, w], [x])


def extract_force(model: Model, params: np.ndarray, experiments: Sequence[Experiment],
                  x0s: Sequence[np.ndarray], sigma: Mapping[str, float], *, interval: int = 10,
                  integrator: IntegratorOptions | None = None, lambdas: Sequence[float] = LAMBDAS,
                  max_iter: int = 300) -> ForceResult:
    """Residual force ŵ and smoothed states x̂ on ``experiments`` with parameters fixed at ``params``.

    Parameters
    ----------
    model : Model
    params : (np,) array
        Parameter values (the nominal fit p̂₀).
    experiments : sequence of Experiment
        Training experiments (their measured outputs define the mechanical DOFs).
    x0s : sequence of (nx,) arrays
        Initial states of the nominal fit (initial guess of the first node).
    sigma : mapping output -> float
        Noise σ per measured output (output unit); the discrepancy principle targets it.
    interval : int
        Samples per piece of ŵ (the estimator's shooting interval).
    integrator : IntegratorOptions
        Only ``substeps`` of RK4 is used (the disturbed model is integrated with explicit RK4).
    lambdas : sequence of float
        (largest, smallest) relative penalty weight: the bracket of the bisection on log λ.

    Raises
    ------
    ForceError
        When no measured output is a state, or the sensitivities are not finite (a diverging simulation).
    """
    t_start = time.perf_counter()
    integrator = integrator or IntegratorOptions()
    outputs = experiments[0].outputs
    dofs = _role_force_equations(model, outputs)
    if not dofs:
        raise ForceError(f"residual force: no measured output of {model.name} is a state "
                         f"(outputs {', '.join(outputs)})")
    xdot, yexpr = explicit_rhs(model)
    rates = [d for _, _, d in dofs]
    out_idx = [model.output_names.index(o) for o in outputs]
    fy = ca.Function("y", [model.x, model.u, model.p], [yexpr[out_idx]])
    inv_sig = np.array([1.0 / sigma[o] for o in outputs])
    # Scales: states by the RMS of the nominal trajectory, w by the RMS nominal acceleration of each DOF, so
    # that the NLP sees O(1) numbers whatever the units (rad/s² on the TRMS, 1e8 rad/s² on a MEMS gyro).
    from ..simulation import simulate

    # the nominal trajectory with each record's input hold; the force solve below holds inputs over a sample
    # (a first-order-hold record's difference is then part of the extracted force)
    sims = [simulate(model, e.t, e.u, params, x0, e.integrator(integrator)).x for e, x0 in zip(experiments, x0s)]
    allx = np.vstack(sims)
    if not np.all(np.isfinite(allx)):
        raise ForceError("residual force: the nominal simulation of the training data is not finite")
    x_scale = np.sqrt(np.mean(allx ** 2, axis=0))
    x_scale = np.where(np.isfinite(x_scale) & (x_scale > 1e-12), x_scale, 1.0)
    fx = ca.Function("fx", [model.x, model.u, model.p], [xdot])
    acc = []
    for e, X in zip(experiments, sims):
        F = np.asarray(fx.map(e.n)(X.T, e.u.T, ca.DM(params)))
        acc.append(F[rates].T)
    acc = np.vstack(acc)
    w_scale = np.sqrt(np.mean(acc ** 2, axis=0))
    w_scale = np.where(np.isfinite(w_scale) & (w_scale > 0), w_scale, 1.0)

    M = int(interval)
    p_dm = ca.DM(params)
    fits = []
    path: list[tuple[float, float]] = []
    chis, lams, steps = [], [], []
    for e, x0 in zip(experiments, x0s):
        n_int = (e.n - 1) // M
        if n_int < 1:
            raise ForceError(f"residual force: experiment {e.name!r} is shorter than one interval ({M} samples)")
        step = _step(model, xdot, e.dt, integrator.substeps, rates)
        nn = n_int * M
        sim = _interval_sim(model, step, fy, M, len(rates), n_int)
        Ublk = np.hstack([e.u[j * M:(j + 1) * M].T.reshape(-1, 1, order="F") for j in range(n_int)]) \
            if model.nu else np.zeros((0, n_int))
        free = [model.state_names.index(s) for s in e.free_states(model)]
        yref = e.y[:nn] * inv_sig  # (nn, ny) normalised
        W = np.zeros((len(rates), n_int))
        xi = np.asarray(x0, dtype=float).copy()
        lam_v, chi_v = math.nan, math.nan
        step_rel = math.inf
        for _ in range(2):  # Gauss–Newton on the Tikhonov problem; the disturbed model is nearly linear in w
            Y, _, J_w, J_x = (np.asarray(v) for v in sim(xi, W, Ublk, p_dm))
            r = (yref - Y.T * inv_sig).ravel()  # residual of the current iterate, sample-major
            Jw = (J_w.reshape(nn, len(outputs), -1) * inv_sig[None, :, None]).reshape(nn * len(outputs), -1)
            Jw = Jw * np.tile(w_scale, n_int)[None, :]
            Jx = (J_x.reshape(nn, len(outputs), -1) * inv_sig[None, :, None]).reshape(nn * len(outputs), -1)
            Jx = Jx[:, free] * x_scale[free][None, :]
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(Jw)) and np.all(np.isfinite(Jx))):
                raise ForceError(f"residual force: non-finite outputs or sensitivities on {e.name!r} (the "
                                 "disturbed simulation diverges at the nominal parameters)")
            wv = (W.T.ravel() / np.tile(w_scale, n_int))
            lam_v, dw, dx, chi_v, lp = _tikhonov(Jw, Jx, r + Jw @ wv, M, lambdas)
            path.extend(lp)
            step_rel = float(np.linalg.norm(dw - wv) / max(np.linalg.norm(dw), 1e-300))
            W = (dw * np.tile(w_scale, n_int)).reshape(n_int, len(rates)).T
            xi = xi.copy()
            xi[free] = xi[free] + dx * x_scale[free]
        Y, X, _, _ = (np.asarray(v) for v in sim(xi, W, Ublk, p_dm))
        chi_v = float(np.mean(((e.y[:nn] - Y.T) * inv_sig) ** 2))
        chis.append(chi_v)
        lams.append(lam_v)
        steps.append(step_rel)
        fits.append(ForceFit(e.name, e.t[:nn], X.T, e.u[:nn], Y.T, W.T.copy(), M))
    chi = float(np.mean(chis))
    last = float(max(steps))
    finite = all(np.all(np.isfinite(f.w)) and np.all(np.isfinite(f.x)) for f in fits) and math.isfinite(chi)
    failure = ""
    if not finite:
        failure = "non-finite residual force or smoothed states"
    elif chi > CHI2_TOL:
        failure = (f"χ²/sample = {chi:.3g} after the disturbance fit (target 1, the noise level; tolerance "
                   f"{CHI2_TOL:g}): the residual force does not reproduce the outputs (initial states or model far "
                   "off), so it is not used to rank candidates")
    elif last > STEP_TOL:
        failure = (f"the last Gauss–Newton step changed w by {100 * last:.0f} % (tolerance {100 * STEP_TOL:.0f} %): "
                   "the linearised disturbance fit has not converged")
    return ForceResult(tuple(fits), tuple(dofs), float(np.median(lams)), chi, w_scale, len(path), not failure,
                       time.perf_counter() - t_start, tuple(path), failure, last)


def _interval_sim(model: Model, step: ca.Function, fy: ca.Function, M: int, nw: int, n_int: int):
    """sim(x0, W, Ublk, p) -> (Y (ny, n_int·M), X (nx, n_int·M), dY/dW, dY/dx0).

    One interval of M samples is an SX function that also returns its own Jacobians (∂Y/∂x_j, ∂Y/∂w_j and
    the transition ∂x_{j+1}/∂x_j, ∂x_{j+1}/∂w_j), accumulated over the intervals by ``mapaccum``; the
    block-lower-triangular Jacobians of the whole record are then chained in NumPy. (A symbolic Jacobian
    of the mapaccum of the whole record is the same matrix but costs seconds of graph construction.)
    """
    xs = ca.SX.sym("x", model.nx)
    ws = ca.SX.sym("w", nw)
    ub = ca.SX.sym("u", model.nu * M)
    p = ca.SX.sym("p", model.np)
    xk = xs
    ys, xsamp = [], []
    for k in range(M):
        uk = ub[k * model.nu:(k + 1) * model.nu]
        ys.append(fy(xk, uk, p))
        xsamp.append(xk)
        xk = step(xk, uk, p, ws)
    yv = ca.vec(ca.horzcat(*ys))  # sample-major within the interval
    fint = ca.Function("interval", [xs, ws, ub, p],
                       [xk, ca.horzcat(*ys), ca.horzcat(*xsamp), ca.jacobian(yv, xs), ca.jacobian(yv, ws),
                        ca.jacobian(xk, xs), ca.jacobian(xk, ws)])
    acc = fint.mapaccum("sim", n_int, [0], [0])
    nx = model.nx

    def sim(x0, W, U, P):
        out = acc(x0, W, U, ca.DM(P))
        Yb, Xb, Dx, Dw, A, B = (np.asarray(v) for v in out[1:])
        ny = Yb.shape[0]
        rows = ny * M
        Jx = np.zeros((rows * n_int, nx))
        Jw = np.zeros((rows * n_int, nw * n_int))
        Sx = np.eye(nx)  # ∂x_j/∂x0
        Sw = np.zeros((nx, nw * n_int))  # ∂x_j/∂W
        for j in range(n_int):
            dx = Dx[:, j * nx:(j + 1) * nx]
            r = slice(j * rows, (j + 1) * rows)
            Jx[r] = dx @ Sx
            Jw[r, : j * nw] = dx @ Sw[:, : j * nw]
            Jw[r, j * nw:(j + 1) * nw] = Dw[:, j * nw:(j + 1) * nw]
            Aj = A[:, j * nx:(j + 1) * nx]
            Sx = Aj @ Sx
            Sw[:, : j * nw] = Aj @ Sw[:, : j * nw]
            Sw[:, j * nw:(j + 1) * nw] = B[:, j * nw:(j + 1) * nw]
        return Yb, Xb, Jw, Jx

    return sim


def _tikhonov(Jw: np.ndarray, Jx: np.ndarray, b: np.ndarray, M: int, lambdas: Sequence[float]):
    """min ‖b − Jw·w − Jx·δx‖² + λ·M·‖w‖² with δx unpenalised; λ by the discrepancy principle (‖r‖²/n ≈ 1)."""
    n = b.size
    # Eigen-decomposition of the Gram matrix AᵀA = V·diag(s²)·Vᵀ of A = P·Jw, P = I − q·qᵀ projecting out the free
    # initial states (one BLAS-3 product; a thin SVD of the tall A costs several times more): w(λ) = V·g/(s² + λM)
    # with g = Vᵀ·Aᵀ·b, and the residual in a form without 1/s. A itself is never formed: AᵀA = JwᵀJw − CᵀC with
    # C = qᵀ·Jw (P is a symmetric projector), which halves the cost of the tall products.
    with threadpool_limits(1):  # dense products of a few hundred columns: threaded BLAS only contends for cores
        if Jx.shape[1]:
            q, _ = np.linalg.qr(Jx)
            C = q.T @ Jw
            bb = b - q @ (q.T @ b)
            gram = Jw.T @ Jw - C.T @ C
        else:
            bb = b
            gram = Jw.T @ Jw
        s2, V = np.linalg.eigh(gram)
        atb = Jw.T @ bb  # = Aᵀ·P·b, since P·bb = bb
    s2 = np.clip(s2, 0.0, None)
    g = V.T @ atb
    b2 = float(bb @ bb)

    def solve(lv: float):
        d = s2 + lv * M
        d = np.where(d > 0, d, 1.0)
        w = V @ (g / d)
        rss = b2 - float(np.sum(g ** 2 * (s2 + 2.0 * lv * M) / d ** 2))
        return w, max(rss, 0.0) / n

    path = []
    lo, hi = math.log10(min(lambdas)), math.log10(max(lambdas))
    chi_hi = solve(10 ** hi)[1]
    chi_lo = solve(10 ** lo)[1]
    path += [(10 ** hi, chi_hi), (10 ** lo, chi_lo)]
    if chi_hi <= 1.0:
        lv = 10 ** hi
    elif chi_lo > 1.0:
        lv = 10 ** lo
    else:
        for _ in range(30):  # bisection in log λ: χ² is monotone in λ
            mid = 0.5 * (lo + hi)
            c = solve(10 ** mid)[1]
            if c > 1.0:
                hi = mid
            else:
                lo = mid
        lv = 10 ** lo
    w, chi = solve(lv)
    dx = np.linalg.lstsq(Jx, b - Jw @ w, rcond=None)[0] if Jx.shape[1] else np.zeros(0)
    path.append((lv, chi))
    return lv, w, dx, chi, path
