"""Options of the estimator (method, shooting grid, Hessian, weights, IPOPT settings, multistart)."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import EstimationError, ModelError
from ..integrators import IntegratorOptions
from .uncertainty import UncertaintyOptions

METHODS = ("multiple_shooting", "single_shooting")
HESSIANS = ("gauss-newton", "exact")
INIT_NODES = ("data", "simulation")
C_INT_MAX = 2 ** 31 - 1  # IPOPT reads max_iter as a C int; larger values are refused, not wrapped


@functools.lru_cache(maxsize=None)
def linear_solver_available(name: str) -> bool:
    """Whether IPOPT in this CasADi build can use the sparse linear solver ``name`` (ma27, ma57, ...).

    The HSL solvers are separately licensed and often missing; IPOPT then fails with
    ``Invalid_Option`` before its first iteration. A one-variable problem (a few milliseconds,
    once per solver name and process) finds out before the real problem is built.
    """
    import casadi as ca

    x = ca.SX.sym("x")
    probe = ca.nlpsol("linear_solver_probe", "ipopt", {"x": x, "f": (x - 1) ** 2},
                      {"ipopt.linear_solver": name, "ipopt.print_level": 0, "ipopt.sb": "yes",
                       "ipopt.max_iter": 1, "print_time": False})
    try:
        probe(x0=0.0)
    except RuntimeError:
        return False
    return probe.stats().get("return_status") != "Invalid_Option"

ON_STALL = ("exact", "single_shooting")
CURVATURES = ("exact", "secant")


@dataclass(frozen=True)
class EstimationOptions:
    """How to set up and solve the least-squares problem.

    Parameters
    ----------
    method : {"multiple_shooting", "single_shooting"}
        Multiple shooting (node states are decision variables tied by continuity constraints;
        robust for unstable or poorly initialised models) or single shooting (only parameters
        and initial states; used for cross-checks and refinement).
    shooting_interval : int
        Samples per shooting interval (multiple shooting).
    max_nodes : int
        Multiple shooting: most shooting nodes over all experiments. A longer record gets a longer
        interval (:func:`effective_shooting_interval`): the sparse KKT factorisation's ordering grows
        faster than linearly with the node count (10⁶ samples at 10 per interval, 10⁵ nodes, had not
        finished its first factorisation after 13 min; at 100 per interval the whole fit took 164 s).
    integrator : IntegratorOptions
        Transition over one sample; RK4 with one substep by default.
    hessian : {"gauss-newton", "exact"}
        Gauss-Newton J_r^T J_r (default; cheap, positive semi-definite) or the exact Hessian of
        the Lagrangian.
    exact_fallback : bool
        With Gauss-Newton: switch to the exact Hessian for the remaining iterations when the KKT
        error stops decreasing (GN converges only linearly, or cycles, when residual or
        constraint curvature is large, e.g. near velocity reversals of a smoothed Coulomb law).
    exact_max_gap : float
        Multiple shooting: a Gauss-Newton stall counts only once the largest continuity gap (scaled
        states) is below this. Far from feasibility the KKT error jumps while the fit still makes
        progress, and the exact Hessian of the Lagrangian weighs the gaps' curvature with multipliers
        that are still meaningless (measured on the helicopter discovery config: switching at
        iteration 5 ran into the iteration limit; waiting for gaps below 1e-3 converged).
    on_stall : {"single_shooting", "exact"}
        Multiple shooting with Gauss-Newton, on a stall near feasibility: stop and finish by single
        shooting from the estimate (default; needs ``fallback``), or switch to the exact Hessian.
        Near a stiff contact or a stick-slip reversal Gauss-Newton multiple shooting cycles because
        it ignores the gaps' curvature; single shooting has no gaps, and its Hessian is cheaper
        than the exact multiple-shooting one (measured on the helicopter configs: 136 s instead of
        665 s for heli2dof.yaml, 141 s instead of 243 s for the discovery config, same optimum).
    curvature : {"exact", "secant"}
        Single shooting with Gauss-Newton, on a stall: switch to the exact Hessian, or add a
        structured secant (quasi-Newton) estimate of the residual curvature — superlinear
        convergence at the cost of a Gauss-Newton iteration, where the exact Hessian of a large
        model costs several (7x on the helicopter model).
    fallback : bool
        When the configured shooting method fails from a start, continue from its estimate with the
        other one (single shooting after multiple shooting, multiple shooting after single shooting)
        and keep that answer if it converged or reached a lower free-run cost.
    output_weights : mapping output -> float
        Weight 1/sigma^2 of each output's squared residual (units 1/unit^2).
    noise_sigma : mapping output -> float
        Noise standard deviation per output (output units); weight = 1/sigma^2. Used for the
        outputs ``output_weights`` does not name. Default for the rest: 1/var(measured output).
    tol, max_iter, linear_solver
        IPOPT convergence tolerance, iteration limit and linear solver. The objective IPOPT sees
        is the cost per residual (½ mean of w·r²) and the continuity gaps are in scaled states,
        so ``tol`` means the same for short and long records; the default 1e-8 leaves parameter
        errors far below their standard errors, use 1e-10 or less to compare methods digit by digit.
    multistart : int
        Number of starts (the first is the given initial guess; the rest are drawn inside the
        bounds, log-uniformly for positive parameters).
    seed : int
        Seed of the multistart draws.
    init_nodes : {"data", "simulation"}
        Shooting-node initialisation: measured outputs for directly measured states (and their
        finite-difference rates), the rest from a simulation with the initial guess; or all from
        the simulation.
    threads : int
        Threads evaluating the shooting intervals in parallel (CasADi ``map`` "thread"); 1 = serial.
    compile : bool
        Compile the interval functions to C with the system compiler (CasADi code generation; cached
        on disk, see :mod:`trms_id.estimation.compiled`). About 7x faster interval evaluations —
        worth it from ~10⁵ samples on; the first fit of a model structure pays the compile time.
        Falls back to the interpreted functions (logged) when no compiler works.
    compile_cache : str, optional
        Folder of the compiled functions (default ``$TRMS_ID_JIT_CACHE`` or ``~/.cache/trms_id/jit``).
    identifiability_tol : float
        Relative singular value of the column-normalised sensitivity matrix below which a
        direction counts as not identifiable.
    weak_tol : float
        Relative singular value below which a direction is reported as poorly identifiable.
    bound_tol : float
        Relative distance to a bound under which a fitted parameter is flagged ``at_bound`` (when it has
        a standard error, it must also lie closer to the bound than one standard error).
    state_bounds : mapping state -> {"lower": float, "upper": float}
        Physical state ranges (model units) overriding or adding to the model's own
        (``ModelBuilder.state(..., lower=, upper=)``): a tank level >= 0, a lag state within its
        input range. Honoured at every shooting node (node-variable bounds in multiple shooting,
        inequality constraints on the simulated nodes in single shooting) and by the estimated
        initial states; start values outside are projected into the range (logged).
    ipopt_options : mapping
        Extra IPOPT options (names without the ``ipopt.`` prefix), passed through unchanged.
    uncertainty : UncertaintyOptions
        How the covariance of the estimates is computed (Gauss–Newton, sandwich, HAC or block
        bootstrap; see :mod:`trms_id.estimation.uncertainty`).
    """

    method: str = "multiple_shooting"
    shooting_interval: int = 10
    max_nodes: int = 20_000
    integrator: IntegratorOptions = field(default_factory=IntegratorOptions)
    hessian: str = "gauss-newton"
    exact_fallback: bool = True
    exact_max_gap: float = 1e-2
    on_stall: str = "single_shooting"
    curvature: str = "exact"
    fallback: bool = True
    output_weights: Mapping[str, float] = field(default_factory=dict)
    noise_sigma: Mapping[str, float] = field(default_factory=dict)
    tol: float = 1e-8
    max_iter: int = 200
    linear_solver: str = "mumps"
    multistart: int = 1
    seed: int = 0
    init_nodes: str = "data"
    threads: int = 2
    compile: bool = False
    compile_cache: str | None = None
    identifiability_tol: float = 1e-6
    weak_tol: float = 1e-3
    bound_tol: float = 1e-4
    state_bounds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    ipopt_options: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: UncertaintyOptions = field(default_factory=UncertaintyOptions)

    def __post_init__(self) -> None:
        def fail(name: str, msg: str) -> None:
            raise EstimationError(f"options.{name}: {msg}")

        if self.method not in METHODS:
            fail("method", f"unknown method {self.method!r} (choose from {', '.join(METHODS)})")
        if self.hessian not in HESSIANS:
            fail("hessian", f"unknown Hessian {self.hessian!r} (choose from {', '.join(HESSIANS)})")
        if self.on_stall not in ON_STALL:
            fail("on_stall", f"unknown action {self.on_stall!r} (choose from {', '.join(ON_STALL)})")
        if self.curvature not in CURVATURES:
            fail("curvature", f"unknown choice {self.curvature!r} (choose from {', '.join(CURVATURES)})")
        if self.init_nodes not in INIT_NODES:
            fail("init_nodes", f"unknown node initialisation {self.init_nodes!r} (choose from {', '.join(INIT_NODES)})")
        for name in ("shooting_interval", "max_nodes", "multistart", "threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                fail(name, f"must be a positive integer, got {v!r}")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or not 0 <= self.max_iter <= C_INT_MAX:
            fail("max_iter", f"must be an integer in [0, {C_INT_MAX}], got {self.max_iter!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            fail("seed", f"must be an integer, got {self.seed!r}")
        for name in ("tol", "identifiability_tol", "weak_tol", "bound_tol"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not (math.isfinite(v) and v > 0):
                fail(name, f"must be a positive number, got {v!r}")
        if self.compile_cache is not None and not isinstance(self.compile_cache, str):
            fail("compile_cache", f"must be a folder path, got {self.compile_cache!r}")
        for name in ("exact_fallback", "fallback", "compile"):
            if not isinstance(getattr(self, name), bool):
                fail(name, f"must be true or false, got {getattr(self, name)!r}")
        v = self.exact_max_gap
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or not v > 0:
            fail("exact_max_gap", f"must be a positive number (inf: no condition), got {v!r}")
        if not isinstance(self.linear_solver, str) or not self.linear_solver:
            fail("linear_solver", f"must be a solver name, got {self.linear_solver!r}")
        if not isinstance(self.integrator, IntegratorOptions):
            fail("integrator", f"must be an IntegratorOptions, got {type(self.integrator).__name__}")
        for name in ("output_weights", "noise_sigma"):
            spec = getattr(self, name)
            if not isinstance(spec, Mapping):
                fail(name, "must be a mapping output name -> positive number")
            clean = {}
            for k, v in spec.items():
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not (math.isfinite(v) and v > 0):
                    fail(f"{name}.{k}", f"must be a positive number, got {v!r}")
                if name == "noise_sigma" and not (math.isfinite(float(v) * v) and float(v) * v > 0):
                    fail(f"{name}.{k}", f"{v!r} is out of range (its weight 1/σ² is not a finite positive number)")
                clean[str(k)] = float(v)
            # Plain dict copies (not MappingProxyType) so that options pickle to worker processes.
            object.__setattr__(self, name, clean)
        object.__setattr__(self, "state_bounds", _clean_state_bounds(self.state_bounds, fail))
        if not isinstance(self.ipopt_options, Mapping):
            fail("ipopt_options", "must be a mapping of IPOPT option names to values")
        object.__setattr__(self, "ipopt_options", dict(self.ipopt_options))
        if not isinstance(self.uncertainty, UncertaintyOptions):
            fail("uncertainty", f"must be an UncertaintyOptions, got {type(self.uncertainty).__name__}")

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "estimation") -> "EstimationOptions":
        """Options from a config mapping; unknown keys raise naming ``where.<key>``."""
        spec = dict(spec or {})
        allowed = {f.name for f in dataclasses.fields(cls)}
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise EstimationError(f"{where}.{unknown[0]}: unknown estimation option "
                                  f"(allowed: {', '.join(sorted(allowed))})")
        if "integrator" in spec and not isinstance(spec["integrator"], IntegratorOptions):
            try:
                spec["integrator"] = IntegratorOptions.from_mapping(spec["integrator"], f"{where}.integrator")
            except ModelError as exc:
                raise EstimationError(str(exc)) from None
        if "uncertainty" in spec and not isinstance(spec["uncertainty"], UncertaintyOptions):
            spec["uncertainty"] = UncertaintyOptions.from_mapping(spec["uncertainty"], f"{where}.uncertainty")
        try:
            return cls(**spec)
        except EstimationError as exc:
            raise EstimationError(str(exc).replace("options.", f"{where}.", 1)) from None

    def to_dict(self) -> dict:
        """JSON-safe copy of the options."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, IntegratorOptions):
                v = dataclasses.asdict(v)
            elif isinstance(v, UncertaintyOptions):
                v = v.to_dict()
            elif isinstance(v, Mapping):
                v = {k: dict(x) if isinstance(x, Mapping) else x for k, x in v.items()}
            out[f.name] = v
        return out


