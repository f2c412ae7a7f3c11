"""Peer estimators for the benchmark: SciPy least_squares over solve_ivp, and CasADi single shooting with IPOPT.

Both peers fit the same data, from the same start, within the same bounds and with the same
output weights as trms-id, so that the benchmark compares estimators, not problems.

* :func:`scipy_fit` is the baseline a Python user would otherwise write: the model equations in
  NumPy (:func:`trms_rhs`, :func:`gyro_rhs`), one :func:`scipy.integrate.solve_ivp` call per
  experiment (single shooting, zero-order-hold inputs looked up by time), and
  :func:`scipy.optimize.least_squares` (``trf``, bounds, finite-difference Jacobian) on the
  parameters scaled by their typical magnitude.
* :func:`casadi_peer_fit` follows CasADi's ``docs/examples/python/sysid.py``: an RK4 one-sample
  function of the model's right-hand side, ``mapaccum`` over the record, the residual vector as
  an MX expression of the parameters, a Gauss-Newton Hessian ``σ·triu(JᵀJ)`` with ``J =
  jacobian(e, θ)`` passed as ``hess_lag``, and IPOPT. JIT compilation (which the example switches
  on when a compiler plugin is present) is off by default because its compile time dominates on
  this machine; ``jit=True`` turns it on.

The NumPy right-hand sides are written out from models.md §1–§3a and §4 (not generated from the
CasADi expressions); ``tests/test_benchmarks.py`` checks them against ``trms.newton`` and
``gyro.linear`` at random states, inputs and parameters.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

# --- model equations in NumPy -----------------------------------------------------------------

TRMS_STATES = ("alpha_v", "omega_v", "alpha_h", "omega_h", "omega_m", "omega_t")
TRMS_INPUTS = ("u_v", "u_h")
GYRO_STATES = ("theta_x", "theta_y", "theta_z", "dtheta_x", "dtheta_y", "dtheta_z")
GYRO_INPUTS = ("rate_x", "rate_y")
SIGN_WIDTH = 1e-2  # rad/s: tanh smoothing width of the friction sign, trms_id.models.terms.friction.DEFAULT_WIDTH


def trms_lumped(p: Mapping[str, float]) -> dict[str, float]:
    """Lumped inertias and first moments of models.md §1 from the Table 2 geometry in ``p`` (SI)."""
    a = (p["m_t"] / 2 + p["m_tr"] + p["m_ts"]) * p["l_t"]
    b = (p["m_m"] / 2 + p["m_mr"] + p["m_ms"]) * p["l_m"]
    c = p["m_b"] / 2 * p["l_b"] + p["m_cb"] * p["l_cb"]
    d = p["m_b"] / 3 * p["l_b"] ** 2 + p["m_cb"] * p["l_cb"] ** 2
    e = (p["m_m"] / 3 + p["m_mr"] + p["m_ms"]) * p["l_m"] ** 2 + (p["m_t"] / 3 + p["m_tr"] + p["m_ts"]) * p["l_t"] ** 2
    f = p["m_ms"] * p["r_ms"] ** 2 + p["m_ts"] / 2 * p["r_ts"] ** 2
    j_v = e + p["m_ms"] * p["r_ms"] ** 2 / 2 + p["m_ts"] * p["r_ts"] ** 2 + d  # Chalupa eq. 9
    return {"A": a, "B": b, "C": c, "D": d, "E": e, "F": f, "J_v": j_v, "H": e - d}


def trms_rhs(x: np.ndarray, u: np.ndarray, p: Mapping[str, float], lumped: Mapping[str, float] | None = None
             ) -> np.ndarray:
    """dx/dt of the default ``trms.newton`` model with the quasi-static currents eliminated.

    Parameters
    ----------
    x : (6,) or (6, n) array
        States in :data:`TRMS_STATES` order (rad, rad/s).
    u : (2,) or (2, n) array
        Inputs ``u_v``, ``u_h`` (V).
    p : mapping name -> value
        All model parameters (SI), e.g. ``model.parameters.value_dict()``.
    lumped : mapping, optional
        :func:`trms_lumped` of ``p`` (pass it to avoid recomputing it at every call).

    Returns
    -------
    (6,) or (6, n) array
        Rahideh eqs. 1–13 as restated in models.md §2a and §3a: DC-motor chains with
        i_a = (U − k_aφ·ω)/R_a, signed quadratic thrusts, viscous + smoothed Coulomb friction,
        linear cable, gyroscopic and centrifugal pitch torques, rotor-momentum couplings.
    """
    lp = trms_lumped(p) if lumped is None else lumped
    av, ov, ah, oh, wm, wt = x
    uv, uh = u
    # Actuator chains (Rahideh eqs. 1–5, quasi-static current).
    i_m = (uv - p["k_aphi_m"] * wm) / p["R_a_m"]
    i_t = (uh - p["k_aphi_t"] * wt) / p["R_a_t"]
    wm_dot = (p["k_aphi_m"] * i_m - p["k_tv"] * np.abs(wm) * wm - p["B_mr"] * wm) / p["J_mr"]
    wt_dot = (p["k_aphi_t"] * i_t - p["k_th"] * np.abs(wt) * wt - p["B_tr"] * wt) / p["J_tr"]
    # Thrusts (Rahideh eq. 7).
    f_v = np.where(wm >= 0, p["k_fvp"], p["k_fvn"]) * np.abs(wm) * wm
    f_h = np.where(wt >= 0, p["k_fhp"], p["k_fhn"]) * np.abs(wt) * wt
    s, c = np.sin(av), np.cos(av)
    j_h = lp["D"] * s ** 2 + lp["E"] * c ** 2 + lp["F"]
    pitch = (p["l_m"] * f_v
             + p["g"] * ((lp["A"] - lp["B"]) * c - lp["C"] * s)
             - (p["b_v"] * ov + p["fc_v"] * np.tanh(ov / SIGN_WIDTH))
             + p["k_g"] * f_v * oh * c
             - 0.5 * lp["H"] * oh ** 2 * np.sin(2 * av)
             + p["k_t"] * wt_dot)
    yaw = (p["l_t"] * f_h * c
           - (p["b_h"] * oh + p["fc_h"] * np.tanh(oh / SIGN_WIDTH))
           - p["k_cable"] * ah
           + p["k_m"] * (c * wm_dot - wm * s * ov))  # d(k_m·cos α_v·ω_m)/dt
    return np.array([ov, pitch / lp["J_v"], oh, yaw / j_h, wm_dot, wt_dot])


def trms_lumped_kwargs(p: Mapping[str, float]) -> dict:
    """Keyword arguments of :func:`trms_rhs` computed once per parameter set (the lumped geometry)."""
    return {"lumped": trms_lumped(p)}


def gyro_kwargs(time_scale: float) -> Callable[[Mapping[str, float]], dict]:
    """A ``rhs_kwargs`` hook giving :func:`gyro_rhs` its time scale T (s)."""
    def kwargs(p: Mapping[str, float]) -> dict:
        return {"time_scale": time_scale}
    return kwargs


def gyro_rhs(x: np.ndarray, u: np.ndarray, p: Mapping[str, float], time_scale: float = 1.0) -> np.ndarray:
    """dx/dτ of ``gyro.linear`` with the ideal drive loop (seed 002 eqs. 77–80), τ = t/time_scale.

    Parameters
    ----------
    x : (6,) or (6, n) array
        States in :data:`GYRO_STATES` order (rad, rad/s).
    u : (2,) or (2, n) array
        Platform rates ``rate_x``, ``rate_y`` (rad/s).
    p : mapping name -> value
        ``omega_xn``, ``omega_yn``, ``omega_zn`` (rad/s), ``Q_x``, ``Q_y``, ``J_xx``, ``J_zz`` (kg·m²).
    time_scale : float
        T in s; the right-hand side is multiplied by T.
    """
    tx, ty, tz, wx, wy, wz = x
    ox, oy = u
    r = p["J_zz"] / p["J_xx"]
    acc_x = -(p["omega_xn"] / p["Q_x"]) * wx - p["omega_xn"] ** 2 * tx - r * wz * oy
    acc_y = -(p["omega_yn"] / p["Q_y"]) * wy - p["omega_yn"] ** 2 * ty + r * wz * ox
    acc_z = -p["omega_zn"] ** 2 * tz
    return time_scale * np.array([wx, wy, wz, acc_x, acc_y, acc_z])


# --- the common problem statement -----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class PeerExperiment:
    """One record: uniform times t (N,), inputs u (N, nu), measured outputs y (N, ny), known x0 (nx,)."""

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    x0: np.ndarray


@dataclass(frozen=True, eq=False)
class PeerProblem:
    """What every estimator of the benchmark is given.

    Parameters
    ----------
    experiments : sequence of PeerExperiment
    output_index : sequence of int
        Rows of the state vector that are measured (both benchmark models measure states).
    sigma : (ny,) array
        Noise standard deviation per output; residuals are weighted by 1/sigma.
    free : sequence of str
        Names of the estimated parameters.
    fixed : mapping name -> value
        Values of all parameters (the free ones are overwritten by the estimate).
    start, lower, upper, typical : (n_free,) arrays
        Start, bounds and scale of the free parameters (the optimisers see value/typical).
    rhs : callable
        NumPy right-hand side ``rhs(x, u, p_dict, **rhs_kwargs(p_dict)) -> xdot`` (SciPy baseline).
    rhs_kwargs : callable or None
        Extra keyword arguments of ``rhs`` computed once per parameter set (e.g. lumped geometry).
    ode : casadi.Function
        ``ode(x, u, p) -> xdot`` with p the full parameter vector in ``param_names`` order (CasADi peer).
    param_names : sequence of str
        Order of the full parameter vector of ``ode``.
    output : casadi.Function, optional
        ``out(x, u, p) -> y`` (all model outputs); then ``output_index`` indexes y, not the state.
        Without it the measured outputs are states (both models of the performance benchmark).
    x0_free : sequence of int
        State indices whose initial value every experiment estimates (start: ``PeerExperiment.x0``).
    x0_scale : (nx,) array, optional
        Scale of the estimated initial states (the optimisers see x0/scale); default 1.
    """

    experiments: Sequence[PeerExperiment]
    output_index: Sequence[int]
    sigma: np.ndarray
    free: Sequence[str]
    fixed: Mapping[str, float]
    start: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    typical: np.ndarray
    rhs: Callable[..., np.ndarray]
    rhs_kwargs: Callable[[Mapping[str, float]], dict] | None
    ode: ca.Function
    param_names: Sequence[str]
    output: ca.Function | None = None
    x0_free: Sequence[int] = ()
    x0_scale: np.ndarray | None = None

    def params(self, values: np.ndarray) -> dict[str, float]:
        """Full parameter dict with the free entries set to ``values`` (physical units)."""
        out = dict(self.fixed)
        out.update({k: float(v) for k, v in zip(self.free, values)})
        return out

    def vector(self, p: Mapping[str, float]) -> np.ndarray:
        """Full parameter vector in ``param_names`` order."""
        return np.array([p[n] for n in self.param_names], dtype=float)

    def x_scale(self) -> np.ndarray:
        nx = self.ode.size1_in(0)
        return np.ones(nx) if self.x0_scale is None else np.asarray(self.x0_scale, dtype=float)

    def split(self, w: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """(free parameter values, per-experiment initial states) from the scaled optimiser vector."""
        nth = len(self.free)
        values = w[:nth] * np.asarray(self.typical, dtype=float)
        x0s, k, nf, scale = [], nth, len(self.x0_free), self.x_scale()
        for exp in self.experiments:
            x0 = np.array(exp.x0, dtype=float)
            x0[list(self.x0_free)] = w[k:k + nf] * scale[list(self.x0_free)]
            x0s.append(x0)
            k += nf
        return values, x0s

    def initial_vector(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(start, lower, upper) of the scaled optimiser vector: parameters, then free x0 entries."""
        typ = np.asarray(self.typical, dtype=float)
        idx = list(self.x0_free)
        scale = self.x_scale()[idx]
        x0 = [np.asarray(e.x0, dtype=float)[idx] / scale for e in self.experiments]
        n0 = len(idx) * len(self.experiments)
        start = np.concatenate([np.asarray(self.start) / typ] + x0)
        lower = np.concatenate([np.asarray(self.lower) / typ, np.full(n0, -np.inf)])
        upper = np.concatenate([np.asarray(self.upper) / typ, np.full(n0, np.inf)])
        return start, lower, upper


