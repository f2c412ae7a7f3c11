"""Refits of augmented and null models, run in this process or in parallel worker processes.

A refit (or null refit) is a full estimation plus the held-out evaluation and the residual tests of its
training free run. Refits are independent of each other, so :class:`FitRunner` runs them in a
``concurrent.futures`` process pool (``DiscoveryOptions.workers``, default 2). A refit that raises is a
failed step with its reason (:attr:`FitOutcome.error`), never an exception of the loop; a pool that cannot
be used (a model that does not pickle, a worker that died) falls back to refitting in this process.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing
import pickle
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

import numpy as np
from threadpoolctl import threadpool_limits

from ..estimation import EstimationOptions, Experiment, estimate
from ..params import ParameterSet
from .evaluation import SplitEvaluation, evaluate_splits, run_residual_tests
from .spec import ModelSpec

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class FitJob:
    """One estimation to run: a structure, its start, the data and the options."""

    label: str
    spec: ModelSpec
    start: ParameterSet
    splits: Mapping[str, tuple[Experiment, ...]] = field(repr=False)
    options: EstimationOptions = field(repr=False)
    sigma: Mapping[str, float] = field(default_factory=dict)
    lags: int = 25


@dataclass(frozen=True, eq=False)
class FitOutcome:
    """What a :class:`FitJob` produced; ``error`` is set (and the rest None/empty) when it raised."""

    label: str
    result: Any = field(repr=False, default=None)
    evaluation: SplitEvaluation | None = field(repr=False, default=None)
    tests: Mapping[str, Any] = field(repr=False, default_factory=dict)
    error: str | None = None
    wall_time: float = 0.0
    peak_mb: float = float("nan")  # peak resident memory of the process that ran the job (VmHWM), MiB

    @property
    def ok(self) -> bool:
        return self.error is None and self.result is not None

    @property
    def usable(self) -> bool:
        """Converged, with a finite training cost and finite training free runs that do not depend on the
        integration step (:func:`~trms_id.estimation.diagnostics.step_findings`)."""
        return (self.ok and bool(self.result.success) and math.isfinite(float(self.result.cost))
                and self.evaluation is not None and self.evaluation.finite("train") and not self.step_dependent)

    @property
    def step_dependent(self) -> str | None:
        """The message of the first ``step_dependent`` finding of the fit, or None."""
        diag = getattr(self.result, "diagnostics", None) if self.result is not None else None
        return next((f.message for f in getattr(diag, "findings", ()) if f.kind == "step_dependent"), None)


def run_fit_job(job: FitJob) -> FitOutcome:
    """Estimate, evaluate every split and test the training residuals (module level: runs in workers)."""
    t0 = time.perf_counter()
    try:
        model = job.spec.build()
        res = estimate(model, job.splits["train"], job.start, job.options)
        ev = evaluate_splits(model, res.parameters, job.splits, res, job.options)
        tests = run_residual_tests(ev, "train", job.sigma, job.lags)
        return FitOutcome(job.label, res, ev, tests, None, time.perf_counter() - t0, _vm_hwm_mb())
    except Exception as exc:  # noqa: BLE001 - a refit that raises is that step failing, with its reason
        log.warning("%s failed: %s: %s", job.label, type(exc).__name__, exc)
        return FitOutcome(job.label, error=f"{type(exc).__name__}: {exc}", wall_time=time.perf_counter() - t0,
                          peak_mb=_vm_hwm_mb())


class Pending:
    """A submitted :class:`FitJob`: its future, and the job itself to run it here when the pool breaks."""

    def __init__(self, runner: "FitRunner", job: FitJob, future: Future) -> None:
        self.runner, self.job, self.future = runner, job, future

    def done(self) -> bool:
        return self.future.done()

    def cancel(self) -> None:
        """Drop a job whose outcome is no longer needed (a running one finishes and is ignored)."""
        self.future.cancel()

    def outcome(self) -> FitOutcome:
        """The job's outcome (waits for it); a broken pool refits it in this process."""
        try:
            out = self.future.result()
        except (BrokenProcessPool, OSError, pickle.PicklingError) as exc:
            log.warning("refit worker pool failed (%s); refitting %s in this process", exc, self.job.label)
            self.runner._broken()
            out = run_fit_job(self.job)
            self.future = _completed(out)
        self.runner._note_peak(out)
        return out