#: how far IPOPT may move a warm start off a bound before its first iteration (absolute and relative to the
#: bound interval, scaled variables); IPOPT's defaults (bound_push = bound_frac = 0.01) suit a cold start
WARM_START_PUSH = 1e-8


def warm_start(options: EstimationOptions) -> EstimationOptions:
    """``options`` for a fit that continues from a point an earlier fit reached (a continuation).

    Such a point often has parameters at their bounds; IPOPT's default bound push then moves it by 1 % of the
    scaled value before the first iteration — a different point, whose free run can diverge. The measured
    helicopter's viscous nominal stopped at its iteration limit at cost 1.332e7; its continuation was pushed to
    a point where the free run is NaN (Invalid_Number_Detected at iteration 0) and its multiple-shooting
    fallback ended at 1.378e8. With a push of 1e-8 the continuation starts at 1.332e7 and goes on to 1.311e7.
    ``ipopt_options`` given by the user win.
    """
    return dataclasses.replace(options, ipopt_options={"bound_push": WARM_START_PUSH,
                                                        "bound_frac": WARM_START_PUSH,
                                                        **dict(options.ipopt_options)})


def _clean_state_bounds(spec: Any, fail) -> dict[str, dict[str, float]]:
    """Plain-dict copy of ``state_bounds`` with every entry checked (numbers, not NaN, lower < upper)."""
    if not isinstance(spec, Mapping):
        fail("state_bounds", "must be a mapping state name -> {lower: ..., upper: ...}")
    out: dict[str, dict[str, float]] = {}
    for state, entry in spec.items():
        where = f"state_bounds.{state}"
        if not isinstance(entry, Mapping) or not entry:
            fail(where, f"must be a mapping with lower and/or upper, got {entry!r}")
        clean = {}
        for key, v in entry.items():
            if key not in ("lower", "upper"):
                fail(f"{where}.{key}", "unknown key (allowed: lower, upper)")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
                fail(f"{where}.{key}", f"must be a number, got {v!r}")
            v = float(v)
            # -inf as a lower (+inf as an upper) bound means "unbounded"; the other infinity is nonsense.
            if (key == "lower" and v == math.inf) or (key == "upper" and v == -math.inf):
                fail(f"{where}.{key}", f"{v!r} leaves no admissible value")
            clean[key] = v
        if "lower" in clean and "upper" in clean and not clean["lower"] < clean["upper"]:
            fail(f"{where}.lower", f"lower ({clean['lower']:g}) must be < upper ({clean['upper']:g})")
        out[str(state)] = clean
    return out


