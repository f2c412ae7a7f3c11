"""The discovery loop: best nominal → residual tests → residual force → ranked library → refits → acceptance.

Selection uses validation experiments only; test experiments are evaluated for the report and never enter a
decision. Every "after" number comes from a refit of the augmented physical model (hard continuity, no
disturbance), never from the disturbance fit. No step raises out of the loop on a numerical failure: it is
recorded (:class:`~trms_id.discovery.result.StepRecord`) and the loop goes on where it can.
"""

from __future__ import annotations

import logging
import math
import time
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from ..analysis.force import extract_force
from ..analysis.residuals import combine
from ..effects import EffectLibrary, library_for, signal_scales
from ..errors import EstimationError, ModelError, TrmsIdError
from ..estimation import EstimationOptions, Experiment
from ..estimation.options import warm_start
from ..integrators import MAX_SUBSTEPS
from ..params import ParameterSet
from .acceptance import Baseline, NullRefit, Refit, assess, lr_test, refused, select
from .diagnosis import diagnose
from .evaluation import SPLITS, noise_levels, run_residual_tests
from .options import DiscoveryOptions
from .ranking import Ranking, rank_candidates, refit_order
from .refit import (FitJob, FitOutcome, FitRunner, null_start, peak_memory_mb, run_fit_job, single_blas_thread,
                    start_parameters)
from .refit import done as _completed_pending
from .result import DiscoveryResult, Iteration, NominalRoute, StepRecord
from .retest import Addition, retest_additions
from .spec import ModelSpec

log = logging.getLogger(__name__)
#: one line per step of the loop (nominal routes, ranking, each refit as it ends, each iteration's decision);
#: ``trms-id discover`` shows it unless ``--quiet``
progress = logging.getLogger("trms_id.discovery.progress")

_NUMERICAL = (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError, IndexError, TrmsIdError)


def _at_bounds(result, declared: ParameterSet | None = None) -> list[dict]:
    """Fitted nominal parameters at a bound (the estimator's flag): a sign the nominal absorbs a missing effect.

    With the ``declared`` parameters, a bound that differs from the declared one is one discover set itself
    (:func:`_resolving_bound`: a fast mode held at one integration step); such an entry says ``held: True``. It
    is no sign of a missing effect — the data cannot resolve the mode past it — so :func:`_evidence_at_bounds`
    leaves it out of the multistart and refit-widening decisions, and the report names it apart.
    """
    out = []
    for e in result.estimates:
        if e.at_bound:
            side = "lower" if abs(e.value - e.lower) <= abs(e.upper - e.value) else "upper"
            limit = e.lower if side == "lower" else e.upper
            item = {"name": e.name, "value": e.value, "bound": side, "limit": limit, "unit": e.unit}
            if declared is not None and e.name in declared:
                q = declared[e.name]
                if limit != (q.lower if side == "lower" else q.upper):
                    item["held"] = True
            out.append(item)
    return out


def _evidence_at_bounds(result, declared: ParameterSet | None = None) -> list[dict]:
    """:func:`_at_bounds` without the bounds discover set itself: the ones that hint at a missing effect."""
    return [b for b in _at_bounds(result, declared) if not b.get("held")]


def _shape_text(shape: Mapping[str, Any]) -> str:
    return (":" + ",".join(f"{k}={v}" for k, v in shape.items())) if shape else ""


def _route(label: str, oc: FitOutcome, used: bool = False) -> NominalRoute:
    res = oc.result
    cost = float(res.cost) if res is not None and math.isfinite(float(res.cost)) else None
    status = str(res.status) if res is not None else "error"
    if oc.ok and oc.step_dependent:
        status += " (step-dependent: not used)"
    return NominalRoute(label, cost, bool(res is not None and res.success), status, oc.wall_time, used, oc.error)


def _finite_cost(oc: FitOutcome | None) -> float:
    return float(oc.result.cost) if oc is not None and oc.ok and math.isfinite(float(oc.result.cost)) else math.inf


def _better(a: FitOutcome | None, b: FitOutcome) -> bool:
    """True when ``b`` is a better nominal than ``a``: usable where ``a`` is not, or lower in cost and no less
    usable. Between two unusable fits the lower finite cost wins, so a multistart, the diagnosis and the report
    start from the best point any route reached (a continuation that went on from a stopped fit)."""
    if b.usable != (a is not None and a.usable):
        return b.usable
    if a is None:
        return b.ok
    return _finite_cost(b) < _finite_cost(a)


