"""Shooting-interval functions: L samples of the model with weighted residuals and their derivatives.

One interval of ``L`` samples starts at a (scaled) node state ``xs`` and composes ``L`` steps of
:func:`trms_id.integrators.transition`. At every sample ``j`` it evaluates the measured outputs and
the weighted residual ``e_j = sqrt(w) * (y_model_j - y_meas_j)``; it returns the scaled state after
the last sample (for the continuity constraint) and ``phi = 1/2 |e|^2``.

The functions are written once per interval length and then applied to all intervals with
``map`` (multiple shooting) or ``mapaccum`` (single shooting), so the graph size does not grow
with the record length. For the RK4 transition of ODE models and of DAEs that are linear in the
algebraic variables the step is an SX function: the interval is then one flat SX graph (inlined
steps, scalar operations evaluated by CasADi's SX virtual machine), which is several times
faster to evaluate and differentiate than an MX graph of function calls. Other integrators
(CVODES, IDAS, collocation) give an MX interval.

The derivative function returns everything Gauss-Newton and the constraint Jacobian need from
one forward sensitivity sweep per interval (``v = [xs; th]``, ``nv = nx + n_theta``)::

    A   = d xf / d v                         (nx, nv)   gap Jacobian
    Hxx = triu(Je_x^T Je_x)                  nx(nx+1)/2 Gauss-Newton blocks, Je = d e / d v
    Hxt = Je_x^T Je_t                        (nx, n_theta)
    Htt = triu(Je_t^T Je_t)                  n_theta(n_theta+1)/2
    gx, gt = Je^T e                          gradient of phi

so that the full least-squares Jacobian (rows = all residuals) is never formed.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from ..models.base import Model


def triu_pairs(n: int, offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle (with diagonal) of an n×n block, column-major.

    This is the nonzero order of ``casadi.Sparsity.upper(n)`` (compressed column storage).
    """
    rows = [r for c in range(n) for r in range(c + 1)]
    cols = [c for c in range(n) for _ in range(c + 1)]
    return np.array(rows, dtype=np.int64) + offset, np.array(cols, dtype=np.int64) + offset