def resolve_state_bounds(model, state_bounds: Mapping[str, Mapping[str, float]],
                         where: str = "options") -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays over ``model.state_names``: the model's bounds overridden by ``state_bounds``.

    Raises :class:`EstimationError` naming ``<where>.state_bounds.<state>[.<field>]`` for an unknown
    state or an empty range after merging.
    """
    lower, upper = model.state_bounds
    lower, upper = lower.copy(), upper.copy()
    for state, entry in state_bounds.items():
        if state not in model.state_names:
            raise EstimationError(f"{where}.state_bounds.{state}: model {model.name} has no state {state!r} "
                                  f"(states: {', '.join(model.state_names)})")
        i = model.state_names.index(state)
        lower[i] = entry.get("lower", lower[i])
        upper[i] = entry.get("upper", upper[i])
        if not lower[i] < upper[i]:
            field_name = "lower" if "lower" in entry else "upper"
            raise EstimationError(f"{where}.state_bounds.{state}.{field_name}: the range [{lower[i]:g}, "
                                  f"{upper[i]:g}] is empty (model bounds merged with the config)")
    return lower, upper


def effective_shooting_interval(options: EstimationOptions, n_samples: int) -> int:
    """Samples per shooting interval for ``n_samples`` in all experiments: the configured interval, longer
    when that would give more than ``options.max_nodes`` nodes."""
    return max(options.shooting_interval, math.ceil(n_samples / options.max_nodes))