def fit_nominal(spec: ModelSpec, params: ParameterSet, splits, est: EstimationOptions, sigma, options, runner,
                steps: list, defer: bool = False, finer_next: bool = False, declared: ParameterSet | None = None):
    """The nominal at its best: the configured start, a continuation when it stops short, a multistart when suspect.

    ``finer_next``: a finer integration step will be tried when this one's nominal follows the step
    (:func:`_refine_step`), so a converged step-dependent nominal gets no multistart here — the refinement is
    the remedy its finding names, and at the step that fits it the best cost is the artifact again (the
    helicopter pitch: configured start 894.9, multistart 895.7 and 896.1, all step-dependent, stop 27).

    Returns ``(best outcome, routes as (label, outcome) pairs, wall time of the configured-start fit, deferred)``.
    With ``defer`` on a parallel ``runner``, the multistart of a *usable* nominal with parameters at bounds is
    queued on the pool rather than waited for: ``deferred`` is then ``(label, handle)`` and the loop settles it
    (:func:`_settle`) before its first decision, redoing the first iteration from the multistart's optimum when
    that is better — the same outcome as waiting, with the multistart running next to the first refits.
    ``deferred`` is None otherwise.
    """
    lags = options.lags
    job = FitJob("nominal fit", spec, params, splits, replace(est, multistart=options.nominal_starts), sigma, lags)
    progress.info("nominal fit (%s)…", f"{est.integrator.substeps} RK4 substeps per sample"
                  if est.integrator.method == "rk4" else est.integrator.method)
    first = run_fit_job(job)  # in this process: nothing else to run meanwhile
    _route_progress("configured start", first)
    t_nominal = first.wall_time
    routes = [("configured start" + (f" + {options.nominal_starts - 1} draws" if options.nominal_starts > 1 else ""),
               first)]
    best = first
    if first.ok and not first.result.success:
        # Continuation: the solver stopped short (iteration limit, restoration): go on from where it stopped.
        cont = run_fit_job(replace(job, label="nominal continuation", start=first.result.parameters,
                                   options=warm_start(job.options)))
        routes.append(("continuation from the stopped fit", cont))
        _route_progress("continuation", cont)
        if _better(best, cont):
            best = cont
    if not first.ok:
        steps.append(StepRecord("nominal fit", "failed", first.error or "no result", -1, first.wall_time))
    # ``declared``: the user's bounds, when ``params`` tightens one of them (a bound discover held, not evidence)
    suspect = not best.usable or bool(best.ok and _evidence_at_bounds(best.result, declared))
    deferred = None
    if finer_next and _follows_step(best):
        log.info("the nominal follows the integration step: its multistart is left to the finer step")
    elif suspect and options.suspect_starts > options.nominal_starts:
        start = best.result.parameters if best.ok else params
        ms_job = replace(job, label="nominal multistart", start=start,
                         options=replace(est, multistart=options.suspect_starts, seed=est.seed))
        why = ("parameters at bounds" if best.usable else "follows the integration step"
               if best.ok and best.result.success and best.step_dependent else "did not converge")
        label = f"multistart ({options.suspect_starts} starts; the nominal {why})"
        if defer and best.usable and runner is not None and runner.parallel:
            progress.info("nominal %s: queued beside the first refits", label)
            deferred = (label, runner.submit([ms_job])[0])
        else:
            ms = run_fit_job(ms_job)
            routes.append((label, ms))
            _route_progress(f"nominal {label}", ms)
            if _better(best, ms):
                best = ms
    return best, routes, t_nominal, deferred


def _route_progress(label: str, o: FitOutcome) -> None:
    if not o.ok:
        progress.info("%s failed (%.1f s): %s", label, o.wall_time, o.error)
        return
    state = "usable" if o.usable else ("follows the integration step" if o.step_dependent else o.result.status)
    progress.info("%s: training cost %.6g, %s (%.1f s)", label, float(o.result.cost), state, o.wall_time)


def _follows_step(o: FitOutcome) -> bool:
    """A fit that converged to a finite cost and whose free run depends on the integration step."""
    return bool(o.ok and o.result.success and math.isfinite(float(o.result.cost)) and o.step_dependent)


def _step_artefacts(route_pairs) -> list[str]:
    """The ``step_dependent`` findings of the routes that converged: fits that follow the integration step."""
    return [o.step_dependent for _, o in route_pairs if _follows_step(o)]


def _limit_modes(route_pairs) -> list:
    """The :class:`~trms_id.integrators.StiffMode` of every converged step-dependent route's training records."""
    return [m for _, o in route_pairs if _follows_step(o)
            for m in getattr(o.result.diagnostics, "stiff_modes", {}).values()]


def _chased(coarse_modes, fine_modes):
    """A (coarse, fine) pair of modes where the fit moved the same state to the finer step's limit, or None."""
    return next(((c, f) for f in fine_modes for c in coarse_modes if f.follows(c)), None)


def _can_refine(integ, tried: int, options) -> bool:
    """Whether :func:`_refine_step` may halve an RK4 step once more (refinements left, substeps within bounds)."""
    return integ.method == "rk4" and tried < options.step_refinements and 2 * integ.substeps <= MAX_SUBSTEPS


def _refine_step(spec, params0, splits, est: EstimationOptions, sigma, options, runner, steps, nominal_oc,
                 route_pairs):
    """The remedy the ``step_dependent`` finding names, applied: halve the RK4 step and seek the nominal again.

    A nominal whose converged fits follow the integrator's discretisation (stop 26: a fitted damping that puts a
    state at RK4's stability limit) is no reference to blame an effect on; with the step halved (up to
    ``options.step_refinements`` times) the ODE, not the step, decides the fit. When a finer step gives a usable
    nominal, the whole run — residual force, scores, refits, held-out evaluation — uses that step, so every
    "before" and "after" is at one integrator. A nominal that did not converge anywhere is not helped by a finer
    step and is left alone. Refinement stops early when the finer step's fit moved the same state's mode to the
    new limit (:meth:`~trms_id.integrators.StiffMode.follows`): the fit then chases the step with a parameter
    (named in the note, with the bound that is the remedy). A still finer step is a gamble that costs more each
    time: on the measured helicopter it moved the mode again (12 substeps, stop 27); on one mismatch case the
    fit settled at 8 substeps (and then ended ``unexplained`` with a wrong effect first).

    Returns ``(estimation options, nominal outcome, deferred multistart, configured-start wall time, note)``: the
    outcome (and what goes with it) is None unless a finer step gave a usable nominal; ``note`` says what was
    done ("" when nothing was tried). The routes tried at each step are appended to ``route_pairs`` (labelled
    with their substeps).
    """
    integ = est.integrator
    first = integ.substeps
    tried = 0
    modes = _limit_modes(route_pairs)
    while (not nominal_oc.usable and _step_artefacts(route_pairs) and _can_refine(integ, tried, options)):
        tried += 1
        integ = replace(integ, substeps=2 * integ.substeps)
        fine = replace(est, integrator=integ)
        log.info("the nominal follows the integration step: fitting it again with %d RK4 substeps", integ.substeps)
        oc, pairs, t_fine, deferred = fit_nominal(spec, params0, splits, fine, sigma, options, runner, steps,
                                                  defer=True, finer_next=_can_refine(integ, tried, options))
        route_pairs.extend((f"{label} at {integ.substeps} substeps", o) for label, o in pairs)
        if oc.usable:
            note = (f"the nominal at {first} RK4 substeps per sample followed the integrator's discretisation "
                    f"(step_dependent); the whole run uses {integ.substeps}")
            return fine, oc, deferred, t_fine, note
        if deferred is not None:  # pragma: no cover - a deferred multistart comes only with a usable nominal
            deferred[1].cancel()
        nominal_oc = oc
        fine_modes = _limit_modes(pairs)
        chased = _chased(modes, fine_modes)
        if chased is not None:
            # the fit moved its fastest mode to the new limit: it is chasing the step (a finer step is a gamble)
            c, f = chased
            note = (f"fitted again with {integ.substeps} RK4 substeps per sample: the fastest mode, mostly in state "
                    f"{f.state}, followed the step (time constant {c.time_constant:.3g} s at {first * 2 ** (tried - 1)}"
                    f" substeps, {f.time_constant:.3g} s at {integ.substeps}; |λ|·h = {f.lam_h:.3g}): the fit "
                    "uses the integrator to mimic a response the model's equations do not produce, so refinement "
                    "stops here (a finer step can move the mode again, or let the fit settle elsewhere) — "
                    f"{f.remedy()} keeps it off the limit, and its residual then shows what is missing")
            bound = _resolving_bound(params0, f, _mode_source(pairs, f), c.step * 2 ** (tried - 1)) \
                if options.resolve_fast_modes else None
            if bound is None:
                return est, None, None, None, note
            return _fit_with_bound(spec, bound, splits, est, sigma, options, runner, steps, route_pairs, note,
                                   params0)
        modes = fine_modes
    counts = " and ".join(str(first * 2 ** k) for k in range(1, tried + 1))
    note = f"fitted again with {counts} RK4 substeps per sample: no usable nominal at those steps either" \
        if tried else ""
    return est, None, None, None, note


