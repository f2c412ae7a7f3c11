"""Multiple- and single-shooting least-squares NLPs with structured Gauss-Newton / exact derivatives.

Both NLPs are handed to IPOPT through CasADi ``nlpsol`` with Python callbacks that

* evaluate the mapped interval functions of :mod:`trms_id.estimation.intervals` (threaded over the
  shooting intervals) on zero-copy numpy buffers,
* evaluate the derivative function **once per iterate** and serve the objective gradient, the
  constraint Jacobian and the Hessian from that cache (CasADi's generated ``nlp_grad_f``,
  ``nlp_jac_g`` and ``nlp_hess_l`` would each repeat the sensitivity sweep), and
* scatter the per-interval blocks into fixed sparsity patterns computed once at build time.

The objective handed to IPOPT is ``f = sum(phi) / n_res`` (mean of half the squared weighted
residuals): it is O(1) whatever the record length, so IPOPT's absolute tolerances mean the same
for 1 000 and 60 000 samples. The reported cost is ``sum(phi)``.
"""

from __future__ import annotations

import logging
import math
from typing import Sequence

import casadi as ca
import numpy as np

from ..integrators import sample_step_inputs
from ._buffers import BufferCallback, BufferedFunction, ccs_positions
from .experiment import Experiment
from .intervals import IntervalFunctions, triu_pairs

log = logging.getLogger(__name__)

_REDUCED = {"nominal": (1,), "gn": (4, 6, 7), "exact": (2,)}


def interval_split(n: int, interval: int) -> tuple[int, int, int, int]:
    """``(M, K, Kf, R)``: ``n`` samples cut into ``K`` intervals of ``M = min(interval, n)`` samples, ``Kf`` of
    them full and a shorter last one of ``R`` samples (``R = 0`` when every interval is full). The interval
    functions are built (and compiled) once per length, ``M`` and ``R``."""
    m = min(interval, n)
    k = math.ceil(n / m)
    tail = n - (k - 1) * m
    return (m, k, k, 0) if tail == m else (m, k, k - 1, tail)