def casadi_rhs(problem: "PeerProblem") -> Callable[..., np.ndarray]:
    """A NumPy-callable right-hand side ``rhs(x, u, p_dict)`` evaluating ``problem.ode`` numerically.

    For user models there is no hand-written NumPy model; a SciPy user would wrap the CasADi
    expression like this (one CasADi call per right-hand-side evaluation, ≈ 10 µs).
    """
    f = problem.ode

    def rhs(x, u, p, vector=None):
        pv = problem.vector(p) if vector is None else vector
        return np.asarray(f(x, u, pv)).ravel()
    return rhs


@dataclass
class PeerResult:
    """Outcome of one peer fit (times in s)."""

    success: bool
    message: str
    iterations: int
    wall_time_build: float
    wall_time_solve: float
    values: dict[str, float]
    extra: dict = field(default_factory=dict)


# --- SciPy baseline -------------------------------------------------------------------------------

def _simulate_ivp(problem: PeerProblem, exp: PeerExperiment, p: Mapping[str, float], rtol: float,
                  atol: float, method: str, x0: np.ndarray | None = None,
                  deadline: float | None = None, timeout: type[Exception] | None = None) -> np.ndarray:
    """States at the sample times, (N, nx), by one adaptive solve_ivp call with ZOH inputs.

    ``deadline`` (a ``time.perf_counter()`` value): the right-hand side raises ``timeout`` once it is passed, so
    that one stiff simulation cannot overrun a time limit by minutes.
    """
    t = exp.t
    u = exp.u
    t0, dt = float(t[0]), float(t[1] - t[0])
    last = t.size - 1
    extra = problem.rhs_kwargs(p) if problem.rhs_kwargs is not None else {}
    x_init = exp.x0 if x0 is None else x0
    calls = [0]

    def fun(tt, x):
        calls[0] += 1
        if deadline is not None and calls[0] % 64 == 0 and time.perf_counter() > deadline:
            raise timeout()
        # Zero-order hold: u[k] holds on [t_k, t_{k+1}); the small shift keeps a sample instant on its own sample.
        k = min(int((tt - t0) / dt + 1e-9), last)
        return problem.rhs(x, u[k], p, **extra)

    try:
        sol = solve_ivp(fun, (t0, float(t[-1])), x_init, method=method, t_eval=t, rtol=rtol, atol=atol)
    except (ValueError, OverflowError, FloatingPointError):
        return np.full((t.size, x_init.size), np.nan)
    if not sol.success or sol.y.shape[1] != t.size:
        return np.full((t.size, x_init.size), np.nan)
    return sol.y.T