def _mode_source(pairs, mode) -> FitOutcome | None:
    """The route outcome whose training records gave ``mode`` (one of its ``stiff_modes``)."""
    return next((o for _, o in pairs if _follows_step(o)
                 and any(m is mode for m in getattr(o.result.diagnostics, "stiff_modes", {}).values())), None)


def _resolving_bound(params0: ParameterSet, mode, source: FitOutcome | None, step: float):
    """``(parameter set, name, bound, side)``: ``params0`` with the bound on ``mode.parameter`` at which the mode's
    time constant is the configured RK4 ``step`` (|λ|·h = 1), on the side that slows it; None when no free
    parameter names the mode, the bound would not tighten the declared one, or it leaves the declared range.

    The fit drove that parameter until the mode sat at RK4's limit at each step tried. A time constant below one
    integration step (a fraction of a sample) is not resolved by the data at that step: holding it at one step
    loses nothing the records can show, and the fit must then explain the data with the model's equations
    (the measured helicopter's yaw-rotor lag T_t ran to 4.8 ms at the 13.3 ms step, and to 2.4 ms at half of it).
    From the fitted value p and the mode's elasticity e = d ln|λ|/d ln p: p_b = p·(τ/h)^(1/e)."""
    name, e = mode.parameter, mode.elasticity
    if name is None or not e or source is None or params0 is None or name not in params0 or step <= 0:
        return None
    fitted = source.result.parameters
    if name not in fitted:
        return None
    p = float(fitted[name].value)
    if not (math.isfinite(p) and p > 0 and mode.time_constant > 0):
        return None
    b = p * (mode.time_constant / step) ** (1.0 / e)
    q = params0[name]
    if not (math.isfinite(b) and q.lower < b < q.upper):  # inside the declared range: it tightens one side
        return None
    if e < 0:  # a larger value slows the mode: a lower bound
        return params0.updated(name, lower=b, value=max(q.value, b)), name, b, "lower"
    return params0.updated(name, upper=b, value=min(q.value, b)), name, b, "upper"


def _fit_with_bound(spec, bound, splits, est, sigma, options, runner, steps, route_pairs, note, declared=None):
    """The nominal at the configured step with the parameter that chased the step held at its resolving bound
    (:func:`_resolving_bound`); the :func:`_refine_step` return, with the outcome when that nominal is usable."""
    P, name, b, side = bound
    rel = "≥" if side == "lower" else "≤"
    log.info("the nominal chases the integration step with %s: fitting it again with %s %s %.3g", name, name, rel, b)
    oc, pairs, t_b, deferred = fit_nominal(spec, P, splits, est, sigma, options, runner, steps, defer=True,
                                           declared=declared)
    route_pairs.extend((f"{label} with {name} {rel} {b:.3g}", o) for label, o in pairs)
    held = (f"; discover then held {name} {rel} {b:.3g} (the value at which that mode's time constant is the "
            f"configured RK4 step, {est.integrator.substeps} substeps per sample: a faster mode is a fraction of a "
            "sample, which the data do not resolve)")
    if oc.usable:
        return est, oc, deferred, t_b, (note + held + ", and the nominal fitted with that bound is usable: the whole "
                                        f"run uses it ({name} {rel} {b:.3g} is written into augmented.yaml)")
    if deferred is not None:  # pragma: no cover - a deferred multistart comes only with a usable nominal
        deferred[1].cancel()
    why = oc.step_dependent or (oc.result.status if oc.result is not None else oc.error)
    return est, None, None, None, note + held + f", and that nominal is not usable either ({why})"


def _routes(pairs, used: FitOutcome) -> list[NominalRoute]:
    return [_route(label, oc, oc is used) for label, oc in pairs]


def _baseline(spec: ModelSpec, oc: FitOutcome, source: str, sigma) -> Baseline:
    return Baseline(spec, spec.build(), oc.result, oc.evaluation, oc.tests, source, sigma)


