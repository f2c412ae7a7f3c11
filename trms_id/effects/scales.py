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
        State trajectory (e.g. discovery's smoothed x̂); gives state RMS/peak and RMS of dx/dt.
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
        if x is None:
            _from_outputs(model, t, np.asarray(y, dtype=float).reshape(t.size, -1), names, rms, peak, rate)
    dt = float(np.median(np.diff(t))) if t.size > 1 else None
    step = integrator.explicit_step(dt) if integrator is not None and dt else None
    return SignalScales(rms, peak, rate, dt, step)


def _from_outputs(model: Model, t: np.ndarray, y: np.ndarray, names: Sequence[str], rms: dict, peak: dict,
                  rate: dict) -> None:
    """Without a state trajectory: states an output equals, and velocities as d(position)/dt.

    A velocity's RMS is the RMS of the measured position's finite-difference derivative (dq/dt = v
    exactly); the position's rate scale is the same number. Noise adds σ·√2/dt to that RMS, which is
    small against any velocity a record worth fitting contains.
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
        rms.setdefault(o.state, float(np.sqrt(np.mean(col[ok] ** 2))))
        peak.setdefault(o.state, float(np.max(np.abs(col[ok]))))
        st = r.state(o.state)
        if st.kind == "position" and st.partner is not None:
            i, d = model.state_names.index(o.state), model.state_names.index(st.partner)
            if bool(ca.is_equal(model.ode[i], model.x[d])):  # dq/dt = v exactly
                dq = np.gradient(col[ok], t[ok])
                rate.setdefault(o.state, float(np.sqrt(np.mean(dq ** 2))))
                rms.setdefault(st.partner, rate[o.state])
                peak.setdefault(st.partner, float(np.max(np.abs(dq))))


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
