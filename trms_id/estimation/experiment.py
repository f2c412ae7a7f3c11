"""One recorded or synthetic run prepared for estimation: time, inputs and measured outputs in model units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..data import Dataset
from ..errors import DataError, EstimationError
from ..integrators import IntegratorOptions, with_hold
from ..models.base import Model


def _float_array(name: str, where: str, value) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise EstimationError(f"{where}: field {name} is not numeric") from None
    return arr


@dataclass(frozen=True, eq=False)  # arrays: compare by identity, not elementwise
class Experiment:
    """A run of the device: uniform time grid, inputs (held or interpolated between samples) and measured outputs.

    Parameters
    ----------
    name : str
        Identifier used in messages and reports.
    t : (N,) array
        Sample times in s, strictly increasing and uniform, N >= 2.
    u : (N, nu) array or None
        Inputs in model units, columns in ``model.input_names`` order; ``u[k]`` is held over
        ``[t[k], t[k+1])``. A 1-D array is taken as a single input column; None means no inputs.
    y : (N, len(outputs)) array
        Measured outputs in model units; a 1-D array is taken as one output column.
    outputs : tuple of str
        Which model outputs the columns of ``y`` are (a subset of ``model.output_names``).
    x0 : mapping state name -> float
        Initial-state values (for fixed entries) or guesses (for estimated entries); states not
        named here start at the model's default ``Signal.initial``.
    x0_free : "all", "none" or tuple of state names
        Which initial-state entries the estimator frees.
    input_hold : {"zoh", "foh"} or None
        How the inputs go between samples in every simulation of this record: held (zero-order) or
        interpolated linearly (first-order hold). None: the integrator options' choice (zoh by default).
    """

    name: str
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    outputs: tuple[str, ...]
    x0: Mapping[str, float] = field(default_factory=dict)
    x0_free: tuple[str, ...] | str = "all"
    input_hold: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise EstimationError(f"experiment name must be a non-empty string, got {self.name!r}")
        where = f"experiment {self.name!r}"
        t = _float_array("t", where, self.t).ravel()
        if t.size < 2:
            raise EstimationError(f"{where}: field t needs at least 2 samples, got {t.size}")
        if not np.all(np.isfinite(t)):
            raise EstimationError(f"{where}: field t contains NaN or inf")
        dt = np.diff(t)
        if not np.all(dt > 0):
            raise EstimationError(f"{where}: field t must be strictly increasing")
        h = float(np.mean(dt))
        if np.max(np.abs(dt - h)) > 1e-6 * h + 1e-12:
            raise EstimationError(f"{where}: field t must be uniform (sample times vary by "
                                  f"{np.max(np.abs(dt - h)):.3g} s around {h:.6g} s)")
        n = t.size
        if isinstance(self.outputs, str):
            outputs = (self.outputs,)
        else:
            try:
                outputs = tuple(self.outputs)
            except TypeError:
                raise EstimationError(f"{where}: field outputs must be a sequence of output names") from None
        if not outputs:
            raise EstimationError(f"{where}: field outputs is empty; at least one measured output is needed")
        if not all(isinstance(o, str) for o in outputs):
            raise EstimationError(f"{where}: field outputs must contain output names (str), got {outputs!r}")
        dup = sorted({o for o in outputs if outputs.count(o) > 1})
        if dup:
            raise EstimationError(f"{where}: field outputs names {', '.join(dup)} twice")
        y = _float_array("y", where, self.y)
        if y.ndim == 1:
            y = y[:, None]
        if y.shape != (n, len(outputs)):
            raise EstimationError(f"{where}: field y has shape {y.shape}, expected ({n}, {len(outputs)}) "
                                  f"(one row per sample, one column per output {', '.join(outputs)})")
        bad = np.where(~np.all(np.isfinite(y), axis=0))[0]
        if bad.size:
            raise EstimationError(f"{where}: field y column {outputs[bad[0]]!r} contains NaN or inf")
        u = np.zeros((n, 0)) if self.u is None else _float_array("u", where, self.u)
        if u.ndim == 1:
            u = u[:, None] if u.size else np.zeros((n, 0))
        if u.ndim != 2 or u.shape[0] != n:
            raise EstimationError(f"{where}: field u has shape {u.shape}, expected ({n}, nu)")
        if not np.all(np.isfinite(u)):
            raise EstimationError(f"{where}: field u contains NaN or inf")
        if not isinstance(self.x0, Mapping):
            raise EstimationError(f"{where}: field x0 must be a mapping state name -> value")
        x0 = {}
        for k, v in self.x0.items():
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise EstimationError(f"{where}: field x0[{k!r}] is not a number: {v!r}") from None
            if not math.isfinite(fv):
                raise EstimationError(f"{where}: field x0[{k!r}] is not finite")
            x0[str(k)] = fv
        free = self.x0_free
        if isinstance(free, str):
            if free not in ("all", "none"):
                free = (free,)
        else:
            try:
                free = tuple(free)
            except TypeError:
                raise EstimationError(f"{where}: field x0_free must be 'all', 'none' or state names") from None
            if not all(isinstance(s, str) for s in free):
                raise EstimationError(f"{where}: field x0_free must contain state names, got {free!r}")
        if self.input_hold not in (None, "zoh", "foh"):
            raise EstimationError(f"{where}: field input_hold must be 'zoh' or 'foh', got {self.input_hold!r}")
        for attr, val in (("t", t), ("u", u), ("y", y), ("outputs", outputs), ("x0", x0), ("x0_free", free)):
            object.__setattr__(self, attr, val)
        for arr in (t, u, y):
            arr.setflags(write=False)

    @property
    def n(self) -> int:
        """Number of samples N."""
        return self.t.size

    @property
    def dt(self) -> float:
        """Sample time in s (mean spacing, as :func:`trms_id.simulation.simulate` uses it)."""
        return float(np.mean(np.diff(self.t)))

    def integrator(self, opts: IntegratorOptions | None) -> IntegratorOptions:
        """The integrator options every simulation of this record uses: ``opts`` with its input hold."""
        return with_hold(opts, self.input_hold)

    def free_states(self, model: Model) -> tuple[str, ...]:
        """State names whose initial value is estimated, in model order."""
        if self.x0_free == "all":
            return model.state_names
        if self.x0_free == "none":
            return ()
        return tuple(s for s in model.state_names if s in self.x0_free)

    def initial_state(self, model: Model) -> np.ndarray:
        """(nx,) initial state: model defaults overridden by ``x0``."""
        return np.array([self.x0.get(s.name, s.initial) for s in model.states], dtype=float)

    def check_against(self, model: Model) -> None:
        """Raise :class:`EstimationError` if the experiment does not fit ``model`` (names, shapes)."""
        where = f"experiment {self.name!r}"
        unknown = [o for o in self.outputs if o not in model.output_names]
        if unknown:
            raise EstimationError(f"{where}: field outputs names unknown output {unknown[0]!r} "
                                  f"(model {model.name} outputs: {', '.join(model.output_names) or 'none'})")
        if self.u.shape[1] != model.nu:
            raise EstimationError(f"{where}: field u has {self.u.shape[1]} column(s), model {model.name} has "
                                  f"{model.nu} input(s) ({', '.join(model.input_names) or 'none'})")
        unknown = [s for s in self.x0 if s not in model.state_names]
        if unknown:
            raise EstimationError(f"{where}: field x0 names unknown state {unknown[0]!r} "
                                  f"(states: {', '.join(model.state_names)})")
        if isinstance(self.x0_free, tuple):
            unknown = [s for s in self.x0_free if s not in model.state_names]
            if unknown:
                raise EstimationError(f"{where}: field x0_free names unknown state {unknown[0]!r} "
                                      f"(states: {', '.join(model.state_names)})")

    @classmethod
    def from_dataset(cls, ds: Dataset, model: Model, outputs: Sequence[str] | None = None,
                     x0: Mapping[str, float] | None = None, x0_free: tuple[str, ...] | str = "all") -> "Experiment":
        """An experiment from a :class:`~trms_id.data.Dataset` whose columns are named like the model signals.

        ``outputs`` defaults to every model output present in the dataset. ``x0`` defaults to the
        first sample of every dataset column named like a model state (a measured initial state).
        """
        where = f"experiment {ds.name!r}"
        try:
            u = ds.columns(model.input_names)
        except DataError as exc:
            raise EstimationError(f"{where}: field u: {exc}") from None
        if outputs is None:
            outputs = tuple(o for o in model.output_names if o in ds.signals)
            if not outputs:
                raise EstimationError(f"{where}: field outputs: dataset has none of the model outputs "
                                      f"{', '.join(model.output_names)} (columns: {', '.join(ds.names)})")
        outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        try:
            y = ds.columns(outputs)
        except DataError as exc:
            raise EstimationError(f"{where}: field y: {exc}") from None
        if x0 is None:
            x0 = {s: float(ds[s][0]) for s in model.state_names if s in ds.signals}
        exp = cls(ds.name, ds.t, u, y, outputs, dict(x0), x0_free)
        exp.check_against(model)
        return exp