def discover(spec: ModelSpec, parameters: ParameterSet | None, splits: Mapping[str, Sequence[Experiment]],
             estimation: EstimationOptions | None = None, options: DiscoveryOptions | None = None,
             library: EffectLibrary | None = None,
             initial_additions: Sequence[str | tuple[str, Mapping[str, Any]]] = (),
             candidates: Sequence[Mapping[str, Any]] = ()) -> DiscoveryResult:
    """Run the discovery loop.

    Parameters
    ----------
    spec : ModelSpec
        The nominal model structure.
    parameters : ParameterSet, optional
        Start values, bounds and free flags of the nominal parameters (default: the model's).
    splits : mapping split -> experiments
        ``train`` (fit), ``validation`` (selection; required), ``test`` (reported only).
    estimation : EstimationOptions
        Options of every fit; ``noise_sigma`` (if given for all outputs) is the noise level.
    options : DiscoveryOptions
    library : EffectLibrary, optional
        Default: :func:`trms_id.effects.library_for` the nominal model — the TRMS/gyro effects where the model
        has their sites, the generic role effects on its velocities, positions, storages, inputs and outputs
        (grids sized from the training data), the model file's ``CANDIDATES`` and ``candidates`` — restricted
        by ``options.library``.
    candidates : sequence of mappings
        User candidate effects (config ``model.candidates``), added to the default library.
    initial_additions : sequence of effect names or (name, shape options) pairs
        Effects added by an earlier discovery run (looked up in the unrestricted ``library``): they are
        part of the starting model, and like every addition of this run they are re-tested after each new
        acceptance and dropped when no longer significant (discovery.md §1.8).

    Raises
    ------
    EstimationError
        For inputs that cannot be run (no validation data, unknown effect names); numerical failures of any
        step are results (``steps``, the verdict), never exceptions.
    """
    return run_discovery(prepare_discovery(spec, parameters, splits, estimation, options, library,
                                           initial_additions, candidates))


@dataclass(frozen=True)
class PreparedDiscovery:
    """A discovery run checked and set up, nothing fitted yet (:func:`prepare_discovery`)."""

    spec: ModelSpec
    params0: ParameterSet
    splits: Mapping[str, tuple[Experiment, ...]]
    estimation: EstimationOptions
    sigma: Mapping[str, float]
    sigma_source: str
    options: DiscoveryOptions
    library: EffectLibrary
    active: tuple
    resize: Any
    t_start: float


def prepare_discovery(spec: ModelSpec, parameters: ParameterSet | None, splits: Mapping[str, Sequence[Experiment]],
                      estimation: EstimationOptions | None = None, options: DiscoveryOptions | None = None,
                      library: EffectLibrary | None = None,
                      initial_additions: Sequence[str | tuple[str, Mapping[str, Any]]] = (),
                      candidates: Sequence[Mapping[str, Any]] = ()) -> PreparedDiscovery:
    """Everything :func:`discover` checks before it fits anything — the splits, the library and the names in
    ``options.library`` and ``initial_additions`` — and the set-up of the run (arguments as for
    :func:`discover`). A command line calls it before it makes a run folder, so that a request that cannot run
    writes nothing.

    Raises
    ------
    EstimationError
        For a request that cannot be run (no validation data, unknown effect names, bad user candidates).
    """
    t_start = time.perf_counter()
    estimation = estimation or EstimationOptions()
    options = options or DiscoveryOptions()
    for s in ("train", "validation"):
        if not splits.get(s):
            raise EstimationError(f"data.{s}: discovery needs at least one {s} experiment (selection is on "
                                  "validation, never on the training data)")
    bare = spec.build()
    bare_spec = spec
    rescale = None
    if library is None:
        e0 = splits["train"][0]

        def rescale(x=None, integrator=estimation.integrator) -> EffectLibrary:
            """The default library, grids sized from the data (and a nominal state trajectory ``x`` when given)
            for the step of ``integrator``."""
            try:
                scales = signal_scales(bare, e0.t, x=x, u=e0.u, y=e0.y, outputs=e0.outputs,
                                       integrator=integrator)
                return library_for(bare, bare_spec, candidates, scales=scales)
            except ModelError as exc:
                raise EstimationError(f"model.candidates: {exc}") from None

        library = rescale()
    elif candidates:
        raise EstimationError("discover: give either a library or user candidates, not both")
    full_library = library
    active: list[Addition] = []
    base_names = set(bare.parameters.names) if initial_additions else set()
    for item in initial_additions:
        name, shape = (item, {}) if isinstance(item, str) else (item[0], dict(item[1]))
        try:
            eff = full_library[name]
        except KeyError as exc:
            raise EstimationError(f"initial_additions (--previous): {exc.args[0]}") from None
        try:
            spec = spec.with_added(eff.spec(shape))
            built = spec.build()
        except TrmsIdError as exc:  # a bad shape value: name the --previous item, not the spec path it became
            text = str(exc)
            text = text.split(": ", 1)[1] if text.startswith("model.") and ": " in text else text
            raise EstimationError(f"initial_additions (--previous) {name}{_shape_text(shape)}: {text}") from None
        new_names = tuple(n for n in built.parameters.names if n not in base_names)
        base_names |= set(new_names)
        active.append(Addition(name, eff.spec(shape), new_names, -1))
    if options.library is not None:
        try:
            library = library.subset(options.library)
        except KeyError as exc:
            raise EstimationError(f"discovery.library: {exc.args[0]}") from None
    splits = {s: tuple(splits.get(s, ())) for s in SPLITS}
    model0 = spec.build()
    params0 = parameters if parameters is not None else model0.parameters
    if active and parameters is not None:
        params0 = start_parameters(model0.parameters, parameters)  # the seeded terms start at their defaults
    sigma, sigma_source = noise_levels(list(splits["train"]) + list(splits["validation"]), estimation)
    est = replace(estimation, noise_sigma={**sigma, **dict(estimation.noise_sigma)})
    # Without seeded additions, the default library is sized again from the nominal fit's state trajectory
    # (levels of unmeasured storages are known only through the model).
    resize = rescale if rescale is not None and not active else None
    return PreparedDiscovery(spec, params0, splits, est, sigma, sigma_source, options, library, tuple(active),
                             resize, t_start)


