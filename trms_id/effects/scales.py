"""Typical magnitudes of a model's signals, from which the generic effects size their grids and bounds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..integrators import IntegratorOptions
from ..models.base import Model


@dataclass(frozen=True)
class SignalScales:
    """Typical magnitudes of signals (RMS and peak |·|), of state derivatives, and the sample time.

    Every lookup falls back to 1.0 (in the signal's unit) for a signal without data, so that a library
    can be built from the model alone; pass scales from data (:func:`signal_scales`) for grids that fit
    the recording (a Coulomb smoothing width of 1 % of the typical speed, a delay of a few samples).

    Attributes
    ----------
    rms, peak : mapping name -> float
        RMS and max |x| of states, inputs and outputs (in their units).
    rate : mapping state -> float
        RMS of dx/dt along the data (the unit of the state's equation).
    dt : float or None
        Sample time (s).
    step : float or None
        Step of the explicit integrator the fits use (s; None for an adaptive or implicit one). A candidate's
        fastest internal pole must be stable at this step: see :data:`trms_id.effects.generic.PADE2_RK4_STEPS`.
    """

    rms: Mapping[str, float] = field(default_factory=dict)
    peak: Mapping[str, float] = field(default_factory=dict)
    rate: Mapping[str, float] = field(default_factory=dict)
    dt: float | None = None
    step: float | None = None

    @staticmethod
    def _get(table: Mapping[str, float], name: str | None, default: float = 1.0) -> float:
        v = table.get(name) if name is not None else None
        return float(v) if v is not None and math.isfinite(v) and v > 0 else default

    def size(self, name: str | None) -> float:
        """RMS magnitude of ``name`` (1.0 when unknown)."""
        return self._get(self.rms, name)

    def top(self, name: str | None) -> float:
        """Peak magnitude of ``name`` (falls back to 2·RMS, then 1.0)."""
        return self._get(self.peak, name, 2.0 * self.size(name) if name in self.rms else 1.0)

    def speed(self, state: str | None) -> float:
        """RMS of d(state)/dt (1.0 when unknown)."""
        return self._get(self.rate, state)

    def to_dict(self) -> dict:
        return {"rms": dict(self.rms), "peak": dict(self.peak), "rate": dict(self.rate), "dt": self.dt,
                "step": self.step}


def signal_scales(model: Model, t: np.ndarray, x: np.ndarray | None = None, u: np.ndarray | None = None,
                  y: np.ndarray | None = None, outputs: Sequence[str] | None = None,
                  integrator: IntegratorOptions | None = None) -> SignalScales:
    """Scales from one trajectory: smoothed states x (N, nx), inputs u (N, nu), measured outputs y (N, ny').

    Parameters
    ----------
    model : Model
    t : (N,) array
        Sample times (s).
    x : (N, nx) array, optional
        State trajectory (e.g. discovery's smoothed x̂ or the nominal's free run); gives state RMS/peak and RMS
        of dx/dt — except for the states ``y`` measures and the velocities of measured positions, which are
        sized from ``y`` (:func:`_from_outputs`).
    u : (N, nu) array, optional
    y : (N, k) array, optional
        Measured outputs, columns named by ``outputs`` (default: every model output).
    integrator : IntegratorOptions, optional
        The fits' integrator: its explicit step over the sample time is :attr:`SignalScales.step`.
    """
    t = np.asarray(t, dtype=float)
    rms: dict[str, float] = {}
    peak: dict[str, float] = {}
    rate: dict[str, float] = {}

    def put(names, arr):
        arr = np.asarray(arr, dtype=float)
        if arr.ndim == 1:
            arr = arr[:, None]
        for j, n in enumerate(names):
            col = arr[:, j]
            col = col[np.isfinite(col)]
            if col.size:
                rms[n] = float(np.sqrt(np.mean(col ** 2)))
                peak[n] = float(np.max(np.abs(col)))

    if x is not None:
        x = np.asarray(x, dtype=float)
        put(model.state_names, x)
        if t.size > 2:
            dx = np.gradient(x, t, axis=0)
            for j, n in enumerate(model.state_names):
                col = dx[:, j][np.isfinite(dx[:, j])]
                if col.size:
                    rate[n] = float(np.sqrt(np.mean(col ** 2)))
    if u is not None:
        put(model.input_names, u)
    if y is not None:
        names = tuple(outputs) if outputs is not None else model.output_names
        put(names, y)
        # What the record measures is sized from the record, also beside a model trajectory: a nominal fit can
        # leave an unmeasured velocity chattering at the integrator's stability limit while its measured position
        # fits (a two-mass drive's load speed read RMS 9e4 rad/s against 1.6 from d(load angle)/dt), and a
        # friction width sized from that (74 rad/s) could not be found (stop 26).
        _from_outputs(model, t, np.asarray(y, dtype=float).reshape(t.size, -1), names, rms, peak, rate)
    dt = float(np.median(np.diff(t))) if t.size > 1 else None
    step = integrator.explicit_step(dt) if integrator is not None and dt else None
    return SignalScales(rms, peak, rate, dt, step)


def _from_outputs(model: Model, t: np.ndarray, y: np.ndarray, names: Sequence[str], rms: dict, peak: dict,
                  rate: dict) -> None:
    """States an output equals, and velocities as d(position)/dt, from the record (over any model trajectory).

    A velocity's RMS is the RMS of the measured position's derivative (dq/dt = v exactly), a local quadratic
    (Savitzky–Golay) fit over :data:`DERIVATIVE_WINDOW` samples, whose noise is ≈ 0.03·σ/dt for white noise σ
    (a central difference passes σ/(√2·dt)); the position's rate scale is the same number.
    """
    import casadi as ca

    from ..models.roles import roles

    r = roles(model)
    for j, name in enumerate(names):
        if name not in model.output_names:
            continue
        o = r.output(name)
        if o.state is None or not o.direct:
            continue
        col = y[:, j]
        ok = np.isfinite(col)
        if ok.sum() < 3:
            continue
        rms[o.state] = float(np.sqrt(np.mean(col[ok] ** 2)))
        peak[o.state] = float(np.max(np.abs(col[ok])))
        st = r.state(o.state)
        if st.kind == "position" and st.partner is not None:
            i, d = model.state_names.index(o.state), model.state_names.index(st.partner)
            if bool(ca.is_equal(model.ode[i], model.x[d])):  # dq/dt = v exactly
                dq = _derivative(col[ok], t[ok])
                rate[o.state] = float(np.sqrt(np.mean(dq ** 2)))
                rms[st.partner] = rate[o.state]
                peak[st.partner] = float(np.max(np.abs(dq)))


#: samples of the local quadratic fit that differentiates a measured position (odd)
DERIVATIVE_WINDOW = 11


def _derivative(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt of a sampled record: Savitzky–Golay (quadratic, :data:`DERIVATIVE_WINDOW` samples) on a uniform
    grid, central differences on a short or non-uniform one."""
    from scipy.signal import savgol_filter

    dts = np.diff(t)
    if y.size < DERIVATIVE_WINDOW or not np.allclose(dts, dts[0], rtol=1e-6, atol=0.0):
        return np.gradient(y, t)
    return savgol_filter(y, DERIVATIVE_WINDOW, 2, deriv=1, delta=float(dts[0]))


def merge_scales(parts: Sequence[SignalScales]) -> SignalScales:
    """Scales over several experiments: the largest RMS, peak and rate of each signal, the median dt, the
    largest integrator step."""
    rms: dict[str, float] = {}
    peak: dict[str, float] = {}
    rate: dict[str, float] = {}
    for p in parts:
        for dst, src in ((rms, p.rms), (peak, p.peak), (rate, p.rate)):
            for k, v in src.items():
                dst[k] = max(dst.get(k, 0.0), float(v))
    dts = [p.dt for p in parts if p.dt]
    steps = [p.step for p in parts if p.step]
    return SignalScales(rms, peak, rate, float(np.median(dts)) if dts else None, max(steps) if steps else None)
