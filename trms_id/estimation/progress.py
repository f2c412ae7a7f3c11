"""Live solver progress: one :class:`IterationInfo` per IPOPT iteration, passed to a user callback."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import casadi as ca


@dataclass(frozen=True)
class IterationInfo:
    """State of one IPOPT iteration.

    Attributes
    ----------
    iteration : int
        IPOPT iteration number (0 = starting point).
    objective : float
        Weighted least-squares cost ``1/2 Σ w (ŷ − y)²`` at the iterate.
    inf_pr : float
        Primal infeasibility (largest continuity-gap violation, scaled states).
    inf_du : float
        Dual infeasibility (IPOPT's scaled optimality error).
    start : int
        Multistart index.
    elapsed : float
        Seconds since this start began.
    """

    iteration: int
    objective: float
    inf_pr: float
    inf_du: float
    start: int = 0
    elapsed: float = 0.0

    def to_dict(self) -> dict:
        return {"iteration": self.iteration, "objective": self.objective, "inf_pr": self.inf_pr,
                "inf_du": self.inf_du, "start": self.start, "elapsed": self.elapsed}


class IterationRecorder(ca.Callback):
    """CasADi ``iteration_callback``: reads IPOPT's own iteration statistics and forwards them.

    IPOPT's intermediate callback records ``obj``, ``inf_pr`` and ``inf_du`` in the solver's
    statistics before CasADi calls this object, so ``solver.stats()`` already holds the current
    iteration — no extra model evaluation is needed (overhead: one small dict per iteration).
    """

    def __init__(self, n: int, m: int, cost_factor: float) -> None:
        ca.Callback.__init__(self)
        self._n, self._m = n, m
        self.cost_factor = cost_factor
        self.solver: ca.Function | None = None
        self.progress: Callable[[IterationInfo], object] | None = None
        self.start = 0
        self.t0 = time.perf_counter()
        self.history: list[IterationInfo] = []
        self.error: BaseException | None = None
        # returns a pending KeyboardInterrupt (or similar) caught during a model evaluation
        self.interrupt: Callable[[], BaseException | None] | None = None
        # sees (iteration, inf_pr, inf_du) every iteration (the NLP's Gauss-Newton stall monitor)
        self.observer: Callable[[int, float, float], None] | None = None
        # a solve phase that continues an earlier one (the shooting fallback) numbers its iterations on
        self.offset = 0
        # true when the NLP asks to end the solve (a Gauss-Newton stall handed to the shooting fallback)
        self.stop: Callable[[], bool] | None = None
        self.construct("iteration_recorder", {})

    def reset(self, start: int, progress: Callable[[IterationInfo], object] | None, offset: int = 0,
              t0: float | None = None) -> None:
        self.start = start
        self.progress = progress
        self.history = []
        self.error = None
        self.offset = offset
        self.t0 = time.perf_counter() if t0 is None else t0

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.dense(1, 1)
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._n, 1)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._m, 1)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        try:
            return self._eval()
        except BaseException as exc:  # an interrupt landing in this callback: stop the solve, re-raised after it
            self.error = exc
            return [1]

    def _eval(self):
        if self.solver is None:
            return [0]
        its = self.solver.stats().get("iterations", {})
        if not its or not its.get("obj"):
            return [0]
        info = IterationInfo(len(its["obj"]) - 1 + self.offset, float(its["obj"][-1]) * self.cost_factor,
                             float(its["inf_pr"][-1]), float(its["inf_du"][-1]), self.start,
                             time.perf_counter() - self.t0)
        self.history.append(info)
        if self.observer is not None:
            self.observer(info.iteration - self.offset, info.inf_pr, info.inf_du)
        if self.progress is not None:
            try:
                self.progress(info)
            except BaseException as exc:  # a failing (or interrupted) hook stops the solve; re-raised after it
                self.error = exc
                return [1]
        if self.interrupt is not None and self.interrupt() is not None:
            return [1]
        if self.stop is not None and self.stop():
            return [1]
        return [0]