def run_discovery(prep: PreparedDiscovery) -> DiscoveryResult:
    """Run the loop of a :func:`prepare_discovery` set-up (what :func:`discover` does after its checks)."""
    steps: list[StepRecord] = []
    with FitRunner(prep.options.workers) as runner, single_blas_thread(runner.parallel):
        return _loop(prep.spec, prep.params0, prep.splits, prep.estimation, prep.sigma, prep.sigma_source,
                     prep.options, prep.library, list(prep.active), steps, runner, prep.t_start, prep.resize)


def _loop(spec, params0, splits, est, sigma, sigma_source, options, library, active, steps, runner, t_start,
          resize=None):
    initial_names = tuple(a.name for a in active)
    nominal_oc, route_pairs, t_nominal, deferred = fit_nominal(spec, params0, splits, est, sigma, options, runner,
                                                               steps, defer=True,
                                                               finer_next=_can_refine(est.integrator, 0, options))
    t_budget = t_nominal  # the refits' time budget is in units of a nominal fit at the step they run at
    est, refined, refined_deferred, t_refined, step_note = _refine_step(spec, params0, splits, est, sigma, options,
                                                                         runner, steps, nominal_oc, route_pairs)
    if refined is not None:
        nominal_oc, deferred, t_budget = refined, refined_deferred, t_refined
    model0 = spec.build()

    def sized(lib, oc):
        if resize is not None and oc.usable:
            run = oc.result.experiments[0].free_run
            if run is not None and np.all(np.isfinite(run.x)):
                lib = resize(run.x, est.integrator)
                if options.library is not None:
                    lib = lib.subset(options.library)
        return lib

    unsized = library
    library = sized(unsized, nominal_oc)
    nominal_used = nominal_oc  # the outcome the nominal routes mark as used

    def finish(verdict, base, first_base, iterations, accepted, ambiguous="", separating="", unexplained=False,
               dropped=(), improvements=(), rule_failures=(), detail="", final_tests=None, diagnosis=None):
        if deferred is not None:  # pragma: no cover - every exit of the first iteration settles it
            deferred[1].cancel()
        runner.close()
        nom = first_base
        return DiscoveryResult(
            verdict, spec, base.spec if base is not None else spec, nom.model if nom else model0,
            base.model if base is not None else model0, nom.result if nom else nominal_oc.result,
            base.result if base is not None else nominal_oc.result, nom.evaluation if nom else nominal_oc.evaluation,
            base.evaluation if base is not None else nominal_oc.evaluation, tuple(iterations), tuple(accepted),
            tuple(ambiguous), separating, sigma, sigma_source,
            final_tests if final_tests is not None else (base.tests if base is not None else {}), unexplained,
            options, time.perf_counter() - t_start, tuple(dropped), initial_names, tuple(steps),
            tuple(_routes(route_pairs, nominal_used)),
            tuple(_at_bounds(nom.result, params0)) if nom is not None and nom.result is not None else (),
            tuple(improvements), tuple(rule_failures), t_nominal, peak_memory_mb(runner), detail, diagnosis,
            est.integrator.substeps if est.integrator.method == "rk4" else None, step_note)

    if not nominal_oc.usable:
        res = nominal_oc.result
        if not nominal_oc.ok:
            why = nominal_oc.error
        elif not res.success:
            why = f"the solver stopped with {res.status}"
            artefacts = _step_artefacts(route_pairs)
            why += (f"; the routes that converged reached fits that depend on the integration step "
                    f"({artefacts[0]})" if artefacts else " (continuation and multistart did not converge either)")
        elif not math.isfinite(float(res.cost)):
            why = "non-finite training cost"
        elif nominal_oc.step_dependent:
            why = nominal_oc.step_dependent
        else:
            why = "non-finite free-run residuals on the training data"
        if step_note:
            why += f"; {step_note}"
        steps.extend(StepRecord(s, "skipped", "the nominal fit failed") for s in
                     ("residual tests", "residual force", "ranking", "refits"))
        if nominal_oc.evaluation is None:
            # nothing to report as "before": an empty evaluation (the report says the nominal failed)
            from .evaluation import SplitEvaluation
            empty = SplitEvaluation({})
            nominal_oc = replace(nominal_oc, evaluation=empty)
        nb = Baseline(spec, model0, nominal_oc.result, nominal_oc.evaluation, nominal_oc.tests, "nominal fit",
                      sigma) if nominal_oc.result is not None else None
        return finish("nominal_failed", nb, nb, [], [], detail=why,
                      diagnosis=diagnose(nominal_oc.evaluation, nominal_oc.tests, sigma, model=model0))

    base = _baseline(spec, nominal_oc, "nominal fit", sigma)
    first_base = base

    def settle() -> bool:
        """Wait for a deferred nominal multistart; True when it is better (the first iteration is then redone
        from it, exactly as if it had been waited for before the iteration began)."""
        nonlocal deferred, nominal_oc, nominal_used, base, first_base, library
        if deferred is None:
            return False
        label, handle = deferred
        deferred = None
        ms = handle.outcome()
        route_pairs.append((label, ms))
        if not _better(nominal_oc, ms):
            return False
        log.info("the nominal multistart ended lower (training cost %.6g < %.6g): first iteration redone",
                 float(ms.result.cost), float(nominal_oc.result.cost))
        nominal_oc = nominal_used = ms
        base = first_base = _baseline(spec, ms, "nominal fit", sigma)
        library = sized(unsized, ms)
        return True

    iterations: list[Iteration] = []
    accepted: list[Refit] = []
    accepted_at: list[int] = []
    dropped = []
    improvements: list[str] = []
    rule_failures: list[str] = []
    ambiguous: tuple[str, ...] = ()
    separating = ""
    end = "white"
    restarts = 0
    it = 0
    while True:
        t_it = time.perf_counter()
        n_steps = len(steps)
        tests = base.tests
        det = combine(tests, options.alpha)
        # White residuals stop the search only with the whiteness gate; without it the candidates are still
        # tested (their likelihood-ratio test keeps its level on white residuals) and a clean null ends below
        # as nothing_missing when none passes.
        stop = (options.whiteness_gate and not det.detected) or it == options.max_additions
        if stop and settle():
            continue
        if not tests:
            steps.append(StepRecord("residual tests", "failed", "no finite training residual", it))
        if stop:
            end = "white" if not det.detected else "max_additions"
            iterations.append(Iteration(it, det, tests, None, (), (), None, (), "", time.perf_counter() - t_it))
            break
        # --- residual force --------------------------------------------------------------------------------
        force = None
        t0 = time.perf_counter()
        try:
            x0s = [np.array([f.x0.get(s, 0.0) for s in base.model.state_names]) for f in base.result.experiments]
            force = extract_force(base.model, base.result.parameters.values, splits["train"], x0s, sigma,
                                  interval=est.shooting_interval, integrator=est.integrator)
            if not force.success:  # ŵ does not explain the outputs: it is not the missing force
                steps.append(StepRecord("residual force", "failed", force.failure + "; candidates ranked by the "
                                        "output-space score only", it, time.perf_counter() - t0))
                force = None
        except _NUMERICAL as exc:
            steps.append(StepRecord("residual force", "failed", f"{type(exc).__name__}: {exc}; candidates ranked "
                                    "by the output-space score only", it, time.perf_counter() - t0))
        # --- ranking ---------------------------------------------------------------------------------------
        score_data = {"experiments": splits["train"], "integrator": est.integrator, "sigma": sigma,
                      "x0s": [dict(f.x0) for f in base.result.experiments],
                      "x0_free": [e.free_states(base.model) for e in splits["train"]]}
        t0 = time.perf_counter()
        try:
            ranking = rank_candidates(base.spec, base.model, base.result.parameters, force, library, options,
                                      score_data)
        except _NUMERICAL as exc:
            steps.append(StepRecord("ranking", "failed", f"{type(exc).__name__}: {exc}", it, time.perf_counter() - t0))
            ranking = Ranking((), 0)
        for name, why in ranking.skipped:
            steps.append(StepRecord(f"score of {name}", "failed", why, it))
        cands = list(ranking.candidates)
        if not cands and settle():
            del steps[n_steps:]  # records of the iteration redone
            continue
        if not cands:
            end = "no_candidates" if det.detected else "white"
            iterations.append(Iteration(it, det, tests, force, (), (), None, (), "", time.perf_counter() - t_it,
                                        ranking=ranking))
            break
        # --- refits ----------------------------------------------------------------------------------------
        at_bounds = bool(_evidence_at_bounds(base.result, params0))
        first, rest = refit_order(cands, options, at_bounds)
        progress.info("iteration %d: %d candidates ranked (%d columns scored); refitting %s", it, len(cands),
                      ranking.columns_scored, ", ".join(c.effect.name for c in first) or "none")
        n_tests = max(ranking.columns_scored, len(first))
        speculative: dict = {}
        refits = _refit(first, base, splits, est, sigma, options, runner, n_tests, speculative)
        # more candidates while the time budget allows (refits are cheap where the nominal is)
        budget = options.refit_budget * t_budget
        spent = sum(r.wall_time for r in refits) / max(options.workers, 1)
        per = (sum(r.wall_time for r in refits) / len(refits)) / max(options.workers, 1) if refits else math.inf
        room = min(len(rest), options.max_refits - len(refits),
                   int((budget - spent) / per) if per > 0 and math.isfinite(per) else 0)
        if room > 0:
            refits += _refit(rest[:room], base, splits, est, sigma, options, runner, n_tests, speculative)
        if settle():
            for p in speculative.values():
                p.cancel()
            del steps[n_steps:]
            continue
        # --- null refits: is the gain reachable without the effect? -------------------------------------------
        better = None
        if options.null_refit:
            refits, better = _null_refits(refits, base, splits, est, sigma, options, runner, speculative)
        if better is not None:
            note = (f"iteration {it}: the nominal improved — the null refit of {better[1]} (nominal restarted from "
                    f"its optimum without the effect) ended at training cost {float(better[0].result.cost):.6g} "
                    f"< {base.cost:.6g}")
            improvements.append(note)
            if restarts < options.max_nominal_restarts:
                restarts += 1
                refits = [refused(r, "superseded: the nominal improved; candidates re-ranked from the better "
                                     "nominal") if r.accepted else r for r in refits]
                iterations.append(Iteration(it, det, tests, force, tuple(cands), tuple(refits), None, (), "",
                                            time.perf_counter() - t_it, ranking=ranking, restarted=note))
                base = _baseline(base.spec, better[0], f"null refit of {better[1]} (iteration {it})", sigma)
                if not accepted:
                    first_base = base  # the best nominal is the reference "before" of the whole run
                continue
            # no restarts left: judge every candidate against the better nominal
            nb = _baseline(base.spec, better[0], f"null refit of {better[1]} (iteration {it})", sigma)
            refits = [assess(r.candidate, r.spec, r.model, _as_outcome(r), nb, options, n_tests, r.null)
                      if r.result is not None else r for r in refits]
            base = nb
            if not accepted:
                first_base = base
        sel = select(refits, options, sigma)
        rule_failures += list(sel.rule_failures)
        refits = [refused(r, "a decoy is never accepted") if r.accepted and r.candidate.effect.decoy else r
                  for r in refits]
        if sel.chosen is None:
            refits = [refused(r, "not chosen (see the selection)") if r.accepted else r for r in refits]
        else:
            refits = [refused(r, f"not chosen: {sel.chosen.candidate.effect.name} explains the validation data "
                                 "better") if r.accepted and r is not sel.chosen else r for r in refits]
        chosen = next((r for r in refits if r.accepted), None)
        progress.info("iteration %d: %s", it, f"accepted {chosen.candidate.effect.name}" if chosen is not None
                      else (f"ambiguous between {', '.join(sel.ambiguous)}" if sel.ambiguous
                            else "no candidate passes the acceptance rules"))
        cands = _final_order(cands, refits, chosen)
        iterations.append(Iteration(it, det, tests, force, tuple(cands), tuple(refits), chosen, sel.ambiguous,
                                    sel.separating, time.perf_counter() - t_it, ranking=ranking,
                                    rule_failures=sel.rule_failures))
        if chosen is None:
            if sel.ambiguous:
                ambiguous, separating = sel.ambiguous, sel.separating
                end = "ambiguous"
            elif refits and all(r.error is not None or r.result is None for r in refits):
                end = "failed"
            else:
                end = "unexplained" if det.detected else "white"
            break
        accepted.append(chosen)
        accepted_at.append(it)
        active.append(Addition(chosen.candidate.effect.name, chosen.candidate.entry(refine=True),
                               chosen.candidate.fitted, it))
        base = Baseline(chosen.spec, chosen.model, chosen.result, chosen.evaluation, chosen.tests,
                        f"accepted {chosen.candidate.effect.name} (iteration {it})", sigma)
        # §1.8: re-test every earlier addition against the new model
        base, active, retests = _retest_earlier(active, base, it, splits, est, options, runner, dropped)
        if retests:
            iterations[-1] = replace(iterations[-1], retests=tuple(retests))
        it += 1
    if not accepted and active and iterations:
        # additions seeded by an earlier run (--previous) are re-tested after each acceptance; with none in
        # this run they would stand untested, though the data may not support them at all (an effect fitted
        # to its bound on data without it stayed in the final model)
        base, active, retests = _retest_earlier(active, base, it, splits, est, options, runner, dropped)
        iterations[-1] = replace(iterations[-1], retests=iterations[-1].retests + tuple(retests))
    kept = {(a.name, a.iteration) for a in active}
    accepted = [r for r, i in zip(accepted, accepted_at) if (r.candidate.effect.name, i) in kept]
    detail = ""
    if accepted:
        verdict = "found"
        if end == "unexplained":
            detail = "residual structure remains that no further library effect explains"
        elif end == "ambiguous":
            detail = f"a further addition is ambiguous between {', '.join(ambiguous)}"
    elif end == "ambiguous":
        verdict = "ambiguous"
    elif end in ("white", "max_additions"):
        verdict = "nothing_missing"
    else:
        verdict = end  # unexplained, no_candidates, failed
    if rule_failures:
        detail = "; ".join(filter(None, [detail, f"{len(rule_failures)} decoy(s) passed the rules and were refused"]))
    unexplained = verdict == "unexplained" or (verdict == "found" and end == "unexplained")
    return finish(verdict, base, first_base, iterations, accepted, ambiguous if verdict == "ambiguous" else (),
                  separating if verdict == "ambiguous" else "", unexplained, dropped, improvements, rule_failures,
                  detail)