class ExperimentGrid:
    """One experiment cut into shooting intervals of ``M`` samples (the last one may be shorter).

    Interval ``k`` starts at sample ``k*M`` (its node) and predicts the outputs of samples
    ``k*M .. min((k+1)*M, N) - 1``; its end state is the next node.
    """

    def __init__(self, exp: Experiment, fns: IntervalFunctions, interval: int, threads: int) -> None:
        self.exp = exp
        self.fns = fns
        self.threads = threads
        n = exp.n
        m, self.K, self.Kf, self.R = interval_split(n, interval)
        self.N, self.M = n, m
        self.nx, self.nth, self.nv, self.ny = fns.nx, fns.nth, fns.nv, fns.ny
        self.n_res = n * fns.ny
        self.node_samples = np.arange(self.K) * m
        # per-sample inputs of the step that leaves each sample: u_k, or [u_k; u_k+1] under a first-order hold
        # (the last sample has no successor; its step is never used)
        U = sample_step_inputs(exp.u, fns.hold)
        self._U = ca.DM(np.ascontiguousarray(U.T)) if U.shape[1] else ca.DM(0, n)
        self._Y = ca.DM(np.ascontiguousarray(exp.y.T))
        self._C = ca.DM(fns.constants)  # the interval functions' runtime constants (broadcast over intervals)
        # One MX constant node per array, shared by every function built on this grid: each ``ca.MX(DM)``
        # stores its own copy (inputs and outputs of 10⁶ samples are 32 MB per copy).
        self._mx = (ca.MX(self._U), ca.MX(self._Y), ca.MX(self._C))
        self._funcs: dict[str, BufferedFunction] = {}

    # --- mapped functions over all intervals ---------------------------------------------
    def _map(self, f: ca.Function, n: int) -> ca.Function:
        return f.map(n, "thread", self.threads) if self.threads > 1 and n > 1 else f.map(n)

    def function(self, kind: str) -> BufferedFunction:
        """Buffered ``kind`` ∈ {nominal, gn, exact} over all intervals: (Xs, th[, Lam, sigma]) -> ..."""
        if kind not in self._funcs:
            self._funcs[kind] = BufferedFunction(self._build(kind))
        return self._funcs[kind]

    def _build(self, kind: str) -> ca.Function:
        fns, nx, K, Kf, M, R = self.fns, self.nx, self.K, self.Kf, self.M, self.R
        make = {"nominal": fns.nominal, "gn": fns.gauss_newton, "exact": fns.exact_hessian}[kind]
        Xs = ca.MX.sym("Xs", nx, K)
        th = ca.MX.sym("th", self.nth)
        ins = [Xs, th]
        if kind == "exact":
            lam = ca.MX.sym("Lam", nx, K)
            sigma = ca.MX.sym("sigma")
            ins += [lam, sigma]
        U, Y, C = self._mx
        parts = []
        if Kf:
            args = [Xs[:, :Kf], ca.repmat(th, 1, Kf), U[:, :Kf * M], Y[:, :Kf * M]]
            if kind == "exact":
                args += [lam[:, :Kf], ca.repmat(sigma, 1, Kf)]
            parts.append(self._map(make(M), Kf)(*args, C))
        if R:
            args = [Xs[:, Kf], th, U[:, Kf * M:], Y[:, Kf * M:]]
            if kind == "exact":
                args += [lam[:, Kf], sigma]
            parts.append(make(R)(*args, C))
        outs = []
        for i in range(len(parts[0])):
            if i in _REDUCED[kind]:
                outs.append(sum(ca.sum2(p[i]) for p in parts))
            else:
                outs.append(ca.horzcat(*[p[i] for p in parts]))
        return ca.Function(f"{kind}_intervals", ins, outs)

    def chain(self) -> BufferedFunction:
        """Buffered single-shooting simulation ``(x0s, th) -> (Xs nodes (nx×K), phi)``."""
        if "chain" not in self._funcs:
            fns, nx, Kf, M, R = self.fns, self.nx, self.Kf, self.M, self.R
            x0 = ca.MX.sym("x0s", nx)
            th = ca.MX.sym("th", self.nth)
            U, Y, C = self._mx
            nodes, phi, last = [x0], 0, x0
            if Kf:
                acc = fns.nominal(M).mapaccum("chain", Kf)
                xf, ph = acc(x0, ca.repmat(th, 1, Kf), U[:, :Kf * M], Y[:, :Kf * M], ca.repmat(C, 1, Kf))
                nodes.append(xf)
                phi = phi + ca.sum2(ph)
                last = xf[:, Kf - 1]
            if R:
                _, ph = fns.nominal(R)(last, th, U[:, Kf * M:], Y[:, Kf * M:], C)
                phi = phi + ph
            X = ca.horzcat(*nodes)[:, :self.K]
            self._funcs["chain"] = BufferedFunction(ca.Function("chain", [x0, th], [X, phi]))
        return self._funcs["chain"]

    def symbolic(self, xs, th, chained: bool = False):
        """Reference MX formulation (one call per interval, for verification on small problems).

        ``xs`` is (nx, K) node states (or, with ``chained``, the (nx,) initial state whose
        simulation gives the nodes). Returns (Xf (nx, K), e (ny*N,)).
        """
        xfs, es = [], []
        x = xs if chained else None
        for k in range(self.K):
            L = self.M if k < self.Kf else self.R
            s = k * self.M
            start = x if chained else xs[:, k]
            xf, e = self.fns.residuals(L)(start, th, self._U[:, s:s + L], self._Y[:, s:s + L], self._C)
            xfs.append(xf)
            es.append(e)
            x = xf
        return ca.horzcat(*xfs), ca.vertcat(*es)