def _completed(outcome: FitOutcome) -> Future:
    f: Future = Future()
    f.set_result(outcome)
    return f


class FitRunner:
    """Runs fit jobs serially or on a lazily started process pool of ``workers`` processes.

    :meth:`run` runs a batch and returns its outcomes; :meth:`submit` queues jobs and returns at once
    (:class:`Pending` handles), so the loop can keep both workers busy — a null refit queued as soon as its
    candidate's refit passes, the nominal multistart next to the first refits — instead of waiting for the
    slowest job of each batch.
    """

    def __init__(self, workers: int = 1) -> None:
        self.workers = int(workers)
        self._pool: ProcessPoolExecutor | None = None
        self._pool_failed = False
        self.jobs_run = 0
        self.worker_peak_mb = float("nan")  # largest peak memory a worker process reported

    def __enter__(self) -> "FitRunner":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is not None:
            # an interrupt (Ctrl-C, SIGTERM) or an error: the running refits' results are not wanted, and a
            # shutdown that waits for them can take minutes — the workers are stopped at once
            self._terminate_workers()
        self.close()

    def _terminate_workers(self) -> None:
        pool = self._pool
        if pool is None:
            return
        for proc in list(getattr(pool, "_processes", {}).values()):  # the executor keeps no public handle
            with contextlib.suppress(Exception):
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None

    @property
    def parallel(self) -> bool:
        """Jobs run in worker processes (more than one worker, and the pool has not failed)."""
        return self.workers > 1 and not self._pool_failed

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _broken(self) -> None:
        self._pool_failed = True
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def _note_peak(self, out: FitOutcome) -> None:
        if math.isfinite(out.peak_mb) and not (math.isfinite(self.worker_peak_mb) and
                                               self.worker_peak_mb >= out.peak_mb):
            self.worker_peak_mb = out.peak_mb

    def submit(self, jobs: Sequence[FitJob]) -> list[Pending]:
        """Queue ``jobs`` on the pool (run them here at once when it cannot be used); handles in job order."""
        jobs = list(jobs)
        self.jobs_run += len(jobs)
        if not self.parallel:
            return [Pending(self, j, _completed(run_fit_job(j))) for j in jobs]
        # Two solver processes on two cores: each one evaluates its shooting intervals on one thread.
        jobs = [replace(j, options=replace(j.options, threads=1)) for j in jobs]
        try:
            pickle.dumps(jobs)
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            log.info("refits run in this process (the model does not pickle: %s)", exc)
            self._pool_failed = True
            return [Pending(self, j, _completed(run_fit_job(j))) for j in jobs]
        try:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=_context(),
                                                 initializer=_one_blas_thread)
            return [Pending(self, j, self._pool.submit(run_fit_job, j)) for j in jobs]
        except (BrokenProcessPool, OSError, RuntimeError) as exc:
            log.warning("refit worker pool failed (%s); refitting in this process", exc)
            self._broken()
            return [Pending(self, j, _completed(run_fit_job(j))) for j in jobs]

    def run(self, jobs: Sequence[FitJob]) -> list[FitOutcome]:
        """Outcomes in the order of ``jobs``. A single job runs in this process while no pool is up (nothing to run
        meanwhile); once the workers exist it goes to them (they ignore SIGINT), so that a Ctrl-C does not land in
        this process's solve of a null refit. Some other solve of this process can still take it on a loaded
        machine: CasADi then prints its own "KeyboardInterruptException" warning beside the clean stop."""
        jobs = list(jobs)
        if not self.parallel or (len(jobs) <= 1 and self._pool is None):
            self.jobs_run += len(jobs)
            return [run_fit_job(j) for j in jobs]
        return [p.outcome() for p in self.submit(jobs)]