def _retest_earlier(active: list[Addition], base: Baseline, it: int, splits, est, options, runner: FitRunner,
                    dropped: list) -> tuple[Baseline, list[Addition], list]:
    """§1.8: re-test every addition of an earlier iteration against ``base``; drop the least significant failing
    one (appended to ``dropped``) and re-test the rest on the model without it, until all pass.

    Returns the model the run continues from, the additions kept and every re-test made."""
    retests = []
    while True:
        earlier = [a for a in active if a.iteration != it]
        if not earlier:
            break
        rts, fits = retest_additions(earlier, base, splits, est, options, it, runner)
        retests += rts
        failing = [i for i, r in enumerate(rts) if not r.kept]
        if not failing:
            break
        worst = max(failing, key=lambda i: (rts[i].lr_p_adjusted, -rts[i].val_drop))
        log.info("dropping %s at iteration %d: %s", rts[worst].name, it, "; ".join(rts[worst].reasons))
        dropped.append(rts[worst])
        base = fits[worst]
        active = [a for a in active if a is not earlier[worst]]
    return base, active, retests


def _final_order(cands, refits: Sequence[Refit], chosen: Refit | None = None) -> list:
    """The ranking the iteration ends with: the chosen candidate, then the refitted candidates that passed every
    acceptance rule by their held-out validation error after the refit, then every other candidate (refitted or
    not) in combined pre-refit order. ``rank_score``/``rank_force`` keep the pre-refit evidence.

    Why not every refit by its validation error: on data whose generator differs from the model, a refit that
    failed the rules is no evidence — a candidate absorbing the structural mismatch lowers validation by a few
    per cent while the true effect's refit can land in a worse basin; ordering failed refits by validation put
    the truth first in 48 of 80 two-rotor mismatch cases at s = 10, this rule in 56 (stop 22's study, in the
    issue 13 note)."""
    passed = sorted([r for r in refits if r.passed_rules and r.result is not None and math.isfinite(r.val_after)
                     and r is not chosen], key=lambda r: r.val_after)
    lead = ([chosen] if chosen is not None else []) + passed
    by_name = {c.effect.name: c for c in cands}
    head = [by_name[r.candidate.effect.name] for r in lead if r.candidate.effect.name in by_name]
    return head + [c for c in cands if all(c is not h for h in head)]