def _measure(problem: PeerProblem, exp: PeerExperiment, X: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Measured outputs (N, ny) of a state trajectory X (N, nx)."""
    idx = list(problem.output_index)
    if problem.output is None:
        return X[:, idx]
    n = X.shape[0]
    U = exp.u.T if exp.u.size else np.zeros((0, n))
    Y = np.asarray(problem.output.map(n)(X.T, U, np.tile(problem.vector(p)[:, None], (1, n))))
    return Y[idx].T


def scipy_pilot(problem: PeerProblem, *, rtol: float = 1e-6, atol: float = 1e-9, method: str = "RK45") -> float:
    """Seconds of one residual evaluation (one simulation of every experiment) at the start point."""
    p = problem.params(problem.start)
    t0 = time.perf_counter()
    for exp in problem.experiments:
        _simulate_ivp(problem, exp, p, rtol, atol, method)
    return time.perf_counter() - t0


def scipy_fit(problem: PeerProblem, *, rtol: float = 1e-6, atol: float = 1e-9, method: str = "RK45",
              max_nfev: int | None = None, tol: float = 1e-8, diff_step: float | None = None,
              restarts: int = 0, time_limit: float | None = None) -> PeerResult:
    """Fit with ``scipy.optimize.least_squares`` over ``solve_ivp`` single-shooting simulations.

    Parameters
    ----------
    problem : PeerProblem
    rtol, atol : float
        solve_ivp tolerances (states in rad and rad/s).
    method : str
        solve_ivp method.
    max_nfev : int, optional
        least_squares evaluation limit per call (its default otherwise).
    tol : float
        ``ftol = xtol = gtol`` of least_squares.
    diff_step : float, optional
        Relative finite-difference step; default ``sqrt(rtol)``. SciPy's own default (≈ 1.5e-8) is far below
        the integration error of an adaptive solver, so its Jacobian would be dominated by solver noise
        (a first trial stopped after 4 iterations at 50 % parameter error).
    restarts : int
        "Run to convergence": ``least_squares`` stops on ``xtol`` when its trust region has shrunk around
        a noisy finite-difference Jacobian, often far from the optimum (66 % parameter error on the
        30 s TRMS case). Restart it from where it stopped, with a fresh trust region, up to ``restarts``
        times while the cost still falls by more than 1e-9 relative.
    time_limit : float, optional
        Seconds; the fit stops at the first residual evaluation after it and returns the best point
        evaluated so far (``extra["timed_out"]``).
    """
    t0 = time.perf_counter()
    out_idx = list(problem.output_index)
    inv_sigma = 1.0 / np.asarray(problem.sigma, dtype=float)
    counter = {"sim": 0}
    best = {"cost": np.inf, "w": None}

    class _TimeUp(Exception):
        pass

    def residuals(w):
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            raise _TimeUp
        values, x0s = problem.split(w)
        p = problem.params(values)
        res = []
        for exp, x0 in zip(problem.experiments, x0s):
            counter["sim"] += 1
            x = _simulate_ivp(problem, exp, p, rtol, atol, method, x0,
                              None if time_limit is None else t0 + time_limit, _TimeUp)
            r = (_measure(problem, exp, x, p) - exp.y) * inv_sigma if np.all(np.isfinite(x)) else \
                np.full(exp.y.shape, np.nan)
            # A failed simulation becomes a large finite residual so the trust region shrinks.
            res.append(np.where(np.isfinite(r), r, 1e6).ravel())
        out = np.concatenate(res)
        c = 0.5 * float(out @ out)
        if c < best["cost"]:
            best.update(cost=c, w=np.array(w, copy=True))
        return out

    w0, lo, hi = problem.initial_vector()
    w0 = np.clip(w0, lo, hi)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    calls, nfev, njev, costs = 0, 0, 0, []
    sol, timed_out = None, False
    while True:
        try:
            sol = least_squares(residuals, w0, bounds=(lo, hi), method="trf", jac="2-point", x_scale=1.0,
                                ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev,
                                diff_step=np.sqrt(rtol) if diff_step is None else diff_step)
        except _TimeUp:
            timed_out = True
            break
        calls += 1
        nfev += int(sol.nfev)
        njev += int(sol.njev or 0)
        improved = not costs or sol.cost < costs[-1] * (1 - 1e-9)
        costs.append(float(sol.cost))
        if not improved or calls > restarts or sol.status == 0:
            break
        w0 = sol.x
    solve = time.perf_counter() - t1
    if timed_out or sol is None:
        w_end = best["w"] if best["w"] is not None else w0
        success, message, cost, status = False, f"stopped at the time limit ({time_limit:.0f} s)", best["cost"], -10
    else:
        w_end, success, message, cost, status = sol.x, bool(sol.success), str(sol.message), float(sol.cost), \
            int(sol.status)
    values, x0s = problem.split(w_end)
    return PeerResult(success, message, njev, build, solve,
                      {k: float(v) for k, v in zip(problem.free, values)},
                      {"nfev": nfev, "njev": njev, "simulations": counter["sim"], "cost": cost,
                       "status": status, "calls": calls, "costs": costs, "timed_out": timed_out,
                       "x0": [x.tolist() for x in x0s]})


# --- CasADi single-shooting peer (docs/examples/python/sysid.py) -------------------------------------

def casadi_peer_fit(problem: PeerProblem, *, substeps: int = 1, jit: bool = False, tol: float = 1e-8,
                    max_iter: int = 200, linear_solver: str = "mumps",
                    max_wall_time: float | None = None) -> PeerResult:
    """Single shooting in the manner of CasADi's sysid example, with bounds and the common weights.

    Parameters
    ----------
    problem : PeerProblem
    substeps : int
        RK4 steps per sample (the example uses 10; trms-id's default is 1, used here too so the
        two fit the same discretisation).
    jit : bool
        Compile the NLP functions (the example's ``jit=with_jit``; needs a compiler plugin).
    tol, max_iter, linear_solver
        IPOPT settings (the same as trms-id's defaults).
    max_wall_time : float, optional
        IPOPT's wall-time limit (s) of the solve.
    """
    t0 = time.perf_counter()
    ode = problem.ode
    nx = ode.size1_in(0)
    nu = ode.size1_in(1)
    npar = ode.size1_in(2)
    states = ca.MX.sym("x", nx)
    controls = ca.MX.sym("u", nu)
    params = ca.MX.sym("p", npar)
    exps = problem.experiments
    dt = float(exps[0].t[1] - exps[0].t[0]) / substeps
    k1 = ode(states, controls, params)
    k2 = ode(states + dt / 2.0 * k1, controls, params)
    k3 = ode(states + dt / 2.0 * k2, controls, params)
    k4 = ode(states + dt * k3, controls, params)
    one_step = ca.Function("one_step", [states, controls, params], [states + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])
    X = states
    for _ in range(substeps):
        X = one_step(X, controls, params)
    one_sample = ca.Function("one_sample", [states, controls, params], [X])

    nth = len(problem.free)
    idx0 = list(problem.x0_free)
    nw = nth + len(idx0) * len(exps)
    theta = ca.MX.sym("theta", nw)  # scaled free parameters (value/typical), then free x0 entries (x0/scale)
    entries = []
    free_pos = {k: i for i, k in enumerate(problem.free)}
    for name in problem.param_names:
        if name in free_pos:
            i = free_pos[name]
            entries.append(theta[i] * float(problem.typical[i]))
        else:
            entries.append(ca.MX(float(problem.fixed[name])))
    pvec = ca.vertcat(*entries)
    out_idx = list(problem.output_index)
    inv_sigma = ca.DM(1.0 / np.asarray(problem.sigma, dtype=float))
    xscale = problem.x_scale()
    errs = []
    for k_exp, exp in enumerate(exps):
        n = exp.t.size
        x0 = ca.MX(ca.DM(exp.x0))
        for j, i in enumerate(idx0):
            x0[i] = theta[nth + k_exp * len(idx0) + j] * float(xscale[i])
        all_samples = one_sample.mapaccum("all_samples", n - 1)
        U = ca.DM(exp.u.T) if exp.u.size else ca.DM(0, n)
        Xs = all_samples(x0, U[:, :n - 1], ca.repmat(pvec, 1, n - 1))
        Xall = ca.horzcat(x0, Xs)
        if problem.output is None:
            Ymod = Xall[out_idx, :]
        else:
            Ymod = problem.output.map(n)(Xall, U, ca.repmat(pvec, 1, n))[out_idx, :]
        e = (Ymod - ca.DM(exp.y.T)) * ca.repmat(inv_sigma, 1, n)
        errs.append(ca.vec(e))
    e = ca.vertcat(*errs)
    nlp = {"x": theta, "f": 0.5 * ca.dot(e, e)}
    J = ca.jacobian(e, theta)
    H = ca.triu(ca.mtimes(J.T, J))
    sigma = ca.MX.sym("sigma")
    jit_opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}} if jit else {}
    hess_lag = ca.Function("nlp_hess_l", {"x": theta, "lam_f": sigma, "hess_gamma_x_x": sigma * H},
                           ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"], jit_opts)
    opts = {"hess_lag": hess_lag, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.linear_solver": linear_solver, **jit_opts}
    if max_wall_time is not None:
        opts["ipopt.max_wall_time"] = float(max_wall_time)
    solver = ca.nlpsol("solver", "ipopt", nlp, opts)
    build = time.perf_counter() - t0
    w0, lo, hi = problem.initial_vector()
    t1 = time.perf_counter()
    sol = solver(x0=np.clip(w0, lo, hi), lbx=lo, ubx=hi)
    solve = time.perf_counter() - t1
    stats = solver.stats()
    values, x0s = problem.split(np.asarray(sol["x"]).ravel())
    return PeerResult(bool(stats.get("success", False)), str(stats.get("return_status", "")),
                      int(stats.get("iter_count", 0)), build, solve,
                      {k: float(v) for k, v in zip(problem.free, values)},
                      {"cost": float(sol["f"]), "jit": jit, "substeps": substeps, "x0": [x.tolist() for x in x0s]})