def _one_blas_thread() -> None:
    """Worker start-up: one BLAS thread (see :func:`single_blas_thread`), and Ctrl-C left to the main process
    (a terminal sends SIGINT to the whole process group: each worker printed a KeyboardInterrupt traceback with
    its CasADi arguments; the main process stops the workers itself, :meth:`FitRunner.__exit__`)."""
    threadpool_limits(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def single_blas_thread(parallel: bool):
    """Limit BLAS to one thread while refit workers share the cores (a no-op context when ``parallel`` is False).

    OpenBLAS threads its level-1 products above a few thousand elements and its threads spin for a core. With
    every core already running a refit, each ``f @ b`` of the main process then waits for a time slice: on the
    EMPS record (12 400 samples) one Burg AR fit of the LR test took 1 s instead of 1 ms, 3.6 s of a 15 s run.
    """
    return threadpool_limits(1) if parallel else contextlib.nullcontext()


def _context():
    """Fork where there is one (POSIX): workers inherit the loaded models and need no ``__main__`` guard in the
    caller's script; spawn elsewhere."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def start_parameters(aug_params: ParameterSet, fitted: ParameterSet, names: Sequence[str] = (),
                     estimate_values: Sequence[float] = ()) -> ParameterSet:
    """Start of a refit: the fitted values (and bounds, free flags) of every parameter ``aug_params`` shares
    with ``fitted``, and the candidate parameters ``names`` at ``estimate_values`` (clipped to their bounds)."""
    P = aug_params
    for p in fitted:
        if p.name in P:
            P = P.updated(p.name, value=p.value, lower=p.lower, upper=p.upper, vary=p.vary, scale=p.scale)
    for name, val in zip(names, estimate_values):
        q = P[name]
        v = float(np.clip(val, q.lower, q.upper)) if math.isfinite(val) else q.value
        scale = abs(v) if v != 0 else q.typical
        P = P.updated(name, value=v, vary=True, scale=scale)
    return P


def null_start(nominal_params: ParameterSet, refit_params: ParameterSet) -> ParameterSet:
    """Start of a null refit: the nominal model at the candidate refit's optimum with the effect removed.

    Every nominal parameter takes its value in the augmented refit (clipped to the nominal bounds); the
    effect's own parameters do not exist in the nominal model, which is the effect at its neutral value.
    """
    P = nominal_params
    for p in nominal_params:
        if p.name in refit_params and p.vary:
            v = float(np.clip(refit_params[p.name].value, p.lower, p.upper))
            P = P.updated(p.name, value=v)
    return P


def _vm_hwm_mb() -> float:
    """Peak resident memory of this process (VmHWM of /proc/self/status), MiB; NaN where there is none.

    (``ru_maxrss`` of a forked worker starts at the parent's peak, so it cannot tell the worker's own.)"""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def peak_memory_mb(runner: "FitRunner | None" = None) -> dict[str, float]:
    """Peak resident memory, MiB: this process, and the largest a refit worker process reported."""
    own = _vm_hwm_mb()
    if not math.isfinite(own):
        try:
            import resource

            own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        except ImportError:  # pragma: no cover - not on POSIX
            own = float("nan")
    out = {"process": own}
    if runner is not None and math.isfinite(runner.worker_peak_mb):
        out["largest_worker"] = runner.worker_peak_mb
    return out


def done(outcome: FitOutcome) -> "_Done":
    """A handle of an outcome already computed (the interface of :class:`Pending`)."""
    return _Done(outcome)


class _Done:
    def __init__(self, outcome: FitOutcome) -> None:
        self._outcome = outcome

    def done(self) -> bool:
        return True

    def cancel(self) -> None:
        pass

    def outcome(self) -> FitOutcome:
        return self._outcome