def _as_outcome(r: Refit) -> FitOutcome:
    return FitOutcome(r.candidate.effect.name, r.result, r.evaluation, r.tests, r.error, r.wall_time)


def _refit_jobs(cands, base: Baseline, splits, est, sigma, options) -> list[tuple[Any, ModelSpec, Any, FitJob]]:
    """(candidate, augmented spec, augmented model, refit job) of every candidate that builds."""
    out = []
    for c in cands:
        aug_spec = base.spec.with_added(c.entry(refine=True))
        try:
            aug = aug_spec.build()
        except ModelError as exc:  # pragma: no cover - every ranked candidate was built once already
            log.warning("candidate %s no longer builds: %s", c.effect.name, exc)
            continue
        if c.effect.refine:
            # Effect.refine may replace a scored parameter (a saturation share κ by its level L) or add one (an
            # overflow level): the refined parameters are the free ones the refit's model has and the scored
            # model has not.
            scored = set(base.spec.with_added(c.entry()).build().parameters.names)
            kept = [(n, v) for n, v in zip(c.parameters, c.estimate) if n in aug.parameters.names]
            c = replace(c, parameters=tuple(n for n, _ in kept), estimate=tuple(v for _, v in kept),
                        refined=tuple(q.name for q in aug.parameters if q.name not in scored and q.vary))
        P = start_parameters(aug.parameters, base.result.parameters, c.parameters, c.estimate)
        out.append((c, aug_spec, aug, FitJob(f"refit with {c.effect.name}", aug_spec, P, splits, est, sigma,
                                             options.lags)))
    return out


