"""The estimation problem: validation, NLP build (multiple or single shooting), IPOPT solve and analysis."""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import replace
from typing import Callable, Mapping, Sequence

import casadi as ca
import numpy as np
from scipy import stats

from ..errors import EstimationError, ModelError
from ..integrators import MAX_SUBSTEPS, RK4_REAL_LIMIT, STIFF_LAM_H, stiffest_mode, transition
from ..models.base import Model
from ..params import ParameterSet
from ..simulation import simulate_from_states, simulate_states
from .bootstrap import refit_draws
from .. import interrupts
from .diagnostics import (diagnose, diverged, ljung_box_p, output_baselines, record_findings,
                          starts_at_best, step_findings)
from .experiment import Experiment
from .freerun import free_run, metrics
from .intervals import IntervalFunctions
from .options import EstimationOptions, effective_shooting_interval, resolve_state_bounds
from .progress import IterationInfo, IterationRecorder
from .result import EstimationResult, ExperimentFit, ParameterEstimate, PhaseRecord, StartRecord
from .scores import sample_scores
from .shooting import ExperimentGrid, MultipleShootingNLP, SingleShootingNLP
from .uncertainty import Entry, Uncertainty, analyse, not_assessed, score_meat, with_covariance

log = logging.getLogger(__name__)

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class EstimationProblem:
    """Weighted output-error least squares over one or more experiments sharing the model parameters.

    Parameters
    ----------
    model : Model
        The model to fit.
    experiments : Experiment or sequence of Experiment
        The data; every experiment gets its own (optionally estimated) initial state.
    parameters : ParameterSet or mapping name -> initial value, optional
        Initial guesses, bounds and which parameters are free (``vary``); names not given take
        the model defaults. Defaults to ``model.parameters``.
    options : EstimationOptions, optional
    per_experiment : sequence of str, optional
        Free parameters estimated separately for every experiment (an offset, a rig-temperature
        dependent friction, ...); the other free parameters are shared. Their values, standard
        errors and intervals are in ``ExperimentFit.parameters`` (names ``name[experiment]``,
        also in the covariance and identifiability report); ``result.parameters`` holds their
        mean over the experiments.
    judge_step : bool
        Judge the fit at half the RK4 step too (the ``step_dependent`` finding; one more free run per
        experiment). Off for the fits whose diagnostics nobody reads: held-out initial-state fits and
        bootstrap refits.

    With no free parameter but free initial states the problem is an initial-state-only fit
    (used to start held-out experiments from estimated states).

    The constructor only stores and validates; :meth:`build` creates the CasADi functions and the
    IPOPT solver (timed separately), :meth:`solve` runs it.
    """

    def __init__(self, model: Model, experiments: Experiment | Sequence[Experiment],
                 parameters: ParameterSet | Mapping[str, float] | None = None,
                 options: EstimationOptions | None = None, per_experiment: Sequence[str] = (),
                 judge_step: bool = True) -> None:
        self.judge_step = bool(judge_step)
        if not isinstance(model, Model):
            raise EstimationError(f"model must be a trms_id Model, got {type(model).__name__}")
        self.model = model
        if isinstance(experiments, Experiment):
            experiments = (experiments,)
        try:
            self.experiments = tuple(experiments)
        except TypeError:
            raise EstimationError("experiments must be an Experiment or a sequence of them") from None
        self.options = EstimationOptions() if options is None else options
        self.parameters = self._resolve_parameters(parameters)
        if isinstance(per_experiment, str):
            per_experiment = (per_experiment,)
        self.per_experiment = tuple(per_experiment)
        self._validate()
        self._interval = effective_shooting_interval(self.options, sum(e.n for e in self.experiments))
        if self.options.method == "multiple_shooting" and self._interval > self.options.shooting_interval:
            log.info("shooting interval %d samples (configured %d): %d samples would give more than max_nodes = %d "
                     "nodes", self._interval, self.options.shooting_interval,
                     sum(e.n for e in self.experiments), self.options.max_nodes)
        self._built = False
        self._rate_cache: dict[tuple[str, int], np.ndarray] = {}
        self._measured_cache: dict[tuple[str, ...], tuple] = {}
        self.wall_time_build = math.nan
        self.wall_time_init = math.nan

    # --- validation ---------------------------------------------------------------------------
    def _resolve_parameters(self, parameters) -> ParameterSet:
        base = self.model.parameters
        if parameters is None:
            return base
        if isinstance(parameters, ParameterSet):
            unknown = [p.name for p in parameters if p.name not in base]
            if unknown:
                raise EstimationError(f"parameters: model {self.model.name} has no parameter {unknown[0]!r} "
                                      f"(parameters: {', '.join(base.names)})")
            given = {p.name: p for p in parameters}
            return ParameterSet(tuple(given.get(p.name, p) for p in base))
        if isinstance(parameters, Mapping):
            unknown = [k for k in parameters if k not in base]
            if unknown:
                raise EstimationError(f"parameters: model {self.model.name} has no parameter {unknown[0]!r} "
                                      f"(parameters: {', '.join(base.names)})")
            try:
                return base.with_values(parameters)
            except ModelError as exc:
                raise EstimationError(f"parameters: {exc}") from None
        raise EstimationError(f"parameters must be a ParameterSet or a mapping, got {type(parameters).__name__}")

    def _validate(self) -> None:
        m, opts = self.model, self.options
        if not isinstance(opts, EstimationOptions):
            raise EstimationError(f"options must be EstimationOptions, got {type(opts).__name__}")
        if not self.experiments:
            raise EstimationError("experiments: at least one experiment is needed")
        names = set()
        for k, exp in enumerate(self.experiments):
            if not isinstance(exp, Experiment):
                raise EstimationError(f"experiments[{k}] must be an Experiment, got {type(exp).__name__}")
            if exp.name in names:
                raise EstimationError(f"experiments[{k}]: experiment name {exp.name!r} used twice")
            names.add(exp.name)
            exp.check_against(m)
        for name in self.per_experiment:
            if name not in self.parameters:
                raise EstimationError(f"per_experiment.{name}: model {m.name} has no parameter {name!r}")
            if not self.parameters[name].vary:
                raise EstimationError(f"per_experiment.{name}: parameter is fixed (vary=False); only a free "
                                      "parameter can be estimated per experiment")
        if len(set(self.per_experiment)) != len(self.per_experiment):
            raise EstimationError("per_experiment: a parameter is named twice")
        if not self.parameters.free() and not any(exp.free_states(m) for exp in self.experiments):
            raise EstimationError(f"parameters: no free parameter (vary=True) among {', '.join(self.parameters.names)} "
                                  "and no estimated initial state")
        for p in self.parameters:
            if not (p.lower <= p.value <= p.upper) or not math.isfinite(p.value):
                raise EstimationError(f"parameters.{p.name}: initial value {p.value:g} outside its bounds "
                                      f"[{p.lower:g}, {p.upper:g}]")
            if p.vary and not p.lower < p.upper:
                raise EstimationError(f"parameters.{p.name}: free parameter has lower == upper; set vary=False")
        measured = {o for exp in self.experiments for o in exp.outputs}
        for field_name in ("output_weights", "noise_sigma"):
            for k in getattr(opts, field_name):
                if k not in measured:
                    raise EstimationError(f"options.{field_name}.{k}: not a measured output "
                                          f"(measured: {', '.join(sorted(measured))})")

    # --- set-up ---------------------------------------------------------------------------------
    def _weights(self) -> dict[str, float]:
        opts = self.options
        out = {}
        for o in sorted({o for exp in self.experiments for o in exp.outputs}):
            if o in opts.output_weights:
                out[o] = opts.output_weights[o]
            elif o in opts.noise_sigma:
                out[o] = 1.0 / opts.noise_sigma[o] ** 2
            else:
                # Default: normalise each output by its spread so outputs in different units
                # (rad, m, rad/s) contribute comparably; pooled over the experiments measuring it.
                ys = np.concatenate([exp.y[:, exp.outputs.index(o)] for exp in self.experiments if o in exp.outputs])
                var = float(np.var(ys))
                out[o] = 1.0 / var if var > 0 else 1.0
        return out

    def output_weights(self) -> dict[str, float]:
        """Weight (1/unit²) of each measured output's squared residual, as the problem uses it."""
        return dict(self._weights())

    def _measured_states(self, exp: Experiment) -> tuple[list[tuple[int, int, float, float]],
                                                          list[tuple[int, int, float]]]:
        """States the data measure, for node initialisation.

        Returns ``direct``: (state i, y column j, a, b) for outputs ``y = a·x_i + b`` (a, b may
        depend on parameters: evaluated at the initial guess), and ``rates``: (state d, column j,
        a) where ``dx_i/dt = x_d`` for a measured ``x_i``, so ``x_d ≈ (dy/dt)/a``.
        """
        key = exp.outputs
        if key in self._measured_cache:
            return self._measured_cache[key]
        m = self.model
        direct: list[tuple[int, int, float, float]] = []
        claimed: set[int] = set()
        for j, o in enumerate(exp.outputs):
            yo = m.y[m.output_names.index(o)]
            if m.nz and ca.depends_on(yo, m.z) or m.nu and ca.depends_on(yo, m.u):
                continue
            jac = ca.jacobian(yo, m.x)
            cols = [c for c in range(m.nx) if not jac[0, c].is_zero()]
            if len(cols) != 1 or cols[0] in claimed or ca.depends_on(jac[0, cols[0]], m.x):
                continue
            coef = ca.Function("affine", [m.p], [jac[0, cols[0]], ca.substitute(yo, m.x, ca.SX.zeros(m.nx))])
            a_, b_ = (float(v) for v in coef(self.parameters.values))
            if a_ != 0.0 and math.isfinite(a_) and math.isfinite(b_):
                direct.append((cols[0], j, a_, b_))
                claimed.add(cols[0])
        rates = []
        for i, j, a_, _ in direct:
            for d in range(m.nx):
                if d not in claimed and ca.is_equal(m.ode[i], m.x[d]):
                    rates.append((d, j, a_))
                    claimed.add(d)
        self._measured_cache[key] = (direct, rates)
        return direct, rates

    def _x0_guess(self, exp: Experiment) -> np.ndarray:
        """Initial state: given values, else (``init_nodes="data"``) the first measured sample, else defaults.

        Projected into the state bounds (a noisy first sample of a level at 0 may read -1 mm).
        """
        m = self.model
        x0 = exp.initial_state(m)
        if self.options.init_nodes == "data":
            free = set(exp.free_states(m))
            direct, rates = self._measured_states(exp)
            for i, j, a_, b_ in direct:
                if m.state_names[i] in free and m.state_names[i] not in exp.x0:
                    x0[i] = (exp.y[0, j] - b_) / a_
            for d, j, a_ in rates:
                if m.state_names[d] in free and m.state_names[d] not in exp.x0:
                    x0[d] = self._rate(exp, j)[0] / a_
        clipped = np.clip(x0, self._x_lower, self._x_upper)
        for i in np.flatnonzero(clipped != x0):
            name = m.state_names[i]
            how = "estimated, start" if name in exp.free_states(m) else "fixed"
            log.warning("experiment %s: initial %s (%s) = %g lies outside the state bounds [%g, %g]; "
                        "projected to %g", exp.name, name, how, x0[i], self._x_lower[i], self._x_upper[i],
                        clipped[i])
        return clipped

    def _rate(self, exp: Experiment, column: int) -> np.ndarray:
        """Rate of a measured output for node initialisation (see :func:`smoothed_rate`)."""
        key = (exp.name, column)
        if key not in self._rate_cache:
            self._rate_cache[key] = smoothed_rate(exp.y[:, column], exp.dt,
                                                  max(1, self._interval // 2))
        return self._rate_cache[key]

    def _simulated_states(self, exp: Experiment, p_full: np.ndarray, x0: np.ndarray) -> np.ndarray | None:
        """(N, nx) free run of the model from ``x0`` with ``p_full``, or None when it fails."""
        try:
            return simulate_states(self.model, exp.t, exp.u, p_full, x0, exp.integrator(self.options.integrator))
        except (ModelError, RuntimeError) as exc:
            log.info("initial simulation of %s failed (%s); nodes start at x0", exp.name, exc)
            return None

    def _trajectory(self, exp: Experiment, p_full: np.ndarray, x0: np.ndarray,
                    simulated: np.ndarray | None = None) -> np.ndarray:
        """(N, nx) state guess: data where states are measured, else a simulation from the guess
        (``simulated``: that simulation, already run)."""
        X = self._simulated_states(exp, p_full, x0) if simulated is None else simulated
        if X is None:
            X = np.tile(x0, (exp.n, 1))
        X = np.where(np.isfinite(X), X, x0[None, :])  # a copy: ``simulated`` is kept as it is
        if self.options.init_nodes == "data":
            direct, rates = self._measured_states(exp)
            for i, j, a_, b_ in direct:
                X[:, i] = (exp.y[:, j] - b_) / a_
            for d, j, a_ in rates:
                X[:, d] = self._rate(exp, j) / a_
        outside = (X < self._x_lower) | (X > self._x_upper)
        if outside.any():
            cols = np.flatnonzero(outside.any(axis=0))
            log.info("experiment %s: node guesses of %s outside their state bounds (%d samples) projected "
                     "into them", exp.name, ", ".join(self.model.state_names[i] for i in cols), int(outside.sum()))
            X = np.clip(X, self._x_lower, self._x_upper)
        return X

    def build(self) -> None:
        """Create the interval functions, the NLP and the IPOPT solver (once)."""
        if self._built:
            return
        t0 = time.perf_counter()
        m, opts = self.model, self.options
        P = self.parameters
        # NLP parameter variables: the shared free parameters, then one copy of every
        # per-experiment parameter for each experiment (experiment-major). Each entry records the
        # model parameter index and the experiment it belongs to (None: shared).
        shared = [i for i, p in enumerate(P) if p.vary and p.name not in self.per_experiment]
        own = [P.names.index(n) for n in self.per_experiment]
        self._theta_owner: list[int | None] = [None] * len(shared) + [e for e in range(len(self.experiments))
                                                                      for _ in own]
        self._free = shared + own * len(self.experiments)
        self._free_params = [P.items[i] for i in self._free]
        self._theta_labels = [p.name if e is None else f"{p.name}[{self.experiments[e].name}]"
                              for p, e in zip(self._free_params, self._theta_owner)]
        # Free parameters enter the NLP as value/typical (see Parameter.typical): O(1) variables.
        self._typical = np.array([p.typical for p in self._free_params])
        self._weights_by_output = self._weights()
        self._x_lower, self._x_upper = resolve_state_bounds(m, opts.state_bounds)
        self._x0_guesses = [self._x0_guess(exp) for exp in self.experiments]
        # The starting model's free runs: node guesses now, the "no better than the start" baseline of
        # the analysis later (one simulation of a long record instead of two).
        self._start_states = [self._simulated_states(exp, P.values, x0)
                              for exp, x0 in zip(self.experiments, self._x0_guesses)]
        self._trajectories = [self._trajectory(exp, P.values, x0, X)
                              for exp, x0, X in zip(self.experiments, self._x0_guesses, self._start_states)]
        allx = np.vstack(self._trajectories)
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging start: the scale falls back to 1
            rms = np.sqrt(np.mean(allx ** 2, axis=0))
        # Node states enter as x/x_scale with x_scale the RMS of the initial trajectory, so that
        # angles (0.1 rad), rotor speeds (100 rad/s) and positions (mm) are all O(1) variables.
        self._x_scale = np.where(np.isfinite(rms) & (rms > 0), rms, 1.0)
        # The initial simulation is numerical work (it is repeated for every multistart); the rest of
        # build() is graph construction: symbolic functions, NLP sparsity and the solver.
        t_graph = time.perf_counter()
        self.wall_time_init = t_graph - t0
        steps: dict[tuple[float, str], ca.Function] = {}
        fns: dict[tuple, IntervalFunctions] = {}
        grids = []
        for e, exp in enumerate(self.experiments):
            h = exp.dt
            integ = exp.integrator(opts.integrator)
            key_h = (round(h, 15), integ.hold)
            if key_h not in steps:
                steps[key_h] = transition(m, h, integ)
            # Per-experiment parameters: the variables of other experiments do not enter (-1), so
            # each experiment needs its own interval functions.
            free_e = self._theta_index(e)
            key = (key_h, exp.outputs, e if self.per_experiment else None)
            if key not in fns:
                out_idx = [m.output_names.index(o) for o in exp.outputs]
                sw = np.sqrt([self._weights_by_output[o] for o in exp.outputs])
                fns[key] = IntervalFunctions(m, steps[key_h], out_idx, sw, free_e, self._typical,
                                             P.values, self._x_scale, opts.compile, opts.compile_cache)
            grids.append(ExperimentGrid(exp, fns[key], self._interval, opts.threads))
        self._grids = grids
        nth = len(self._free)
        self._x0_free_idx = [np.array([m.state_names.index(s) for s in exp.free_states(m)], dtype=np.int64)
                             for exp in self.experiments]
        if opts.method == "multiple_shooting":
            self._nlp = MultipleShootingNLP(grids, nth, opts.hessian, opts.exact_fallback)
            self._nlp.exact_max_infeasibility = opts.exact_max_gap
            if opts.fallback and opts.on_stall == "single_shooting":
                self._nlp.stall_action = "stop"
        else:
            self._nlp = self._single_shooting(opts.hessian, opts.exact_fallback)
        self._ss_analysis = self._nlp if isinstance(self._nlp, SingleShootingNLP) else None
        kinds = ["nominal", "gn"] + (["exact"] if opts.hessian == "exact" else [])
        for g in grids:
            for kind in kinds:
                g.function(kind)
            if opts.method == "single_shooting":
                g.chain()
        self._recorder = IterationRecorder(self._nlp.n, self._nlp.m, float(self._nlp.n_res))
        # A small initial barrier parameter: the only inequalities are parameter bounds, rarely
        # active at the optimum, so IPOPT's default mu_init = 0.1 spends iterations on barrier
        # subproblems far from the least-squares solution (measured: about 30 % fewer iterations
        # over the test problems, 3x fewer on a 2-DOF rig). Overridable via ipopt_options.
        ipopt = {"tol": opts.tol, "max_iter": opts.max_iter, "linear_solver": opts.linear_solver,
                 "print_level": 0, "sb": "yes", "mu_init": 1e-5, **dict(opts.ipopt_options)}
        self._ipopt = ipopt
        self._alt = None
        try:
            self._solver = self._nlp.solver(ipopt, self._recorder)
        except RuntimeError as exc:
            raise EstimationError(f"options: IPOPT solver could not be created: {exc}") from None
        self._built = True
        self.wall_time_build = time.perf_counter() - t_graph

    def _theta_index(self, e: int) -> list[int]:
        """Model parameter index set by each NLP parameter variable in experiment e (-1: not used there)."""
        return [i if owner is None or owner == e else -1 for i, owner in zip(self._free, self._theta_owner)]

    def _p_experiment(self, theta: np.ndarray, e: int) -> np.ndarray:
        """Full model parameter vector of experiment e for NLP parameter values theta (physical units)."""
        p_full = self.parameters.values.copy()
        for i, v in zip(self._theta_index(e), theta):
            if i >= 0:
                p_full[i] = v
        return p_full

    def _single_shooting(self, hessian: str, exact_fallback: bool = False,
                         bounds: bool = True) -> SingleShootingNLP:
        x0s = [x0 / self._x_scale for x0 in self._x0_guesses]
        lo, hi = (self._x_lower / self._x_scale, self._x_upper / self._x_scale) if bounds else (None, None)
        nlp = SingleShootingNLP(self._grids, len(self._free), hessian, x0s, self._x0_free_idx, exact_fallback,
                                lo, hi)
        nlp.stall_action = "secant" if self.options.curvature == "secant" else "exact"
        return nlp

    # --- start points -------------------------------------------------------------------------------
    def _starts(self) -> list[np.ndarray]:
        """The initial guess, then draws inside the bounds: log-uniform within a decade either side
        for positive parameters, uniform within ±2 typical magnitudes otherwise."""
        opts = self.options
        rng = np.random.default_rng(opts.seed)
        starts = [np.array([p.value for p in self._free_params])]
        for _ in range(opts.multistart - 1):
            th = []
            for p in self._free_params:
                if p.lower >= 0 and p.value > 0:
                    a = max(p.lower, p.value / 10) if p.lower > 0 else p.value / 10
                    b = min(p.upper, p.value * 10)
                    th.append(float(np.exp(rng.uniform(np.log(a), np.log(b)))))
                else:
                    a = max(p.lower, p.value - 2 * p.typical)
                    b = min(p.upper, p.value + 2 * p.typical)
                    th.append(float(rng.uniform(a, b)))
            starts.append(np.array(th))
        return starts

    def _initial_point(self, nlp, theta: np.ndarray, first: bool, nodes: Sequence[np.ndarray] | None = None,
                       x0s: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w0, lbw, ubw) of ``nlp`` at parameters ``theta`` (physical units).

        Multiple shooting: nodes from the data and a simulation (the stored one for the first start),
        from ``x0s`` (physical) when given. Single shooting: initial states from the guesses, or the
        first of the scaled ``nodes`` (a multiple-shooting estimate) when given.
        """
        nth = len(self._free)
        th_s = theta / self._typical
        lbw = np.full(nlp.n, -np.inf)
        ubw = np.full(nlp.n, np.inf)
        lbw[:nth] = [p.lower / t for p, t in zip(self._free_params, self._typical)]
        ubw[:nth] = [p.upper / t for p, t in zip(self._free_params, self._typical)]
        w0 = np.zeros(nlp.n)
        w0[:nth] = th_s
        lo_s, hi_s = self._x_lower / self._x_scale, self._x_upper / self._x_scale
        if isinstance(nlp, MultipleShootingNLP):
            for e, (exp, g) in enumerate(zip(self.experiments, self._grids)):
                x0_e = self._x0_guesses[e] if x0s is None else np.clip(x0s[e], self._x_lower, self._x_upper)
                X = (self._trajectories[e] if first else
                     self._trajectory(exp, self._p_experiment(theta, e), x0_e))
                node_vals = (X[g.node_samples] / self._x_scale).copy()
                fixed = np.setdiff1d(np.arange(self.model.nx), self._x0_free_idx[e])
                x0_fixed = self._x0_guesses[e] / self._x_scale
                node_vals[0] = x0_e / self._x_scale
                node_vals[0, fixed] = x0_fixed[fixed]
                o = nlp.node_offset[e]
                w0[o:o + node_vals.size] = node_vals.ravel()
                # physical state bounds at every node (column-major nx×K: state fastest)
                lbw[o:o + node_vals.size] = np.tile(lo_s, g.K)
                ubw[o:o + node_vals.size] = np.tile(hi_s, g.K)
                lbw[o + fixed] = x0_fixed[fixed]
                ubw[o + fixed] = x0_fixed[fixed]
        else:
            for e in range(len(self.experiments)):
                o, idx = nlp.offsets[e], self._x0_free_idx[e]
                x0_e = (self._x0_guesses[e] / self._x_scale) if nodes is None else nodes[e][:self.model.nx]
                w0[o:o + idx.size] = x0_e[idx]
                lbw[o:o + idx.size] = lo_s[idx]
                ubw[o:o + idx.size] = hi_s[idx]
        # IPOPT needs a start inside the bounds; a guess exactly on a bound is pushed in by IPOPT.
        return np.clip(w0, lbw, ubw), lbw, ubw

    # --- solve --------------------------------------------------------------------------------------
    def solve(self, progress: Callable[[IterationInfo], object] | None = None) -> EstimationResult:
        """Run the solve strategy from every start, keep the best, and analyse it.

        From each start IPOPT solves the configured formulation. If that fails (iteration limit,
        restoration failure, evaluation errors) and ``options.fallback`` is on, the other shooting
        method continues from its estimate — single shooting refines a multiple-shooting estimate
        whose continuity gaps would not close (stiff contacts, stick-slip), multiple shooting
        restarts a single-shooting fit whose free run ran away — and its answer is kept when it
        converged or reached a lower free-run cost (``StartRecord.phases`` records both).

        A solver failure gives a result with ``success=False``; only set-up errors raise.
        """
        self.build()
        t0 = time.perf_counter()
        records, sols = [], []
        for s, theta in enumerate(self._starts()):
            ts = time.perf_counter()
            w, message, history, phases = self._solve_start(s, theta, progress, ts)
            final = [ph for ph in phases if ph.accepted][-1]
            records.append(StartRecord(s, {n: float(v) for n, v in zip(self._theta_labels, theta)},
                                       float(final.cost), final.success, final.status,
                                       sum(ph.iterations for ph in phases), time.perf_counter() - ts,
                                       tuple(phases)))
            sols.append((w, message, history))
        best = self._best_start(records)
        t_solve = time.perf_counter() - t0
        w, message, history = sols[best]
        at_best = starts_at_best(records, records[best].cost)
        if len(records) > 1:
            message += f"; best of {len(records)} starts (start {best}; {at_best} reached its cost within 1e-6)"
        result = self._analyse(w, records, best, message, history, t_solve)
        return dataclasses.replace(result, n_starts_at_best=at_best, best_start=best)

    def _solve_start(self, s: int, theta: np.ndarray, progress, ts: float):
        """(w in the configured layout, message, history, phases) of one start."""
        nlp, solver, rec = self._nlp, self._solver, self._recorder
        multiple = isinstance(nlp, MultipleShootingNLP)
        w0, lbw, ubw = self._initial_point(nlp, theta, first=(s == 0))
        w, status, iters, success, message = self._run_ipopt(nlp, solver, rec, w0, lbw, ubw, s, progress, 0, ts)
        cost = self._cost(nlp, w)
        success = success and math.isfinite(cost)
        phases = [PhaseRecord(self.options.method, status, iters, cost, success, time.perf_counter() - ts)]
        history = tuple(rec.history)
        if success or not self.options.fallback or self.options.max_iter == 0:
            return w, message, history, phases
        # --- fallback: the other shooting method continues from this estimate ---------------------
        t_alt = time.perf_counter()
        alt, alt_solver, alt_rec = self._alternative()
        theta_hat = np.clip(w[:len(self._free)] * self._typical, [p.lower for p in self._free_params],
                            [p.upper for p in self._free_params])
        if multiple:
            # single shooting from the parameters and the first node (the initial states) of the estimate
            v0, lbv, ubv = self._initial_point(alt, theta_hat, first=False, nodes=[nlp.nodes(w, e)
                                                                                  for e in range(len(self.experiments))])
            ref_cost = self._cost(alt, v0)  # the free-run cost of the multiple-shooting estimate
        else:
            # multiple shooting with nodes from the data and a simulation at the estimate
            v0, lbv, ubv = self._initial_point(alt, theta_hat, first=False, x0s=[nlp.x0(w, e) * self._x_scale
                                                                                 for e in range(len(self.experiments))])
            ref_cost = cost
        v, status2, iters2, success2, message2 = self._run_ipopt(alt, alt_solver, alt_rec, v0, lbv, ubv, s,
                                                                 progress, iters, t_alt)
        alt_method = "single_shooting" if multiple else "multiple_shooting"
        back = self._convert(alt, v, nlp)  # the alternative's answer in the configured layout
        cost2 = self._cost(nlp, back) if back is not None else math.nan
        success2 = success2 and math.isfinite(cost2)
        accept = back is not None and (success2 or (math.isfinite(cost2) and
                                                    (not math.isfinite(ref_cost) or cost2 < ref_cost)))
        phases.append(PhaseRecord(alt_method, status2, iters2, cost2, success2, time.perf_counter() - t_alt, accept))
        label = alt_method.replace("_", " ")
        if accept:
            message = (f"{message} ({self.options.method.replace('_', ' ')}); continued by {label}: {message2}")
            w, history = back, history + tuple(alt_rec.history)
        else:
            message = f"{message}; {label} from its estimate did not improve it ({message2})"
        if multiple and status == "Gauss_Newton_Stalled" and not success2:
            # Single shooting did not finish what Gauss–Newton began (a flat valley: a parameter
            # combination the data do not determine, where single shooting crawls). Multiple shooting
            # goes on from the best point so far with the exact Hessian, the strategy before the handover.
            t_ex = time.perf_counter()
            nlp.stall_action = "exact"
            try:
                w3, status3, iters3, success3, message3 = self._run_ipopt(
                    nlp, solver, rec, np.clip(w, lbw, ubw), lbw, ubw, s, progress, iters + iters2, t_ex)
            finally:
                nlp.stall_action = "stop"
            cost3 = self._cost(nlp, w3)
            success3 = success3 and math.isfinite(cost3)
            best_cost = phases[-1].cost if accept else cost
            accept3 = success3 or (math.isfinite(cost3) and (not math.isfinite(best_cost) or cost3 < best_cost))
            phases.append(PhaseRecord("multiple_shooting", status3, iters3, cost3, success3,
                                      time.perf_counter() - t_ex, accept3))
            if accept3:
                message = f"{message}; multiple shooting with the exact Hessian from there: {message3}"
                return w3, message, history + tuple(rec.history), phases
            message = f"{message}; multiple shooting with the exact Hessian did not improve it ({message3})"
        return w, message, history, phases

    def _run_ipopt(self, nlp, solver, rec, w0, lbw, ubw, s, progress, offset, t_start):
        """One IPOPT solve: (w, status, iterations, success, message)."""
        rec.reset(s, progress, offset, t_start)
        rec.solver = solver
        rec.interrupt = lambda: nlp.interrupted
        rec.observer = nlp.observe
        rec.stop = lambda: nlp.stop_requested is not None
        nlp.reset_hessian()
        nlp.last_error = None
        nlp.interrupted = None
        try:
            lbg, ubg = nlp.constraint_bounds()
            sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
            st = solver.stats()
            w = np.asarray(sol["x"], dtype=float).ravel()
            status = str(st.get("return_status", "unknown"))
            iters = int(st.get("iter_count", len(rec.history)))
            if status == "Invalid_Option" or not 0 <= iters <= max(self.options.max_iter, len(rec.history)):
                # IPOPT stopped before its first iteration and left iter_count uninitialised
                iters = len(rec.history)
            success = status in _SUCCESS
            message = f"IPOPT: {status} after {iters} iterations"
        except RuntimeError as exc:
            w, status, iters, success = w0, "Exception", len(rec.history), False
            message = f"IPOPT raised: {exc}"
        finally:
            rec.solver = None
            rec.interrupt = None
            rec.observer = None
            rec.stop = None
        if rec.error is not None:
            raise rec.error
        if nlp.interrupted is not None:
            raise nlp.interrupted
        interrupts.reraise_pending()  # a signal that CasADi caught inside the solve
        if nlp.last_error is not None:
            message += f" (evaluation error: {type(nlp.last_error).__name__}: {nlp.last_error})"
        if nlp.switched_at is not None:
            what = "secant curvature update" if nlp.use_secant else "exact Hessian"
            message += f"; Gauss-Newton stalled, {what} from iteration {nlp.switched_at}"
        if nlp.stop_requested is not None:
            status = "Gauss_Newton_Stalled"
            message = (f"IPOPT: stopped after {iters} iterations: Gauss-Newton stalled at iteration "
                       f"{nlp.stop_requested} (continuity gaps below {nlp.exact_max_infeasibility:g})")
        return w, status, iters, success, message

    @staticmethod
    def _cost(nlp, w) -> float:
        """Weighted least-squares cost ½Σw·r² at w (NaN where the model cannot be evaluated)."""
        try:
            return float(nlp.nominal(w)[0] * nlp.n_res)
        except Exception:  # an unevaluable point is a failed start, not a crash
            return math.nan

    def _alternative(self):
        """The other shooting formulation with its solver (built once, on first use)."""
        if self._alt is None:
            opts = self.options
            if isinstance(self._nlp, MultipleShootingNLP):
                alt = self._single_shooting(opts.hessian, True)
                for g in self._grids:
                    g.chain()
            else:
                alt = MultipleShootingNLP(self._grids, len(self._free), opts.hessian, opts.exact_fallback)
                alt.exact_max_infeasibility = opts.exact_max_gap
            for g in self._grids:
                for kind in ["nominal", "gn"] + (["exact"] if opts.hessian == "exact" or alt.exact_fallback else []):
                    g.function(kind)
            rec = IterationRecorder(alt.n, alt.m, float(alt.n_res))
            try:
                solver = alt.solver(self._ipopt, rec)
            except RuntimeError as exc:
                raise EstimationError(f"options: IPOPT solver could not be created: {exc}") from None
            self._alt = (alt, solver, rec)
        return self._alt

    def _convert(self, src, w, dst) -> np.ndarray | None:
        """A point of NLP ``src`` in the variables of ``dst`` (both shooting layouts share theta and the grids)."""
        if src is dst:
            return w
        nth = len(self._free)
        if isinstance(src, SingleShootingNLP) and isinstance(dst, MultipleShootingNLP):
            try:
                src.nominal(np.asarray(w, dtype=float))
                nodes = [np.asarray(x, dtype=float) for x in src._nodes]
            except Exception:
                return None
            if not all(np.all(np.isfinite(x)) for x in nodes):
                return None
            return np.concatenate([w[:nth]] + nodes)
        if isinstance(src, MultipleShootingNLP) and isinstance(dst, SingleShootingNLP):
            return np.concatenate([w[:nth]] + [src.nodes(w, e)[:self.model.nx][self._x0_free_idx[e]]
                                               for e in range(len(self.experiments))])
        raise TypeError("unknown NLP pair")

    @staticmethod
    def _best_start(records: Sequence[StartRecord]) -> int:
        """Lowest cost among converged starts (else among all); ties within 1e-9 go to the earliest."""
        pool = [r for r in records if r.success and math.isfinite(r.cost)] or \
               [r for r in records if math.isfinite(r.cost)] or list(records)
        low = min((r.cost for r in pool if math.isfinite(r.cost)), default=math.nan)
        if not math.isfinite(low):
            return pool[0].index
        return min(r.index for r in pool if math.isfinite(r.cost) and r.cost <= low + 1e-9 * abs(low) + 1e-15)

    # --- analysis -----------------------------------------------------------------------------------
    def _analyse(self, w, records, best, message, history, t_solve) -> EstimationResult:
        t0 = time.perf_counter()
        m, opts, nlp = self.model, self.options, self._nlp
        nth = len(self._free)
        rec = records[best]
        theta = np.clip(w[:nth] * self._typical, [p.lower for p in self._free_params],
                        [p.upper for p in self._free_params])
        # Shared parameters at their estimates; per-experiment ones at the mean over the experiments
        # (a central value for reporting; the free runs use each experiment's own value).
        values: dict[str, list[float]] = {}
        for p, v in zip(self._free_params, theta):
            values.setdefault(p.name, []).append(float(v))
        fitted = self.parameters.with_values({n: float(np.mean(v)) for n, v in values.items()})
        start_note = self._start_step_note() if not rec.success else ""
        if start_note:
            message += f"; {start_note}"
        x0s = []
        for e in range(len(self.experiments)):
            if isinstance(nlp, MultipleShootingNLP):
                x0s.append(np.array(nlp.nodes(w, e)[:m.nx]))
            else:
                x0s.append(nlp.x0(w, e))
        gaps = None
        if isinstance(nlp, MultipleShootingNLP):
            try:
                _, g = nlp.nominal(w)
                gaps = [np.max(np.abs(g[o:o + m.nx * (gr.K - 1)]), initial=0.0)
                        for o, gr in zip(nlp.gap_offset, self._grids)]
            except Exception:
                gaps = None

        # --- free runs of the fit and of the starting model --------------------------------------
        sims, mets, y_fit, y_start, y_fine, params_e = [], [], [], [], [], []
        for e, exp in enumerate(self.experiments):
            x0_map = {st: float(v) for st, v in zip(m.state_names, x0s[e] * self._x_scale)}
            p_e = fitted if not self.per_experiment else \
                self.parameters.with_values(dict(zip(self.parameters.names, self._p_experiment(theta, e))))
            params_e.append(p_e)
            try:
                sim = free_run(m, exp, p_e, x0_map, opts.integrator)
                met = metrics(exp.y, np.column_stack([sim[o] for o in exp.outputs]), exp.outputs)
            except Exception as exc:  # a diverging free run is reported as NaN metrics
                log.warning("free run of %s failed: %s", exp.name, exc)
                sim = None
                met = {o: {"mse": math.nan, "rmse": math.nan, "nrmse": math.nan, "fit_percent": math.nan}
                       for o in exp.outputs}
            sims.append(sim)
            mets.append(met)
            y_fit.append(None if sim is None else np.column_stack([sim[o] for o in exp.outputs]))
            y_start.append(self._start_free_run(exp, e))
            y_fine.append(self._half_step_free_run(exp, p_e, x0_map) if sim is not None else None)

        # --- uncertainty from the free-run sensitivities --------------------------------------
        entries = [Entry(n, float(v), float(t), True, p.unit)
                   for n, v, t, p in zip(self._theta_labels, theta, self._typical, self._free_params)]
        for e, exp in enumerate(self.experiments):
            for i in self._x0_free_idx[e]:
                entries.append(Entry(f"{exp.name}.x0[{m.state_names[i]}]", float(x0s[e][i] * self._x_scale[i]),
                                     float(self._x_scale[i]), False, m.states[i].unit))
        n_res = nlp.n_res
        umethod = opts.uncertainty.method
        try:
            if self._ss_analysis is None:
                self._ss_analysis = self._single_shooting("gauss-newton", bounds=False)
            ss = self._ss_analysis
            w_ss = np.concatenate([theta / self._typical] + [x0s[e][self._x0_free_idx[e]]
                                                             for e in range(len(self.experiments))])
            # The free runs already hold the nodes of the single-shooting trajectory.
            nodes = None
            if all(sim is not None and np.all(np.isfinite(sim.x)) for sim in sims):
                nodes = [(sim.x[g.node_samples] / self._x_scale).ravel() for sim, g in zip(sims, self._grids)]
            F, _, ssr = ss.fisher(w_ss, nodes)
            unc = unc_gn = analyse(F, ssr, n_res, entries, opts.identifiability_tol, opts.weak_tol)
            if umethod in ("sandwich", "hac") and unc_gn.report.assessed:
                meat, details = score_meat(sample_scores(ss, w_ss), umethod, opts.uncertainty.bandwidth,
                                           opts.uncertainty.prewhiten)
                unc = analyse(F, ssr, n_res, entries, opts.identifiability_tol, opts.weak_tol, meat=meat,
                              method=umethod, details=details)
        except Exception as exc:  # analysis problems are reported, never raised
            log.warning("uncertainty analysis failed: %s", exc)
            message += f"; uncertainty analysis failed: {exc}"
            n = len(entries)
            unc = unc_gn = Uncertainty(np.full((n, n), np.nan), np.full(n, np.nan), np.zeros(n, bool), math.nan,
                                       n_res - n, not_assessed([x.name for x in entries],
                                                               f"the analysis failed ({type(exc).__name__}: {exc})"))
        if umethod == "block_bootstrap" and rec.success and unc.report.assessed and all(y is not None for y in y_fit):
            x0_maps = [{st: float(v) for st, v in zip(m.state_names, x0s[e] * self._x_scale)}
                       for e in range(len(self.experiments))]
            draws, details = refit_draws(self, fitted, x0_maps, y_fit, [x.name for x in entries], opts.uncertainty)
            if draws.shape[0] >= 2:
                unc = with_covariance(unc, np.cov(draws, rowvar=False).reshape(len(entries), len(entries)),
                                      "block_bootstrap", details)
            else:
                unc = replace(unc, details={**details, "note": "fewer than 2 resamples converged: Gauss–Newton "
                                                               "covariance kept"})
        dof = unc.dof
        q975 = float(stats.t.ppf(0.975, dof)) if dof > 0 else math.nan
        estimates, own = [], {}
        for k, (p, v) in enumerate(zip(self._free_params, theta)):
            se = float(unc.stderr[k]) if unc.identifiable[k] and math.isfinite(unc.stderr[k]) else None
            se_gn = float(unc_gn.stderr[k]) if unc_gn.identifiable[k] and math.isfinite(unc_gn.stderr[k]) else None
            sym = (float(v - q975 * se), float(v + q975 * se)) if se is not None and math.isfinite(q975) else None
            # The interval is reported clipped to the bounds, and says which bounds it crosses.
            iv, crosses = sym, ()
            if sym is not None:
                crosses = tuple(side for side, hit in (("lower", sym[0] < p.lower), ("upper", sym[1] > p.upper)) if hit)
                iv = (max(sym[0], p.lower), min(sym[1], p.upper))
            # "Near" is relative to the bound itself (or the parameter's typical size for a zero bound) —
            # and, when the estimate has a standard error, closer to the bound than one standard error:
            # a small, well-determined value (3e-5 ± 1e-6 inside [0, 10]) is not "at" its bound.
            at_bound = any(math.isfinite(b) and abs(v - b) <= opts.bound_tol * max(p.typical, abs(b))
                           and (se is None or abs(v - b) < se)
                           for b in (p.lower, p.upper))
            est = ParameterEstimate(self._theta_labels[k], float(v), float(p.value), p.unit, p.lower, p.upper,
                                    se, iv, at_bound, sym, crosses, se_gn)
            if self._theta_owner[k] is None:
                estimates.append(est)
            else:
                own.setdefault(self._theta_owner[k], {})[p.name] = est
        cov = unc.covariance[:nth, :nth].copy()
        with np.errstate(invalid="ignore", divide="ignore"):
            sd = np.sqrt(np.diag(cov))
            corr = cov / np.outer(sd, sd)

        # --- judgement: trivial predictors, records, whiteness -------------------------------------
        ys = [exp.y for exp in self.experiments]
        outs = [exp.outputs for exp in self.experiments]
        pooled = _pooled_means(ys, outs)
        weights = self._weights_by_output
        record_notes, whiteness, stiff_modes = [], {}, {}
        for e, exp in enumerate(self.experiments):
            if y_fit[e] is not None:
                record_notes += record_findings(exp.name, exp.y, y_fit[e], exp.outputs)
                whiteness[exp.name] = {o: ljung_box_p(exp.y[:, j] - y_fit[e][:, j]) for j, o in enumerate(exp.outputs)}
            else:
                record_notes += record_findings(exp.name, exp.y, None, exp.outputs)
            if self._checks_step():
                notes, mode = self._step_notes(exp, y_fit[e], y_fine[e], sims[e], params_e[e],
                                               [weights[o] for o in exp.outputs])
                record_notes += notes
                if mode is not None:
                    stiff_modes[exp.name] = mode
        baselines = output_baselines(ys, y_fit, y_start, outs)
        diagnostics = diagnose(rec.success, estimates + [pe for d in own.values() for pe in d.values()], unc.report,
                               baselines, records, _weighted_cost(ys, y_fit, outs, weights),
                               _weighted_cost(ys, y_start, outs, weights), whiteness, unc.method, record_notes,
                               best_cost=rec.cost)
        if stiff_modes:
            diagnostics = replace(diagnostics, stiff_modes=stiff_modes)

        fits = []
        off = nth
        for e, exp in enumerate(self.experiments):
            x0_se = {}
            for i in self._x0_free_idx[e]:
                se = unc.stderr[off]
                x0_se[m.state_names[i]] = float(se) if unc.identifiable[off] and math.isfinite(se) else None
                off += 1
            met = mets[e]
            yc = {o: float(np.mean((exp.y[:, j] - pooled[o]) ** 2)) for j, o in enumerate(exp.outputs)}
            y0 = y_start[e]
            ysm = {o: (float(np.mean((y0[:, j] - exp.y[:, j]) ** 2)) if y0 is not None and np.all(np.isfinite(y0[:, j]))
                       else math.nan) for j, o in enumerate(exp.outputs)}
            fits.append(ExperimentFit(exp.name, {st: float(v) for st, v in zip(m.state_names, x0s[e] * self._x_scale)},
                                      x0_se, sims[e], exp.outputs,
                                      {o: met[o]["mse"] for o in exp.outputs},
                                      {o: met[o]["nrmse"] for o in exp.outputs},
                                      {o: met[o]["fit_percent"] for o in exp.outputs},
                                      None if gaps is None else float(gaps[e]), own.get(e, {}),
                                      yc, ysm, whiteness.get(exp.name, {}), diverged(exp.y, y_fit[e])))
        return EstimationResult(
            success=rec.success, status=rec.status, message=message, iterations=rec.iterations, cost=rec.cost,
            wall_time_build=self.wall_time_build, wall_time_solve=t_solve, wall_time_init=self.wall_time_init,
            parameters=fitted,
            estimates=tuple(estimates), covariance=cov, correlation=corr,
            covariance_names=tuple(self._theta_labels), identifiability=unc.report,
            experiments=tuple(fits), starts=tuple(records), method=opts.method, hessian=opts.hessian,
            n_residuals=n_res, dof=dof, sigma2=unc.sigma2, history=history,
            wall_time_analysis=time.perf_counter() - t0, diagnostics=diagnostics,
            uncertainty_method=unc.method, uncertainty_details=dict(unc.details), start_note=start_note)

    def _checks_step(self) -> bool:
        """Whether the fit is judged at half the step too (explicit RK4 only: an adaptive method controls its error)."""
        integ = self.options.integrator
        return self.judge_step and integ.method == "rk4" and 2 * integ.substeps <= MAX_SUBSTEPS

    def _step_notes(self, exp: Experiment, y_fit, y_fine, sim, params: ParameterSet, weights):
        """:func:`~.diagnostics.step_findings` of one training experiment, naming the mode that sits at RK4's
        stability limit (:func:`~trms_id.integrators.stiffest_mode`) and the parameter that sets it when one
        does. Returns ``(findings, mode or None)``."""
        integ = self.options.integrator
        found = step_findings(exp.name, exp.y, y_fit, y_fine, weights, integ.substeps)
        if not found or sim is None:
            return found, None
        try:
            mode = stiffest_mode(self.model, sim.x, exp.u, params.values, integ.explicit_step(exp.dt),
                                 free=[i for i, q in enumerate(params) if q.vary])
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
            log.info("no stiffness diagnosis for %s: %s", exp.name, exc)  # the finding stands alone
            return found, None
        if mode is None or mode.lam_h <= STIFF_LAM_H:
            return found, None
        return [replace(f, message=f"{f.message}; {mode.sentence()}") for f in found], mode

    def _start_step_note(self) -> str:
        """Why a failed fit may never have started: the starting model's fastest mode at the first sample of a
        training record lies beyond RK4's stability limit at the configured step, so the simulation diverges
        from the first step (Invalid_Number_Detected at iteration 0). Typically a time column in ms read as s
        (a 5 s sample read as 5000 s against a 30 s time constant), or a stiff start. "" when that is not it."""
        integ = self.options.integrator
        for exp in self.experiments:
            h = integ.explicit_step(exp.dt)
            if h is None:
                return ""
            x0 = self._x0_guess(exp)
            u0 = exp.u[:1] if exp.u.size else np.zeros((1, 0))
            try:
                mode = stiffest_mode(self.model, x0.reshape(1, -1), u0, self.parameters.values, h)
            except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError):
                continue
            if mode is not None and mode.lam_h > RK4_REAL_LIMIT:
                need = int(math.ceil(integ.substeps * mode.lam_h / STIFF_LAM_H))
                return (f"at the start, the fastest mode of {exp.name} (mostly in state {mode.state}) has a time "
                        f"constant of {mode.time_constant:.3g} s against the RK4 step {h:.3g} s (|λ|·h = "
                        f"{mode.lam_h:.3g}, beyond RK4's stability limit {RK4_REAL_LIMIT}): the simulation diverges "
                        f"from the first step. Check the time unit of the data (sample time {exp.dt:.6g} s), or "
                        f"raise estimation.integrator.substeps to at least {need}")
        return ""

    def _half_step_free_run(self, exp: Experiment, params: ParameterSet, x0: Mapping[str, float]) -> np.ndarray | None:
        """(N, ny) free run at twice the substeps, for :func:`~.diagnostics.step_findings` (None when not judged
        or when it cannot be simulated: that is the finding itself)."""
        if not self._checks_step():
            return None
        try:
            sim = free_run(self.model, exp, params, x0, replace(self.options.integrator,
                                                                substeps=2 * self.options.integrator.substeps))
        except Exception:  # noqa: BLE001 - a run that cannot be simulated at the finer step is the finding itself
            return None
        return np.column_stack([sim[o] for o in exp.outputs])

    def _start_free_run(self, exp: Experiment, e: int) -> np.ndarray | None:
        """(N, ny) free run of the starting model (initial parameters and initial-state guess), or None."""
        m = self.model
        X = self._start_states[e]
        try:
            if X is not None and np.all(np.isfinite(X)) and not (m.is_dae and m.explicit_algebraics() is None):
                sim = simulate_from_states(m, exp.t, exp.u, self.parameters, X)  # the states of build()
            else:
                x0 = {st: float(v) for st, v in zip(m.state_names, self._x0_guesses[e])}
                sim = free_run(m, exp, self.parameters, x0, self.options.integrator)
            y = np.column_stack([sim[o] for o in exp.outputs])
        except Exception as exc:  # the start may not even simulate: then it is no baseline
            log.info("free run of the starting model on %s failed: %s", exp.name, exc)
            return None
        return y if np.all(np.isfinite(y)) else None


def _pooled_means(ys: Sequence[np.ndarray], outputs: Sequence[Sequence[str]]) -> dict[str, float]:
    """Mean of each output over every experiment that measures it (the constant trivial predictor)."""
    cols: dict[str, list[np.ndarray]] = {}
    for y, outs in zip(ys, outputs):
        for j, o in enumerate(outs):
            cols.setdefault(o, []).append(y[:, j])
    return {o: float(np.mean(np.concatenate(v))) for o, v in cols.items()}


def _weighted_cost(ys, y_model, outputs, weights: Mapping[str, float]) -> float:
    """½Σ w·(ŷ − y)² of free runs over all experiments; NaN if any run is missing or not finite."""
    total = 0.0
    for y, yh, outs in zip(ys, y_model, outputs):
        if yh is None or not np.all(np.isfinite(yh)):
            return math.nan
        total += 0.5 * sum(weights[o] * float(np.sum((yh[:, j] - y[:, j]) ** 2)) for j, o in enumerate(outs))
    return total


def _local_slopes(y: np.ndarray, dt: float, h: int) -> np.ndarray:
    """Least-squares slope of y over the window [k-h, k+h] (truncated at the ends), per sample."""
    n = y.size
    k = np.arange(n, dtype=float)
    c = lambda a: np.concatenate([[0.0], np.cumsum(a)])  # noqa: E731 - prefix sums
    s0, s1, s2, sy, sky = c(np.ones(n)), c(k), c(k * k), c(y), c(k * y)
    lo = np.maximum(np.arange(n) - h, 0)
    hi = np.minimum(np.arange(n) + h, n - 1) + 1
    m0, m1, m2 = s0[hi] - s0[lo], s1[hi] - s1[lo], s2[hi] - s2[lo]
    my, mky = sy[hi] - sy[lo], sky[hi] - sky[lo]
    den = m0 * m2 - m1 * m1
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.where(den > 0, (m0 * mky - m1 * my) / den, 0.0)
    return slope / dt


def smoothed_rate(y: np.ndarray, dt: float, h_min: int = 1) -> np.ndarray:
    """Rate of a noisy measured signal by local linear least squares with a noise-adapted window.

    Plain finite differences amplify measurement noise by ~1/dt (at 1 kHz a 1 mrad angle noise
    becomes ~1 rad/s of rate noise), which would start the shooting nodes with large continuity
    gaps. The noise level is estimated from second differences (robust MAD); the half-window is
    doubled from ``h_min`` until the noise it passes is below 5 % of the rate's RMS.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    if n < 3:
        return np.zeros(n) if n < 2 else np.full(n, (y[-1] - y[0]) / dt)
    d2 = np.diff(y, 2)
    sigma = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    h = max(1, int(h_min))
    while True:
        rate = _local_slopes(y, dt, h)
        # noise std of the central slope estimate: sigma / (dt * sqrt(sum k^2))
        gain = sigma / (dt * math.sqrt(h * (h + 1) * (2 * h + 1) / 3.0))
        if gain <= 0.05 * float(np.sqrt(np.mean(rate ** 2))) or 2 * h > n // 8:
            return rate
        h *= 2


def estimate(model: Model, experiments: Experiment | Sequence[Experiment],
             parameters: ParameterSet | Mapping[str, float] | None = None,
             options: EstimationOptions | None = None,
             progress: Callable[[IterationInfo], object] | None = None,
             per_experiment: Sequence[str] = ()) -> EstimationResult:
    """Build and solve an :class:`EstimationProblem` in one call."""
    return EstimationProblem(model, experiments, parameters, options, per_experiment).solve(progress)