class IntervalFunctions:
    """Builds (and caches per interval length) the interval functions of one experiment type.

    Parameters
    ----------
    model : Model
        The model.
    step : casadi.Function
        ``step(x0, z0, u, p) -> (xf, zf)`` over one sample (from :func:`~trms_id.integrators.transition`).
    output_index : sequence of int
        Indices (into ``model.output_names``) of the measured outputs, in the column order of y.
    sqrt_weights : (ny,) array
        Square roots of the output weights (1/output unit).
    free_index : sequence of int
        Per NLP parameter variable, the index of the model parameter it sets, or -1 when the
        variable does not enter this experiment (a per-experiment parameter of another experiment:
        it is part of the shared variable vector but has zero sensitivity here).
    typical : (n_theta,) array
        Scale of each free parameter: the NLP variable is ``value / typical``.
    p_values : (np,) array
        Values of all parameters; the fixed ones are baked into the functions as constants.
    x_scale : (nx,) array
        State scale: node variables are ``x / x_scale``.
    compile : bool
        Compile the SX interval functions to C (:mod:`trms_id.estimation.compiled`, cached on disk).
    cache : path, optional
        Cache folder of the compiled functions.
    """

    def __init__(self, model: Model, step: ca.Function, output_index: Sequence[int], sqrt_weights: np.ndarray,
                 free_index: Sequence[int], typical: np.ndarray, p_values: np.ndarray, x_scale: np.ndarray,
                 compile: bool = False, cache=None) -> None:
        self.compile = bool(compile)
        self.cache = cache
        self.model = model
        self.step = step
        self.output_index = list(output_index)
        self.sqrt_weights = np.asarray(sqrt_weights, dtype=float)
        self.free_index = list(free_index)
        self.typical = np.asarray(typical, dtype=float)
        self.p_values = np.asarray(p_values, dtype=float)
        self.x_scale = np.asarray(x_scale, dtype=float)
        self.nx = model.nx
        # the step's input: u_k, or [u_k; u_k+1] under a first-order hold (trms_id.integrators)
        self.nu_step = step.size1_in(2)
        self.hold = "foh" if model.nu and self.nu_step == 2 * model.nu else "zoh"
        self.nth = len(self.free_index)
        self.nv = self.nx + self.nth
        self.ny = len(self.output_index)
        # Data-dependent numbers (state scale, output weights, fixed parameter values, parameter scale)
        # enter every function as one runtime input ``c`` instead of constants baked into the graph: the
        # functions then depend only on the model structure and interval length, so a compiled one is
        # reused for other records, weights and starts (see trms_id.estimation.compiled).
        self.constants = np.concatenate([self.x_scale, self.sqrt_weights, self.p_values, self.typical])
        self.nc = self.constants.size
        # SX only if every piece is SX: the RK4 step of an ODE / linear-in-z DAE is.
        self.sym = ca.SX if step.is_a("SXFunction") else ca.MX
        self._cache: dict[tuple[str, int], ca.Function] = {}
        self._graphs: dict[int, tuple] = {}
        self._sample_sens: ca.Function | None = None
        self._zsolve = self._output_algebraics()

    # --- pieces ---------------------------------------------------------------------------
    def _output_algebraics(self) -> ca.Function | None:
        """z(x, u, p) at a sample, consistent with the input held from that sample on."""
        m = self.model
        if not m.is_dae:
            return None
        zexpr = m.explicit_algebraics()
        if zexpr is not None:
            return ca.Function("z_out", [m.x, m.u, m.p], [zexpr])
        # Nonlinear algebraic equations: Newton solve seeded by the integrator's z.
        g = ca.Function("g", [m.z, ca.vertcat(m.x, m.u, m.p)], [m.alg])
        root = ca.rootfinder("z_out_root", "newton", g)
        zg, xs, us, ps = (ca.MX.sym(n, k) for n, k in (("zg", m.nz), ("x", m.nx), ("u", m.nu), ("p", m.np)))
        return ca.Function("z_out", [zg, xs, us, ps], [root(zg, ca.vertcat(xs, us, ps))])

    def _split_constants(self, c):
        """(x_scale, sqrt_weights, p_values, typical) as parts of the symbolic constants input ``c``."""
        nx, ny, npar = self.nx, self.ny, self.p_values.size
        return c[:nx], c[nx:nx + ny], c[nx + ny:nx + ny + npar], c[nx + ny + npar:]

    def _parameters(self, th, c):
        """Full parameter vector: free entries from the scaled NLP variables, the rest from ``c``."""
        _, _, pv, typ = self._split_constants(c)
        entries = [pv[i] for i in range(self.p_values.size)]
        for k, i in enumerate(self.free_index):
            if i < 0:
                continue
            # The NLP sees th = value/typical ~ O(1) whatever the unit (1e-6 N·s² thrust
            # coefficients next to 1e2 N·s/m dampers), which keeps IPOPT's steps and the
            # KKT matrix well scaled.
            entries[i] = th[k] * typ[k]
        return ca.vertcat(*entries) if entries else self.sym(0, 1)

    def _graph(self, length: int):
        """Symbolic inputs (xs, th, U, Y, c) and outputs (xf scaled, e) of one interval."""
        S = self.sym
        m = self.model
        xs = S.sym("xs", self.nx)
        th = S.sym("th", self.nth)
        U = S.sym("U", self.nu_step, length)
        Y = S.sym("Y", self.ny, length)
        c = S.sym("c", self.nc)
        p = self._parameters(th, c)
        scale, sw, _, _ = self._split_constants(c)
        x = xs * scale
        zprev = ca.DM(m.z0) if m.is_dae else ca.DM(0, 1)
        res = []
        for j in range(length):
            u_step = U[:, j]
            u = u_step[:m.nu]  # the sample's own input (outputs, algebraics)
            if self._zsolve is None:
                zj = S(0, 1)
            elif self._zsolve.n_in() == 3:
                zj = self._zsolve(x, u, p)
            else:
                zj = self._zsolve(zprev, x, u, p)
            y = m.f_out(x, zj, u, p)
            res.append(sw * (y[self.output_index] - Y[:, j]))
            # The step's z guess is the previous sample's z, not zj: IDAS's consistent-initial-
            # condition search (IDACalcIC) can fail with a line-search error when handed an
            # already consistent guess. Explicit methods ignore the guess.
            x, _ = self.step(x, zprev, u_step, p)
            zprev = zj
        e = ca.vertcat(*res)
        return xs, th, U, Y, c, x / scale, e

    def _interval(self, length: int):
        """``(xs, th, U, Y, c, xf, e, jac)`` of one interval, built once per length for all functions.

        SX intervals come with their sensitivities ``jac = d[xf; e]/d[xs; th]`` (chained per
        sample); the nominal, residual and Hessian functions use the same expressions, so the
        graph is built once. MX intervals (integrator calls) return ``jac = None``.
        """
        if length not in self._graphs:
            self._graphs[length] = (self._chained_sensitivities(length) if self.sym is ca.SX
                                    else (*self._graph(length), None))
        return self._graphs[length]

    # --- the functions ----------------------------------------------------------------------
    def nominal(self, length: int) -> ca.Function:
        """``interval(xs, th, U, Y, c) -> (xf, phi)`` with phi = 1/2 |e|^2 (``c``: :attr:`constants`)."""
        key = ("nominal", length)
        if key not in self._cache:
            xs, th, U, Y, c, xf, e, _ = self._interval(length)
            self._cache[key] = self.compiled(ca.Function(f"interval_{length}", [xs, th, U, Y, c],
                                                          [xf, 0.5 * ca.sumsqr(e)], ["xs", "th", "U", "Y", "c"],
                                                          ["xf", "phi"]))
        return self._cache[key]

    def compiled(self, f: ca.Function) -> ca.Function:
        """``f`` compiled to C when these functions are compiled (``compile``), else ``f`` itself."""
        if not self.compile:
            return f
        from .compiled import compile_function
        return compile_function(f, self.cache)

    def residuals(self, length: int) -> ca.Function:
        """``interval_res(xs, th, U, Y, c) -> (xf, e)``, e of size ny*L, sample-major (for checks)."""
        key = ("residuals", length)
        if key not in self._cache:
            xs, th, U, Y, c, xf, e, _ = self._interval(length)
            self._cache[key] = ca.Function(f"interval_res_{length}", [xs, th, U, Y, c], [xf, e],
                                           ["xs", "th", "U", "Y", "c"], ["xf", "e"])
        return self._cache[key]

    def gauss_newton(self, length: int) -> ca.Function:
        """``interval_gn(xs, th, U, Y, c) -> (xf, A, Hxx, Hxt, Htt, gx, gt, phi)`` (see module docstring)."""
        key = ("gn", length)
        if key not in self._cache:
            xs, th, U, Y, c, xf, e, jac = self._interval(length)
            if jac is None:
                # One Jacobian of [xf; e] so that both share the sensitivity sweep.
                jac = ca.densify(ca.jacobian(ca.vertcat(xf, e), ca.vertcat(xs, th)))
            nx = self.nx
            A = jac[:nx, :]
            je = jac[nx:, :]
            # Only the needed triangle is requested; SX evaluates just the entries an output uses.
            H = ca.mtimes(je.T, je)
            g = ca.mtimes(je.T, e)
            hxx, hxt, htt = self._blocks(H)
            self._cache[key] = self.compiled(ca.Function(
                f"interval_gn_{length}", [xs, th, U, Y, c],
                [xf, A, hxx, hxt, htt, g[:nx], g[nx:], 0.5 * ca.sumsqr(e)],
                ["xs", "th", "U", "Y", "c"], ["xf", "A", "Hxx", "Hxt", "Htt", "gx", "gt", "phi"]))
        return self._cache[key]

    def _sample_sensitivity(self) -> ca.Function:
        """One sample with forward sensitivities: ``(x, S, th, u, y) -> (x_next, S_next, e, Je)``.

        ``S = dx/dv`` for ``v = [xs; th]``. Differentiating one sample and chaining the small
        Jacobians ``S_next = F_x S + [0, F_th]``, ``Je = E_x S + [0, E_th]`` builds the interval's
        sensitivities about twice as fast as differentiating the whole interval graph, and the
        result has fewer operations (measured on trms.newton, 10 samples: 13 ms vs 25 ms to build,
        24 k vs 41 k instructions), because the products keep the sparsity of each step's Jacobian.
        """
        if self._sample_sens is None:
            m, S_ = self.model, ca.SX
            x = S_.sym("x", self.nx)
            S = S_.sym("S", self.nx, self.nv)
            th = S_.sym("th", self.nth)
            u_step = S_.sym("u", self.nu_step)
            u = u_step[:m.nu]
            yref = S_.sym("y", self.ny)
            c = S_.sym("c", self.nc)
            p = self._parameters(th, c)
            _, sw, _, _ = self._split_constants(c)
            # The SX path is an explicit method (RK4), which ignores the algebraic guess; output
            # algebraics are explicit functions of (x, u, p).
            z = self._zsolve(x, u, p) if self._zsolve is not None else S_(0, 1)
            zguess = ca.DM(m.z0) if m.is_dae else ca.DM(0, 1)
            x_next, _ = self.step(x, zguess, u_step, p)
            e = sw * (m.f_out(x, z, u, p)[self.output_index] - yref)
            local = ca.vertcat(x, th)
            lift = ca.vertcat(S, ca.horzcat(S_(self.nth, self.nx), S_.eye(self.nth)))  # dv_local/dv
            S_next = ca.mtimes(ca.jacobian(x_next, local), lift)
            je = ca.mtimes(ca.jacobian(e, local), lift)
            self._sample_sens = ca.Function("sample_sens", [x, S, th, u_step, yref, c], [x_next, S_next, e, je])
        return self._sample_sens

    def _chained_sensitivities(self, length: int):
        """(xs, th, U, Y, c, xf scaled, e, d[xf; e]/d[xs; th]) of one interval from chained sample sensitivities."""
        f = self._sample_sensitivity()
        S_ = ca.SX
        xs = S_.sym("xs", self.nx)
        th = S_.sym("th", self.nth)
        U = S_.sym("U", self.nu_step, length)
        Y = S_.sym("Y", self.ny, length)
        c = S_.sym("c", self.nc)
        scale = self._split_constants(c)[0]
        x = xs * scale
        S = ca.horzcat(ca.diag(scale), S_(self.nx, self.nth))
        es, jes = [], []
        for j in range(length):
            x, S, e_j, je_j = f(x, S, th, U[:, j], Y[:, j], c)
            es.append(e_j)
            jes.append(je_j)
        inv = 1.0 / scale
        jac = ca.densify(ca.vertcat(ca.mtimes(ca.diag(inv), S), *jes))
        return xs, th, U, Y, c, x * inv, ca.vertcat(*es), jac

    def exact_hessian(self, length: int) -> ca.Function:
        """``interval_hess(xs, th, U, Y, lam, sigma, c) -> (Hxx, Hxt, Htt)``: Hessian of sigma*phi + lam·xf."""
        key = ("exact", length)
        if key not in self._cache:
            xs, th, U, Y, c, xf, e, _ = self._interval(length)
            S = self.sym
            lam = S.sym("lam", self.nx)
            sigma = S.sym("sigma")
            v = ca.vertcat(xs, th)
            lag = sigma * 0.5 * ca.sumsqr(e) + ca.dot(lam, xf)
            H, _ = ca.hessian(lag, v)
            hxx, hxt, htt = self._blocks(ca.densify(H))
            self._cache[key] = self.compiled(ca.Function(
                f"interval_hess_{length}", [xs, th, U, Y, lam, sigma, c], [hxx, hxt, htt],
                ["xs", "th", "U", "Y", "lam", "sigma", "c"], ["Hxx", "Hxt", "Htt"]))
        return self._cache[key]

    def _blocks(self, H):
        nx, nv = self.nx, self.nv
        vec = ca.vec(H)
        rx, cx = triu_pairs(nx)
        rt, ct = triu_pairs(self.nth, nx)
        hxx = vec[(rx + cx * nv).tolist()] if rx.size else self.sym(0, 1)
        htt = vec[(rt + ct * nv).tolist()] if rt.size else self.sym(0, 1)
        hxt = ca.densify(H[:nx, nx:])
        return hxx, hxt, htt