def _refit(cands, base: Baseline, splits, est, sigma, options, runner: FitRunner, n_tests: int,
           speculate: dict | None = None) -> list[Refit]:
    """Refit every candidate (in parallel) from the nominal optimum and its regression estimate; assess each.

    With ``speculate`` (a dict, on a parallel runner), the null refit of every candidate that passes is queued
    as soon as its refit is assessed, while the other refits still run; the handles are stored in
    ``speculate`` by candidate name for :func:`_null_refits`, which uses those it needs and drops the rest.
    Outcomes and order are those of refitting the batch and then the null refits (every fit is deterministic
    and independent of the others); only the idle time of the workers goes.
    """
    built = _refit_jobs(cands, base, splits, est, sigma, options)
    if speculate is None or not runner.parallel:
        outcomes = runner.run([b[3] for b in built])
        return [_reported(assess(c, s, m, oc, base, options, n_tests)) for (c, s, m, _), oc in zip(built, outcomes)]
    pending = runner.submit([b[3] for b in built])
    out: list[Refit | None] = [None] * len(built)
    left = set(range(len(built)))
    while left:
        wait([pending[i].future for i in left], return_when=FIRST_COMPLETED)
        for i in sorted(i for i in left if pending[i].done()):
            left.discard(i)
            c, s, m, _ = built[i]
            r = _reported(assess(c, s, m, pending[i].outcome(), base, options, n_tests))
            out[i] = r
            if options.null_refit and r.accepted:
                speculate[c.effect.name] = runner.submit([_null_job(base, r, splits, est, sigma, options)])[0]
    return out  # type: ignore[return-value]


def _reported(r: Refit) -> Refit:
    """``r``, its outcome written to the progress log."""
    if r.error is not None or r.result is None:
        progress.info("refit with %s failed (%.1f s): %s", r.candidate.effect.name, r.wall_time, r.error)
    else:
        progress.info("refit with %s: validation score %.4g -> %.4g, %s (%.1f s)", r.candidate.effect.name,
                      r.val_before, r.val_after, "passes the rules" if r.passed_rules else "refused", r.wall_time)
    return r


def _null_job(base: Baseline, r: Refit, splits, est, sigma, options) -> FitJob:
    return FitJob(f"null refit of {r.candidate.effect.name}", base.spec,
                  null_start(base.result.parameters, r.result.parameters), splits, est, sigma, options.lags)


def _null_refits(refits: list[Refit], base: Baseline, splits, est, sigma, options, runner,
                 speculative: Mapping[str, Any] | None = None):
    """Null refits of every passing candidate; returns (refits with their null results, better nominal or None).

    ``speculative``: null refits already queued by :func:`_refit` (candidate name -> handle), used where
    they are needed and cancelled where not.

    A null refit "improves the nominal" when its training fit is better than the baseline's by a significant
    likelihood-ratio test (the acceptance test's effective sample sizes, one degree of freedom, level ``alpha``,
    no multiplicity: the question is whether the nominal is at its best, not whether an effect exists).
    """
    speculative = dict(speculative or {})
    passing = [r.val_after for r in refits if r.accepted]
    if not passing:
        for p in speculative.values():
            p.cancel()
        return refits, None
    # candidates that can still be chosen or tie: within ambiguity_max of the best passing validation error
    cut = min(passing) * (1.0 + options.ambiguity_max)
    todo = [i for i, r in enumerate(refits) if r.accepted and r.val_after <= cut]
    names = [refits[i].candidate.effect.name for i in todo]
    for name in set(speculative) - set(names):
        speculative.pop(name).cancel()
    missing = [i for i, n in zip(todo, names) if n not in speculative]
    if missing and speculative:
        queued = runner.submit([_null_job(base, refits[i], splits, est, sigma, options) for i in missing])
    else:
        queued = [_completed_pending(oc) for oc in
                  runner.run([_null_job(base, refits[i], splits, est, sigma, options) for i in missing])]
    speculative.update({refits[i].candidate.effect.name: q for i, q in zip(missing, queued)})
    outcomes = [speculative[n].outcome() for n in names]
    out = list(refits)
    better = None
    for i, oc in zip(todo, outcomes):
        r = refits[i]
        if not oc.usable:
            out[i] = replace(r, null=NullRefit(math.nan, math.nan, False,
                                               str(oc.result.status) if oc.result is not None else "error", False,
                                               oc.error))
            continue
        improved = float(oc.result.cost) < base.cost and \
            lr_test(base.evaluation, oc.evaluation, sigma, 1, 1, options)[1] < options.alpha
        null = NullRefit(float(oc.result.cost), oc.evaluation.score("validation", sigma), True,
                         str(oc.result.status), improved)
        if not improved:
            out[i] = replace(r, null=null)
            continue
        if better is None or float(oc.result.cost) < float(better[0].result.cost):
            better = (oc, r.candidate.effect.name)
        # judged against its own null refit: a gain the nominal reaches without the effect is no discovery
        own = _baseline(base.spec, oc, f"null refit of {r.candidate.effect.name}", sigma)
        r2 = replace(assess(r.candidate, r.spec, r.model, _as_outcome(r), own, options, r.n_tests), null=null)
        if not r2.passed_rules:
            r2 = refused(r2, "the nominal improved: its null refit (started from this candidate's optimum without "
                             "the effect) reaches the gain — an escape from a local optimum, not a discovery")
        out[i] = r2
    return out, better
