"""Free-run (single-shooting) simulation of an experiment and output-error metrics."""

from __future__ import annotations

import dataclasses
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..integrators import IntegratorOptions
from ..models.base import Model
from ..params import ParameterSet
from ..simulation import Simulation, parameter_vector, simulate
from .experiment import Experiment


def free_run(model: Model, experiment: Experiment, params: ParameterSet | Mapping[str, float] | np.ndarray | None,
             x0: Mapping[str, float] | np.ndarray | None, integrator: IntegratorOptions | None = None) -> Simulation:
    """Simulate ``experiment``'s inputs from ``x0`` with ``params`` (no state feedback from the data).

    Parameters
    ----------
    params : ParameterSet, mapping name -> value, or (np,) array
        Parameter values (model defaults for names not given). A ParameterSet is used as it is,
        with its own bounds: a config may widen the model's default bounds, and the values fitted
        inside the widened bounds must simulate without being re-checked against the defaults.
    x0 : mapping state -> value or (nx,) array
        Initial state (experiment ``x0`` / model defaults for states not given).
    integrator : IntegratorOptions, optional
        Must match the estimator's to reproduce its predictions exactly.

    Returns
    -------
    Simulation
        With algebraic variables solved at every sample for the input held from that sample on
        (the convention of the estimator's output residuals).
    """
    if isinstance(x0, Mapping):
        x0 = {**experiment.x0, **x0}
    elif x0 is None:
        x0 = experiment.x0
    sim = simulate(model, experiment.t, experiment.u, params, x0, experiment.integrator(integrator))
    if model.is_dae and model.explicit_algebraics() is None:
        # simulate() reports the integrator's end-of-step z; re-solve at each sample with its own input.
        g = ca.Function("g", [model.z, ca.vertcat(model.x, model.u, model.p)], [model.alg])
        root = ca.rootfinder("z_sample", "newton", g)
        pvec = parameter_vector(model, params)
        Z = np.zeros_like(sim.z)
        for k in range(sim.t.size):
            Z[k] = np.asarray(root(sim.z[k], np.concatenate([sim.x[k], sim.u[k], pvec]))).ravel()
        Y = np.asarray(model.f_out.map(sim.t.size)(sim.x.T, Z.T, sim.u.T if model.nu else np.zeros((0, sim.t.size)),
                                                   ca.repmat(ca.DM(pvec), 1, sim.t.size))).T
        sim = dataclasses.replace(sim, z=Z, y=Y.reshape(sim.t.size, model.ny))
    return sim


def metrics(y_meas: np.ndarray, y_sim: np.ndarray, names: Sequence[str] | None = None) -> dict[str, dict[str, float]]:
    """Output-error metrics per output column.

    Returns ``{name: {"mse", "rmse", "nrmse", "fit_percent"}}`` where NRMSE = RMSE / std(y_meas)
    and fit % = 100·(1 − |y − ŷ| / |y − mean(y)|) (the system-identification "fit"). NaN where the
    simulation is not finite or the measurement is constant.
    """
    ym = np.asarray(y_meas, dtype=float)
    ys = np.asarray(y_sim, dtype=float)
    if ym.ndim == 1:
        ym = ym[:, None]
    if ys.ndim == 1:
        ys = ys[:, None]
    if ym.shape != ys.shape:
        raise ValueError(f"metrics: measured {ym.shape} and simulated {ys.shape} outputs differ in shape")
    names = list(names) if names is not None else [f"y{i}" for i in range(ym.shape[1])]
    out = {}
    for j, name in enumerate(names):
        err = ys[:, j] - ym[:, j]
        with np.errstate(over="ignore"):  # a diverged free run has a huge (possibly inf) error
            mse = float(np.mean(err ** 2)) if np.all(np.isfinite(err)) else float("nan")
        rmse = float(np.sqrt(mse))
        std = float(np.std(ym[:, j]))
        dev = float(np.linalg.norm(ym[:, j] - np.mean(ym[:, j])))
        out[name] = {
            "mse": mse,
            "rmse": rmse,
            "nrmse": rmse / std if std > 0 else float("nan"),
            "fit_percent": 100.0 * (1.0 - np.sqrt(mse * ym.shape[0]) / dev) if dev > 0 else float("nan"),
        }
    return out
