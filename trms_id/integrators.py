"""One-interval transition functions of a model: fixed-step RK4, CVODES, IDAS and collocation.

Every method yields the same CasADi function

    step(x0[nx], z0[nz], u[nu], p[np]) -> (xf[nx], zf[nz])

over one interval of length ``h`` with the input held constant (zero-order hold), or, with
``hold="foh"``, ``step(x0, z0, [u_k; u_k+1], p)``: the input interpolated linearly between the two samples
(first-order hold; data whose inputs vary within a sample, e.g. a logger that interpolates, are biased
under a zero-order hold). :func:`step_inputs` gives the per-step input columns for either. Simulation maps
it along a time grid; the estimator maps it over shooting intervals. Building it once per
(model, method, h, substeps, hold) and reusing it is what keeps graphs small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from .errors import ModelError
from .models.base import Model

METHODS = ("rk4", "cvodes", "idas", "collocation")
HOLDS = ("zoh", "foh")
MAX_SUBSTEPS = 1000  # steps per sample; beyond this the graph alone exhausts memory


@dataclass(frozen=True)
class IntegratorOptions:
    """How to integrate one interval.

    Parameters
    ----------
    method : {"rk4", "cvodes", "idas", "collocation"}
        ``rk4`` eliminates algebraic variables symbolically (linear-in-z DAEs) or by Newton's
        method; ``cvodes`` needs an ODE (a linear-in-z DAE is reduced first); ``idas`` and
        ``collocation`` integrate the DAE as it is.
    substeps : int
        RK4 steps or collocation finite elements per interval.
    rtol, atol : float
        SUNDIALS tolerances.
    degree : int
        Collocation polynomial degree (Radau points).
    hold : {"zoh", "foh"}
        Inputs between samples: held (zero-order hold, default) or interpolated linearly to the next
        sample (first-order hold; RK4 only). A per-experiment choice (``Experiment.input_hold``,
        :func:`with_hold`).
    """

    method: str = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    atol: float = 1e-10
    degree: int = 3
    hold: str = "zoh"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ModelError(f"integrator.method: {self.method!r} unknown (choose from {', '.join(METHODS)})")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 1 <= self.substeps <= MAX_SUBSTEPS:
            raise ModelError(f"integrator.substeps: must be an integer from 1 to {MAX_SUBSTEPS}, got {self.substeps!r}")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0 < v < 1):
                raise ModelError(f"integrator.{name}: must be a number in (0, 1), got {v!r}")
        if isinstance(self.degree, bool) or not isinstance(self.degree, int) or not 1 <= self.degree <= 9:
            raise ModelError(f"integrator.degree: must be an integer from 1 to 9, got {self.degree!r}")
        if self.hold not in HOLDS:
            raise ModelError(f"integrator.hold: {self.hold!r} unknown (choose from {', '.join(HOLDS)})")
        if self.hold == "foh" and self.method != "rk4":
            raise ModelError(f"integrator.hold: a first-order hold needs the rk4 method, not {self.method!r}")

    def explicit_step(self, dt: float) -> float | None:
        """The step of the explicit method over a sample time ``dt`` (s): dt/substeps for ``rk4``, None for the
        adaptive and implicit methods (no step-size stability limit)."""
        return float(dt) / self.substeps if self.method == "rk4" and dt and dt > 0 else None

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "integrator") -> "IntegratorOptions":
        spec = dict(spec or {})
        allowed = {"method", "substeps", "rtol", "atol", "degree", "hold"}
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise ModelError(f"{where}.{unknown[0]}: unknown integrator option (allowed: {', '.join(sorted(allowed))})")
        try:
            return cls(**spec)
        except ModelError as exc:
            msg = str(exc)
            raise ModelError(where + msg[len("integrator"):] if msg.startswith("integrator.") else f"{where}: {msg}") from None


def transition(model: Model, h: float, opts: IntegratorOptions | None = None) -> ca.Function:
    """The one-interval map ``step(x0, z0, u, p) -> (xf, zf)`` of ``model`` over ``h`` seconds.

    Built once per (h, options) and kept on the model: simulation, estimation and analysis of the
    same record then share one function instead of differentiating and compiling it again.
    """
    opts = opts or IntegratorOptions()
    if not h > 0:
        raise ModelError(f"interval length must be positive, got {h!r}")
    if opts.method == "rk4":
        return model._function(("transition", float(h), opts), lambda: _rk4(model, h, opts.substeps, opts.hold))
    return model._function(("transition", float(h), opts), lambda: _sundials_or_collocation(model, h, opts))


def _algebraic_solver(model: Model) -> ca.Function:
    """z(x, u, p): explicit when g is linear in z, else a Newton rootfinder seeded with model.z0."""
    zexpr = model.explicit_algebraics()
    if zexpr is not None:
        return ca.Function("zsolve", [model.x, model.u, model.p], [zexpr])
    g = ca.Function("g", [model.z, ca.vertcat(model.x, model.u, model.p)], [model.alg])
    root = ca.rootfinder("zroot", "newton", g)
    xs, us, ps = (ca.MX.sym(n, s.numel()) for n, s in (("x", model.x), ("u", model.u), ("p", model.p)))
    return ca.Function("zsolve", [xs, us, ps], [root(model.z0, ca.vertcat(xs, us, ps))])


def _rk4(model: Model, h: float, substeps: int, hold: str = "zoh") -> ca.Function:
    zsolve = _algebraic_solver(model)
    f = model.f_ode
    use_sx = model.explicit_algebraics() is not None
    sym = ca.SX.sym if use_sx else ca.MX.sym
    x0 = sym("x0", model.nx)
    z0 = sym("z0", model.nz)
    nu = model.nu
    u = sym("u", 2 * nu if hold == "foh" else nu)
    p = sym("p", model.np)
    dt = h / substeps
    if hold == "foh":
        ua, ub = u[:nu], u[nu:]

        def u_at(tau):  # the input at tau ∈ [0, h] into the sample interval
            return ua + (tau / h) * (ub - ua)
        u_end = ub
    else:
        def u_at(tau):
            return u
        u_end = u

    def rhs(x, tau):
        uj = u_at(tau)
        return f(x, zsolve(x, uj, p), uj, p)

    x = x0
    for j in range(substeps):
        t0 = j * dt
        k1 = rhs(x, t0)
        k2 = rhs(x + dt / 2 * k1, t0 + dt / 2)
        k3 = rhs(x + dt / 2 * k2, t0 + dt / 2)
        k4 = rhs(x + dt * k3, t0 + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    zf = zsolve(x, u_end, p)
    # z0 is accepted for a uniform signature; explicit methods do not need a guess.
    return ca.Function("step", [x0, z0, u, p], [x, zf], ["x0", "z0", "u", "p"], ["xf", "zf"])


def with_hold(opts: IntegratorOptions | None, hold: str | None) -> IntegratorOptions:
    """``opts`` with the input hold ``hold`` (None: as it is): an experiment's own choice over the fit's."""
    opts = opts or IntegratorOptions()
    if hold is None or hold == opts.hold:
        return opts
    try:
        return replace(opts, hold=hold)
    except ModelError as exc:
        raise ModelError(f"input_hold {hold!r}: {exc}") from None


def step_inputs(U: np.ndarray, hold: str) -> np.ndarray:
    """(N−1, nu·k) input rows of the N−1 steps between N samples: ``u_k`` (zoh) or ``[u_k, u_k+1]`` (foh)."""
    return sample_step_inputs(U, hold)[:-1]


def _sundials_or_collocation(model: Model, h: float, opts: IntegratorOptions) -> ca.Function:
    pu = ca.vertcat(model.p, model.u)
    if opts.method == "cvodes":
        if model.is_dae:
            xdot, _ = model.reduced_ode()  # raises for DAEs nonlinear in z
            dae = {"x": model.x, "p": pu, "ode": xdot}
        else:
            dae = {"x": model.x, "p": pu, "ode": model.ode}
        iopts = {"abstol": opts.atol, "reltol": opts.rtol}
    else:
        dae = {"x": model.x, "p": pu, "ode": model.ode}
        if model.is_dae:
            dae.update(z=model.z, alg=model.alg)
        if opts.method == "idas":
            iopts = {"abstol": opts.atol, "reltol": opts.rtol, "calc_ic": True}
        else:
            iopts = {"number_of_finite_elements": opts.substeps, "interpolation_order": opts.degree,
                     "collocation_scheme": "radau", "rootfinder": "newton"}
    integ = ca.integrator(f"{opts.method}_interval", opts.method, dae, 0.0, h, iopts)
    x0 = ca.MX.sym("x0", model.nx)
    z0 = ca.MX.sym("z0", model.nz)
    u = ca.MX.sym("u", model.nu)
    p = ca.MX.sym("p", model.np)
    args = {"x0": x0, "p": ca.vertcat(p, u)}
    if model.is_dae and opts.method != "cvodes":
        args["z0"] = z0
    res = integ(**args)
    if model.is_dae and opts.method == "cvodes":
        zf = ca.Function("zsolve", [model.x, model.u, model.p], [model.explicit_algebraics()])(res["xf"], u, p)
    else:
        zf = res["zf"] if model.is_dae else ca.MX(0, 1)
    return ca.Function("step", [x0, z0, u, p], [res["xf"], zf], ["x0", "z0", "u", "p"], ["xf", "zf"])


def sample_step_inputs(U: np.ndarray, hold: str) -> np.ndarray:
    """(N, nu·k) rows of :func:`step_inputs` for every sample, the last one repeating its own input (a step
    beyond the record that shooting intervals compute and never use)."""
    U = np.asarray(U, dtype=float)
    if U.ndim == 1:
        U = U[:, None]
    return np.hstack([U, np.vstack([U[1:], U[-1:]])]) if hold == "foh" else U


#: RK4's stability limit on the negative real axis: the one-step factor R(λh) of a decaying mode stays within
#: [−1, 1] only for λh ≥ −2.785; approaching it, R rises back to 1 and the discrete state hardly decays at all
RK4_REAL_LIMIT = 2.785
#: a step-dependent fit's fastest mode is named when |λ|·h exceeds this: RK4's one-step factor is then far
#: from e^(λh) (at λh = −2: 0.33 against 0.14), on the way to its stability limit (−2.785)
STIFF_LAM_H = 2.0


@dataclass(frozen=True)
class StiffMode:
    """The fastest mode of a model's linearisation along a trajectory, against the explicit step ``h``.

    ``parameter`` is the free parameter whose relative change moves the mode most (largest
    |d ln|λ| / d ln p|, ``elasticity``; None when no free parameter moves it): a time constant has −1, a
    damping or a stiffness over an inertia +1. A fit that puts this mode at RK4's limit at one step and again
    at the limit of the halved step is driving that parameter with the step, not with the data.
    """

    state: str  # the state that carries most of the mode (largest eigenvector component)
    time_constant: float  # 1/|λ| (s)
    step: float  # the RK4 step h (s)
    parameter: str | None = None
    elasticity: float | None = None

    @property
    def lam_h(self) -> float:
        return self.step / self.time_constant

    def remedy(self) -> str:
        """What keeps the fit off the limit: a bound on the parameter that sets the mode, on the side that slows it."""
        if self.parameter is None or not self.elasticity:
            return "a physical lower bound on the parameters that set it"
        side = "lower" if self.elasticity < 0 else "upper"
        return (f"a physical {side} bound on {self.parameter} (the parameter that sets it: "
                f"d ln|λ|/d ln {self.parameter} = {self.elasticity:.2g})")

    def sentence(self) -> str:
        return (f"along the fit's free run the fastest mode, mostly in state {self.state}, has a time constant of "
                f"{self.time_constant:.3g} s against the RK4 step {self.step:.3g} s (|λ|·h = {self.lam_h:.3g}; RK4's "
                f"stability limit is {RK4_REAL_LIMIT}): the parameters that set that time constant ran to where the "
                f"discrete step, not the ODE, shapes the response — {self.remedy()}, or more substeps, keeps the "
                "fit off that limit")

    def follows(self, coarser: "StiffMode") -> bool:
        """True when this mode (at a finer step) is ``coarser``'s mode moved to the finer step's limit: the same
        state, still past |λ|·h = :data:`STIFF_LAM_H`, and faster by at least 1.5× — the fit chases the step
        rather than settling on a time constant of the ODE."""
        return (self.state == coarser.state and self.lam_h > STIFF_LAM_H and self.step < coarser.step
                and self.time_constant * 1.5 <= coarser.time_constant)


def stiffest_mode(model: Model, x: np.ndarray, u: np.ndarray, p: np.ndarray, step: float,
                  samples: int = 200, free: Sequence[int] = ()) -> StiffMode | None:
    """The mode with the largest |λ| of ∂f/∂x at up to ``samples`` points of a trajectory ``x`` (N, nx) under
    inputs ``u`` (N, nu); None for a DAE whose algebraic equations are nonlinear in z or a trajectory that
    is not finite. ``free``: indices of the parameters that may name the mode (central differences of ln|λ| in
    ln p at the point of the fastest mode; parameters at zero cannot be scaled and are skipped)."""
    if model.nx == 0 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        return None
    try:
        xdot, _ = model.reduced_ode()
    except ModelError:
        return None
    jac = model._function("ode_jacobian_x", lambda: ca.Function(
        "ode_jacobian_x", [model.x, model.u, model.p], [ca.densify(ca.jacobian(xdot, model.x))]))
    rows = np.unique(np.linspace(0, x.shape[0] - 1, min(samples, x.shape[0])).astype(int))
    n = model.nx
    p = np.asarray(p, dtype=float).reshape(-1)
    U = u[rows].T if u.size else np.zeros((0, rows.size))
    A_all = np.asarray(jac.map(rows.size)(x[rows].T, U, np.tile(np.reshape(p, (-1, 1)), rows.size)), dtype=float)
    best = None
    for k in range(rows.size):  # the Jacobians side by side: (nx, nx·samples)
        A = A_all[:, k * n:(k + 1) * n]
        if not np.all(np.isfinite(A)):
            continue
        lam, vec = np.linalg.eig(A)
        i = int(np.argmax(np.abs(lam)))
        if best is None or abs(lam[i]) > best[0]:
            best = (abs(lam[i]), int(np.argmax(np.abs(vec[:, i]))), k)
    if best is None or best[0] == 0:
        return None
    name, elasticity = _mode_parameter(jac, x[rows[best[2]]], U[:, best[2]], p, free, model.parameters.names)
    return StiffMode(model.state_names[best[1]], 1.0 / best[0], float(step), name, elasticity)


def _mode_parameter(jac, x, u, p, free: Sequence[int], names) -> tuple[str | None, float | None]:
    """The free parameter with the largest |d ln max|λ| / d ln p| at one point, and that elasticity."""
    rel = 1e-4
    best: tuple[str | None, float | None] = (None, None)
    for i in free:
        if p[i] == 0 or not math.isfinite(p[i]):
            continue
        spread = []
        for f in (1 + rel, 1 - rel):
            q = p.copy()
            q[i] *= f
            A = np.asarray(jac(x, u, q), dtype=float)
            if not np.all(np.isfinite(A)):
                break
            spread.append(float(np.max(np.abs(np.linalg.eigvals(A)))))
        if len(spread) < 2 or min(spread) <= 0:
            continue
        e = (math.log(spread[0]) - math.log(spread[1])) / (math.log(1 + rel) - math.log(1 - rel))
        if abs(e) > 1e-3 and (best[1] is None or abs(e) > abs(best[1])):
            best = (names[i], e)
    return best