class LeastSquaresNLP:
    """Common IPOPT plumbing: cached evaluations and the four buffer callbacks."""

    n: int
    m: int
    n_res: int
    jac_sparsity: ca.Sparsity
    hess_sparsity: ca.Sparsity

    #: Switch from Gauss-Newton to the exact Hessian when the best KKT error of the last
    #: ``STALL_WINDOW`` iterations is not below half the best of the window before. Comparing
    #: window minima ignores the one-iteration jumps of IPOPT's barrier updates.
    STALL_WINDOW = 3

    def __init__(self, hessian: str, exact_fallback: bool = True) -> None:
        self.hessian = hessian
        self.exact_fallback = exact_fallback
        #: a stall counts only while the primal infeasibility is below this
        self.exact_max_infeasibility = math.inf
        #: on a Gauss-Newton stall: "exact" (switch the Hessian), "secant" (single shooting: add a
        #: structured quasi-Newton estimate of the residual curvature) or "stop" (end the solve)
        self.stall_action = "exact"
        self.use_secant = False
        self.stop_requested: int | None = None
        self.use_exact = hessian == "exact"
        self.switched_at: int | None = None
        self._kkt: list[float] = []
        self.last_error: BaseException | None = None
        self.interrupted: BaseException | None = None
        self._nom_w: np.ndarray | None = None
        self._der_w: np.ndarray | None = None
        self.n_eval_nominal = 0
        self.n_eval_derivative = 0

    # --- implemented by subclasses --------------------------------------------------------
    def _nominal(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        raise NotImplementedError

    def _derivatives(self, w: np.ndarray) -> dict:
        raise NotImplementedError

    def _hessian(self, w: np.ndarray, lam_f: float, lam_g: np.ndarray, out: np.ndarray) -> None:
        raise NotImplementedError

    def _jacobian(self, out: np.ndarray) -> None:
        raise NotImplementedError

    def constraint_bounds(self) -> tuple[np.ndarray | float, np.ndarray | float]:
        """(lbg, ubg) of the constraints: equalities (continuity gaps) unless a subclass says otherwise."""
        return 0.0, 0.0

    # --- Hessian choice ------------------------------------------------------------------------
    def reset_hessian(self) -> None:
        """Back to the configured Hessian (called at every start)."""
        self.use_exact = self.hessian == "exact"
        self.switched_at = None
        self.stop_requested = None
        self.use_secant = False
        self._kkt = []
        self._secant_reset()

    def _secant_reset(self) -> None:
        pass

    def observe(self, iteration: int, inf_pr: float, inf_du: float) -> None:
        """Watch IPOPT's progress; act when Gauss-Newton stalls.

        Gauss-Newton neglects the curvature of the residuals and of the continuity constraints
        (weighted by their multipliers). With stiff nonlinearities such as a smoothed Coulomb law
        or a contact that curvature is large near velocity reversals: GN then converges only
        linearly or cycles between two iterates close to the optimum. On a stall while the primal
        infeasibility is below ``exact_max_infeasibility`` the NLP either switches to the exact
        Hessian (``stall_action = "exact"``; several times the cost per iteration), which restores
        quadratic convergence for the last iterations, or asks the solver to stop (``"stop"``) so
        that the caller can finish by single shooting, where the same curvature is that of the
        objective alone.
        """
        self._kkt.append(max(inf_pr, inf_du))
        w = self.STALL_WINDOW
        if self.use_exact or self.use_secant or not self.exact_fallback or self.stop_requested is not None \
                or len(self._kkt) < 2 * w:
            return
        if min(self._kkt[-w:]) > 0.5 * min(self._kkt[-2 * w:-w]) and inf_pr <= self.exact_max_infeasibility:
            if self.stall_action == "stop":
                self.stop_requested = iteration
                log.info("Gauss-Newton stalled at iteration %d (KKT error %.3g, infeasibility %.3g); stopping",
                         iteration, self._kkt[-1], inf_pr)
                return
            self.switched_at = iteration
            if self.stall_action == "secant":
                self.use_secant = True
                log.info("Gauss-Newton stalled at iteration %d (KKT error %.3g); adding a secant estimate of "
                         "the residual curvature", iteration, self._kkt[-1])
                return
            self.use_exact = True
            log.info("Gauss-Newton stalled at iteration %d (KKT error %.3g); using the exact Hessian",
                     iteration, self._kkt[-1])

    # --- caching --------------------------------------------------------------------------
    def nominal(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        """(f, g) at w; f is the normalised objective sum(phi)/n_res."""
        if self._nom_w is None or not np.array_equal(w, self._nom_w):
            self._nom = self._nominal(w)
            self._nom_w = np.array(w, copy=True)
            self.n_eval_nominal += 1
        return self._nom

    def derivatives(self, w: np.ndarray) -> dict:
        if self._der_w is None or not np.array_equal(w, self._der_w):
            self._der = self._derivatives(w)
            self._der_w = np.array(w, copy=True)
            self.n_eval_derivative += 1
        return self._der

    # --- IPOPT callbacks ----------------------------------------------------------------------
    def _guard(self, fun, res):
        if self.interrupted is not None:
            for r in res:
                r[:] = np.nan
            return
        try:
            fun()
        except Exception as exc:  # never let an exception cross into IPOPT: report invalid numbers
            log.warning("estimation callback failed: %s: %s", type(exc).__name__, exc)
            self.last_error = exc
            for r in res:
                r[:] = np.nan
        except BaseException as exc:  # KeyboardInterrupt: stop at the next iteration, re-raise after
            self.interrupted = exc
            for r in res:
                r[:] = np.nan

    def _cb_fg(self, a, r):
        def run():
            f, g = self.nominal(a[0])
            if r[0].size:
                r[0][0] = f
            if r[1].size:
                r[1][:] = g
        self._guard(run, r)

    def _cb_grad(self, a, r):
        def run():
            if r[0].size:
                r[0][0] = self.nominal(a[0])[0]
            if r[1].size:
                r[1][:] = self.derivatives(a[0])["grad"]
        self._guard(run, r)

    def _cb_jac(self, a, r):
        def run():
            if r[0].size:
                r[0][:] = self.nominal(a[0])[1]
            if r[1].size:
                self.derivatives(a[0])
                self._jacobian(r[1])
        self._guard(run, r)

    def _cb_hess(self, a, r):
        def run():
            lam_f = float(a[2][0]) if a[2].size else 1.0
            lam_g = a[3] if a[3].size else np.zeros(self.m)
            self._hessian(a[0], lam_f, lam_g, r[0])
        self._guard(run, r)

    def solver(self, ipopt_options: dict, iteration_callback: ca.Callback | None = None) -> ca.Function:
        """The CasADi IPOPT solver of this NLP (callbacks are kept alive on ``self``)."""
        n, m = self.n, self.m
        d = ca.Sparsity.dense
        self._callbacks = [
            BufferCallback("ls_nlp", [d(n, 1), d(0, 1)], [d(1, 1), d(m, 1)], ["x", "p"], ["f", "g"], self._cb_fg),
            BufferCallback("ls_grad_f", [d(n, 1), d(0, 1)], [d(1, 1), d(n, 1)], ["x", "p"], ["f", "grad_f_x"],
                           self._cb_grad),
            BufferCallback("ls_jac_g", [d(n, 1), d(0, 1)], [d(m, 1), self.jac_sparsity], ["x", "p"],
                           ["g", "jac_g_x"], self._cb_jac),
            BufferCallback("ls_hess_lag", [d(n, 1), d(0, 1), d(1, 1), d(m, 1)], [self.hess_sparsity],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"], self._cb_hess),
        ]
        opts = {
            "grad_f": self._callbacks[1], "jac_g": self._callbacks[2], "hess_lag": self._callbacks[3],
            # Multipliers of the parameter input would need CasADi's own derivative of the callback.
            "calc_lam_p": False, "no_nlp_grad": True, "print_time": False, "verbose_init": False,
            "error_on_fail": False,
            # NaN at an IPOPT trial point is handled by its line search; the result reports failures.
            "show_eval_warnings": False,
        }
        opts.update({f"ipopt.{k}": v for k, v in ipopt_options.items()})
        if iteration_callback is not None:
            opts["iteration_callback"] = iteration_callback
        return ca.nlpsol("trms_id_estimator", "ipopt", self._callbacks[0], opts)


class MultipleShootingNLP(LeastSquaresNLP):
    """Variables ``w = [th; nodes of experiment 1 (nx×K1, column-major); ...]``; gaps as equality constraints."""

    def __init__(self, grids: Sequence[ExperimentGrid], nth: int, hessian: str,
                 exact_fallback: bool = True) -> None:
        super().__init__(hessian, exact_fallback)
        self.grids = list(grids)
        self.nth = nth
        nx = grids[0].nx
        self.nx = nx
        nv = nx + nth
        self.n_res = sum(g.n_res for g in grids)
        self.node_offset, self.gap_offset = [], []
        n, m = nth, 0
        for g in grids:
            self.node_offset.append(n)
            self.gap_offset.append(m)
            n += nx * g.K
            m += nx * (g.K - 1)
        self.n, self.m = n, m

        # --- constraint Jacobian pattern: gap k = xf_k(v_k) - xs_{k+1} ----------------------
        jr, jc, self._jac_parts = [], [], []
        for g, no, go in zip(grids, self.node_offset, self.gap_offset):
            k, c, i = np.meshgrid(np.arange(g.K - 1), np.arange(nv), np.arange(nx), indexing="ij")
            rows = go + k * nx + i
            cols = np.where(c < nx, no + k * nx + c, c - nx)
            start = len(np.concatenate(jr)) if jr else 0
            jr.append(rows.ravel())
            jc.append(cols.ravel())
            ki, ii = np.meshgrid(np.arange(g.K - 1), np.arange(nx), indexing="ij")
            jr.append((go + ki * nx + ii).ravel())
            jc.append((no + (ki + 1) * nx + ii).ravel())
            self._jac_parts.append((start, rows.size, (g.K - 1) * nx))
        jr_all = np.concatenate(jr) if jr else np.zeros(0, np.int64)
        jc_all = np.concatenate(jc) if jc else np.zeros(0, np.int64)
        self.jac_sparsity, self._jac_pos = ccs_positions(m, n, jr_all, jc_all)

        # --- Hessian pattern (upper triangle): theta-theta, then per experiment node blocks ---------
        hr, hc = [], []
        rt, ct = triu_pairs(nth)
        hr.append(rt)
        hc.append(ct)
        self._hess_parts = []
        rx, cx = triu_pairs(nx)
        pos0 = rt.size
        for g, no in zip(grids, self.node_offset):
            k = np.arange(g.K)[:, None]
            hr.append((no + k * nx + rx[None, :]).ravel())
            hc.append((no + k * nx + cx[None, :]).ravel())
            # Hxt output is (nx, nth*K) column-major: entry (a, j) of block k at a + nx*(j + nth*k).
            kk, j, a = np.meshgrid(np.arange(g.K), np.arange(nth), np.arange(nx), indexing="ij")
            hr.append(j.ravel())
            hc.append((no + kk * nx + a).ravel())
            nxx, nxt = g.K * rx.size, g.K * nth * nx
            self._hess_parts.append((pos0, nxx, nxt))
            pos0 += nxx + nxt
        self.hess_sparsity, self._hess_pos = ccs_positions(n, n, np.concatenate(hr), np.concatenate(hc))

    def symbolic(self) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
        """Reference MX NLP ``(w, f, g, r)`` (r: all weighted residuals) for verifying derivatives."""
        w = ca.MX.sym("w", self.n)
        th = w[:self.nth]
        gs, rs = [], []
        for e, g in enumerate(self.grids):
            o = self.node_offset[e]
            Xs = ca.reshape(w[o:o + self.nx * g.K], self.nx, g.K)
            xf, r = g.symbolic(Xs, th)
            rs.append(r)
            gs.append(ca.vec(xf[:, :g.K - 1] - Xs[:, 1:]))
        r = ca.vertcat(*rs)
        return w, 0.5 * ca.sumsqr(r) / self.n_res, ca.vertcat(*gs), r

    # --- layout helpers ------------------------------------------------------------------------
    def nodes(self, w: np.ndarray, e: int) -> np.ndarray:
        """(nx*K,) scaled node states of experiment e (column-major nx×K)."""
        g = self.grids[e]
        o = self.node_offset[e]
        return w[o:o + self.nx * g.K]

    # --- evaluations ------------------------------------------------------------------------
    def _nominal(self, w):
        th = w[:self.nth]
        phi = 0.0
        gaps = np.empty(self.m)
        for e, g in enumerate(self.grids):
            xs = self.nodes(w, e)
            xf, ph = g.function("nominal")(xs, th)
            phi += float(ph[0])
            go, ng = self.gap_offset[e], self.nx * (g.K - 1)
            gaps[go:go + ng] = xf[:ng] - xs[self.nx:]
        return phi / self.n_res, gaps

    def _derivatives(self, w):
        th = w[:self.nth]
        grad = np.zeros(self.n)
        htt = 0.0
        blocks = []
        for e, g in enumerate(self.grids):
            xs = self.nodes(w, e)
            xf, A, hxx, hxt, htt_e, gx, gt, phi = g.function("gn")(xs, th)
            grad[:self.nth] += gt
            o = self.node_offset[e]
            grad[o:o + gx.size] = gx
            htt = htt + htt_e
            blocks.append((A[:self.nx * g.nv * (g.K - 1)].copy(), hxx.copy(), hxt.copy()))
        grad /= self.n_res
        return {"grad": grad, "blocks": blocks, "htt": np.array(htt, copy=True)}

    def _jacobian(self, out):
        vals = out
        for (start, na, ni), (A, _, _) in zip(self._jac_parts, self._der["blocks"]):
            vals[self._jac_pos[start:start + na]] = A
            vals[self._jac_pos[start + na:start + na + ni]] = -1.0

    def _scatter_hessian(self, out, htt, blocks, factor):
        nt = htt.size
        out[self._hess_pos[:nt]] = htt * factor
        for (p0, nxx, nxt), (hxx, hxt) in zip(self._hess_parts, blocks):
            out[self._hess_pos[p0:p0 + nxx]] = hxx * factor
            out[self._hess_pos[p0 + nxx:p0 + nxx + nxt]] = hxt * factor

    def _hessian(self, w, lam_f, lam_g, out):
        if not self.use_exact:
            d = self.derivatives(w)
            self._scatter_hessian(out, d["htt"], [(b[1], b[2]) for b in d["blocks"]], lam_f / self.n_res)
            return
        th = w[:self.nth]
        htt, blocks = 0.0, []
        for e, g in enumerate(self.grids):
            lam = np.zeros(self.nx * g.K)
            go, ng = self.gap_offset[e], self.nx * (g.K - 1)
            lam[:ng] = lam_g[go:go + ng]
            hxx, hxt, htt_e = g.function("exact")(self.nodes(w, e), th, lam, lam_f / self.n_res)
            htt = htt + htt_e
            blocks.append((hxx.copy(), hxt.copy()))
        self._scatter_hessian(out, np.asarray(htt), blocks, 1.0)


class SingleShootingNLP(LeastSquaresNLP):
    """Variables ``w = [th; free x0 entries of experiment 1 (scaled); ...]``.

    Derivatives chain the per-interval sensitivities ``A_k`` (condensing the multiple-shooting
    structure): ``S_{k+1} = A_k [S_k; P]`` with ``S_k = d xs_k / d w_e``. The exact Hessian uses
    the adjoint recursion ``mu_{k-1} = dphi_k/dxs_k + A_k,x^T mu_k`` so that it is the sum of the
    same local Lagrangian Hessians as in multiple shooting.

    With ``state_lower``/``state_upper`` (scaled, ±inf where unbounded) the simulated node states
    ``xs_k[b]`` (k ≥ 1, b a bounded state) are inequality constraints — the single-shooting form of
    the node bounds of multiple shooting. Their Jacobian rows are rows of ``S_k``; their
    multipliers enter the exact Hessian through the same adjoint recursion (``mu_{k-1} +=
    lam_k``), Gauss-Newton ignores their curvature as it ignores the gaps' in multiple shooting.
    """

    def __init__(self, grids: Sequence[ExperimentGrid], nth: int, hessian: str,
                 x0_scaled: Sequence[np.ndarray], free_index: Sequence[Sequence[int]],
                 exact_fallback: bool = True, state_lower: np.ndarray | None = None,
                 state_upper: np.ndarray | None = None) -> None:
        super().__init__(hessian, exact_fallback)
        self.grids = list(grids)
        self.nth = nth
        self.nx = grids[0].nx
        self.n_res = sum(g.n_res for g in grids)
        self.x0_base = [np.array(x, dtype=float) for x in x0_scaled]
        self.free_index = [np.array(f, dtype=np.int64) for f in free_index]
        self.offsets = []
        n = nth
        for f in self.free_index:
            self.offsets.append(n)
            n += f.size
        lo = np.full(self.nx, -np.inf) if state_lower is None else np.asarray(state_lower, dtype=float)
        hi = np.full(self.nx, np.inf) if state_upper is None else np.asarray(state_upper, dtype=float)
        self.bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        nb = self.bounded.size
        # constraint rows: experiment-major, then node k = 1..K-1, then bounded state
        self.con_offset, m = [], 0
        rows, cols = [], []
        for e, g in enumerate(self.grids):
            self.con_offset.append(m)
            nk = (g.K - 1) * nb
            wcols = np.concatenate([np.arange(nth), self.offsets[e] + np.arange(self.free_index[e].size)])
            r, c = np.meshgrid(m + np.arange(nk), wcols, indexing="ij")
            rows.append(r.ravel())
            cols.append(c.ravel())
            m += nk
        self.n, self.m = n, m
        self._lbg = np.tile(lo[self.bounded], m // nb) if nb else np.zeros(0)
        self._ubg = np.tile(hi[self.bounded], m // nb) if nb else np.zeros(0)
        if m:
            self.jac_sparsity, self._jac_pos = ccs_positions(m, n, np.concatenate(rows), np.concatenate(cols))
        else:
            self.jac_sparsity, self._jac_pos = ca.Sparsity(0, n), np.zeros(0, np.int64)
        self.hess_sparsity = ca.Sparsity.upper(n)
        self._triu = triu_pairs(n)
        self._nodes: list[np.ndarray] = []
        self._secant_reset()

    def constraint_bounds(self):
        return self._lbg, self._ubg

    def symbolic(self) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
        """Reference MX NLP ``(w, f, g, r)`` (g: the bounded node states) for verifying derivatives."""
        w = ca.MX.sym("w", self.n)
        th = w[:self.nth]
        rs, gs = [], []
        for e, g in enumerate(self.grids):
            x0 = ca.MX(ca.DM(self.x0_base[e]))
            o = self.offsets[e]
            for k, i in enumerate(self.free_index[e]):
                x0[int(i)] = w[o + k]
            xf, r = g.symbolic(x0, th, chained=True)
            rs.append(r)
            if self.bounded.size and g.K > 1:
                gs.append(ca.vec(xf[self.bounded.tolist(), :g.K - 1]))
        r = ca.vertcat(*rs)
        return w, 0.5 * ca.sumsqr(r) / self.n_res, ca.vertcat(*gs) if gs else ca.MX(0, 1), r

    def x0(self, w: np.ndarray, e: int) -> np.ndarray:
        """(nx,) scaled initial state of experiment e."""
        x = self.x0_base[e].copy()
        o = self.offsets[e]
        x[self.free_index[e]] = w[o:o + self.free_index[e].size]
        return x

    def _nominal(self, w):
        th = w[:self.nth]
        phi = 0.0
        self._nodes = []
        g_out = np.empty(self.m)
        nb = self.bounded.size
        for e, g in enumerate(self.grids):
            xs, ph = g.chain()(self.x0(w, e), th)
            self._nodes.append(xs.copy())
            phi += float(ph[0])
            if nb:
                o = self.con_offset[e]
                g_out[o:o + (g.K - 1) * nb] = xs.reshape(g.K, self.nx)[1:, self.bounded].ravel()
        return phi / self.n_res, g_out

    def _sensitivities(self, w, nodes=None):
        """Per experiment: nodes, S stack (K, nx, nw_e), GN outputs."""
        if nodes is None:
            self.nominal(w)
            nodes = self._nodes
        th = w[:self.nth]
        out = []
        nx, nth = self.nx, self.nth
        for e, g in enumerate(self.grids):
            xs = nodes[e]
            _, A, hxx, hxt, htt, gx, gt, phi = g.function("gn")(xs, th)
            K, nv = g.K, g.nv
            A3 = A.reshape(K, nv, nx)          # A3[k, c, i] = dxf_k[i] / dv_k[c]
            nf = self.free_index[e].size
            S = np.zeros((K, nx, nth + nf))
            S[0][self.free_index[e], nth + np.arange(nf)] = 1.0
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging free run: inf/NaN, IPOPT backs off
                for k in range(K - 1):
                    ak = A3[k]
                    S[k + 1] = ak[:nx].T @ S[k]
                    S[k + 1][:, :nth] += ak[nx:].T
            out.append({"A3": A3, "S": S, "hxx": hxx.copy(), "hxt": hxt.copy(), "htt": htt.copy(),
                        "gx": gx.copy(), "gt": gt.copy(), "phi": float(phi[0]), "xs": xs})
        return out

    def _condense(self, sens, blocks=None):
        """Gauss-Newton (or given local Hessian blocks) reduced to w: (H (n×n), grad (n,)), unnormalised."""
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging free run gives inf/NaN blocks
            return self._condense_blocks(sens, blocks)

    def _condense_blocks(self, sens, blocks):
        n, nx, nth = self.n, self.nx, self.nth
        H = np.zeros((n, n))
        grad = np.zeros(n)
        rx, cx = triu_pairs(nx)
        rt, ct = triu_pairs(nth)
        for e, s in enumerate(sens):
            S = s["S"]
            K = S.shape[0]
            hxx, hxt, htt = (s["hxx"], s["hxt"], s["htt"]) if blocks is None else blocks[e]
            Hxx = np.zeros((K, nx, nx))
            tri = hxx.reshape(K, rx.size)
            Hxx[:, rx, cx] = tri
            Hxx[:, cx, rx] = tri
            Hxt = hxt.reshape(K, nth, nx).transpose(0, 2, 1)
            Htt = np.zeros((nth, nth))
            Htt[rt, ct] = htt
            Htt[ct, rt] = htt
            He = np.tensordot(S, np.matmul(Hxx, S), axes=([0, 1], [0, 1]))
            t2 = np.tensordot(S, Hxt, axes=([0, 1], [0, 1]))
            He[:, :nth] += t2
            He[:nth, :] += t2.T
            He[:nth, :nth] += Htt
            ge = np.tensordot(S, s["gx"].reshape(K, nx), axes=([0, 1], [0, 1]))
            ge[:nth] += s["gt"]
            idx = np.concatenate([np.arange(nth), self.offsets[e] + np.arange(self.free_index[e].size)])
            H[np.ix_(idx, idx)] += He
            grad[idx] += ge
        return H, grad

    def _derivatives(self, w):
        sens = self._sensitivities(w)
        H, grad = self._condense(sens)
        return {"grad": grad / self.n_res, "H": H, "sens": sens}

    def _jacobian(self, out):
        nb = self.bounded.size
        if not nb:
            return
        vals = []
        for e, s in enumerate(self._der["sens"]):
            # rows xs_k[b] for k >= 1: S[k][b, :] (dense over theta and this experiment's x0 entries)
            vals.append(s["S"][1:, self.bounded, :].reshape(-1))
        out[self._jac_pos] = np.concatenate(vals)

    def _secant_reset(self) -> None:
        self._S = np.zeros((self.n, self.n))
        self._secant_prev: tuple[np.ndarray, np.ndarray] | None = None

    def _secant(self, w: np.ndarray, d: dict) -> np.ndarray:
        """Structured quasi-Newton estimate of the residual curvature ``S ≈ Σ r_i ∇²r_i`` (unnormalised).

        Gauss-Newton keeps ``JᵀJ`` exact and drops ``S``; on large-residual problems (real data with
        model error) it then converges only linearly. ``S`` is learnt from successive iterates with the
        structured secant condition ``S s = y - JᵀJ s``, ``y = ∇f₊ - ∇f`` (the gradient change not
        explained by ``JᵀJ``), by symmetric rank-one updates with NL2SOL's sizing (Dennis, Gay &
        Welsch 1981): at the cost of one Gauss-Newton iteration, not of an exact Hessian.
        """
        grad = d["grad"] * self.n_res
        prev = self._secant_prev
        if prev is not None and not np.array_equal(prev[0], w):
            step = w - prev[0]
            y = grad - prev[1] - d["H"] @ step
            sSs = float(step @ self._S @ step)
            if sSs > 0:
                self._S *= min(1.0, abs(float(step @ y)) / sSs)
            v = y - self._S @ step
            den = float(v @ step)
            if abs(den) > 1e-8 * np.linalg.norm(v) * np.linalg.norm(step):
                self._S += np.outer(v, v) / den
        self._secant_prev = (np.array(w, copy=True), grad.copy())
        return self._S

    def _hessian(self, w, lam_f, lam_g, out):
        d = self.derivatives(w)
        sigma = lam_f / self.n_res
        if self.use_secant:
            H = (d["H"] + self._secant(w, d)) * sigma
        elif not self.use_exact:
            H = d["H"] * sigma
        else:
            th = w[:self.nth]
            nx, nb = self.nx, self.bounded.size
            blocks = []
            for e, (g, s) in enumerate(zip(self.grids, d["sens"])):
                K = g.K
                # adjoint of the node states: objective (weighted by sigma) plus the multipliers of the
                # node-state bound constraints, which act on xs_k like an extra node gradient
                gx = sigma * s["gx"].reshape(K, nx)
                if nb:
                    o = self.con_offset[e]
                    gx[1:, self.bounded] += lam_g[o:o + (K - 1) * nb].reshape(K - 1, nb)
                mu = np.zeros((K, nx))
                for k in range(K - 1, 0, -1):
                    mu[k - 1] = gx[k] + s["A3"][k][:nx] @ mu[k]
                hxx, hxt, htt = g.function("exact")(s["xs"], th, mu.ravel(), sigma)
                blocks.append((hxx.copy(), hxt.copy(), htt.copy()))
            H, _ = self._condense(d["sens"], blocks)
        r, c = self._triu
        out[:] = H[r, c]

    def fisher(self, w: np.ndarray, nodes: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """Unnormalised Gauss-Newton matrix J^T J, gradient J^T r and SSR = |r|^2 at w (scaled variables).

        ``nodes`` (per experiment, scaled node states nx*K column-major) may give the free-run
        trajectory when it is already known (e.g. from :func:`~trms_id.estimation.free_run`),
        which saves the sequential simulation.
        """
        sens = self._sensitivities(w, nodes)
        H, grad = self._condense(sens)
        ssr = 2.0 * sum(s["phi"] for s in sens)
        return H, grad, ssr
