"""Synthetic datasets: simulate a model on known inputs with known parameters, then corrupt the outputs."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from .dataset import Dataset, validate_dataset
from ..errors import ConfigError, ModelError
from .inputs import DEFAULT_DT, generate, get_experiment, time_grid
from ..integrators import IntegratorOptions
from ..models.base import Model, System
from ..models.registry import build_model
from .noise import corrupt, noise_meta, parse_noise
from ..simulation import initial_state, parameter_vector, simulate


def make_synthetic(
    model: Model | System | str,
    experiment: str | None = None,
    *,
    inputs: Mapping[str, Any] | None = None,
    true_params: Mapping[str, float] | None = None,
    x0: Mapping[str, float] | np.ndarray | None = None,
    noise: Mapping[str, Any] | None = None,
    seed: int = 0,
    duration: float | None = None,
    dt: float = DEFAULT_DT,
    decimate: int = 1,
    integrator: IntegratorOptions | None = None,
    name: str | None = None,
) -> Dataset:
    """Simulate ``model`` and return a dataset of its inputs and (noisy) outputs, truth in ``meta``.

    Parameters
    ----------
    model : Model, System or str
        A built model, a system, or a registry name (built with its default terms).
    experiment : str, optional
        A named experiment of :mod:`trms_id.data.inputs` (e.g. ``"rahideh_mode_1"``). Give this or ``inputs``.
    inputs : mapping input name → spec or (N,) array, optional
        Input signals: :func:`trms_id.data.inputs.generate` specs, or arrays sampled every ``dt``.
    true_params : mapping, optional
        Parameter values (by name) overriding the model defaults; the full vector is recorded.
    x0 : mapping or (nx,) array, optional
        Initial state (default: the model's).
    noise : mapping signal → noise settings, optional
        See :class:`trms_id.data.noise.SignalNoise`; applied at the stored samples. ``None``: clean data.
    seed : int
        Seed of the measurement noise.
    duration : float, optional
        Record length in s (default: the experiment's; required for input specs).
    dt : float
        Simulation sample time in s; inputs are held constant over each ``dt`` (zero-order hold), or
        interpolated between samples with ``integrator.hold = "foh"``.
    decimate : int
        Keep every ``decimate``-th sample (stored sample time ``decimate·dt``). With ``decimate > 1``
        the stored inputs are samples of a faster held signal, as on a rig that logs slower than it
        controls; for data that a model re-simulated at the stored rate reproduces exactly, keep
        ``decimate = 1`` and refine the integration with ``integrator.substeps`` instead.
    integrator : IntegratorOptions, optional
        Integration within each ``dt`` (default RK4, one step).
    name : str, optional
        Dataset name (default: the experiment name, else ``"synthetic"``).

    Returns
    -------
    Dataset
        Columns: the model inputs (exact, as applied) and outputs (corrupted as ``noise`` says), SI units.
        ``meta`` records generator, model and structure, true parameters, initial state, inputs,
        integrator, sample times, noise and seed.
    """
    if (experiment is None) == (inputs is None):
        raise ConfigError("make_synthetic: give exactly one of experiment (a name) or inputs (a mapping)")
    if isinstance(decimate, bool) or not isinstance(decimate, (int, np.integer)) or decimate < 1:
        raise ConfigError(f"decimate: expected a positive integer, got {decimate!r}")
    decimate = int(decimate)
    if not isinstance(model, Model):
        model = build_model(model)
    noise_spec = parse_noise(noise)  # fail before the (possibly long) simulation
    stored = model.input_names + model.output_names
    clash = set(model.input_names) & set(model.output_names)
    if clash:
        raise ModelError(f"model {model.name}: {sorted(clash)[0]!r} is both an input and an output")
    unknown = [k for k in noise_spec if k not in stored]
    if unknown:
        raise ConfigError(f"noise.{unknown[0]}: model {model.name} has no input or output {unknown[0]!r} "
                          f"(signals: {', '.join(stored)})")

    t, u, inputs_meta = _inputs(model, experiment, inputs, duration, dt)
    p = parameter_vector(model, true_params)
    x_init = initial_state(model, x0)
    sim = simulate(model, t, u, p, x_init, integrator)
    keep = np.arange(0, t.size, decimate)
    if keep.size < 2:
        raise ConfigError(f"decimate: {decimate} leaves fewer than 2 of the {t.size} samples")
    clean = {n: sim.u[keep, i] for i, n in enumerate(model.input_names)}
    clean.update({n: sim.y[keep, i] for i, n in enumerate(model.output_names)})
    for n, v in clean.items():
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ModelError(f"simulation of {model.name} diverged: {n!r} is not finite from t = "
                             f"{t[keep][bad[0]]:g} s (check parameters, x0 and integrator)")
    t_store = t[keep]
    noisy = corrupt(clean, noise_spec, seed, dt * decimate)
    units = {s.name: s.unit for s in model.inputs + model.outputs}
    integ = integrator or IntegratorOptions()
    meta = {
        "generator": "trms_id.data.synthetic.make_synthetic",
        "model": model.name,
        "structure": model.structure,
        "true_parameters": model.parameters.with_values(p).value_dict(),
        "x0": dict(zip(model.state_names, x_init.tolist())),
        "inputs": inputs_meta,
        # the hold only when it is not the default, so that records made before it existed keep their bytes
        "integrator": {k: v for k, v in dataclasses.asdict(integ).items() if k != "hold" or v != "zoh"},
        "simulation_dt": float(dt),
        "decimate": decimate,
        "seed": int(seed),
        "noise": noise_meta(noise_spec, seed),
    }
    label = name or experiment or "synthetic"
    ds = Dataset(label, t_store, noisy, units, meta)
    return validate_dataset(ds, source=f"synthetic dataset {label}")


def _inputs(model: Model, experiment: str | None, inputs: Mapping[str, Any] | None, duration: float | None,
            dt: float) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """Time grid, input arrays (model inputs only) and their provenance record."""
    if experiment is not None:
        exp = get_experiment(experiment)
        specs: dict[str, Any] = dict(exp.inputs)
        t = time_grid(exp.duration if duration is None else duration, dt)
        meta = {"experiment": exp.to_dict()}
        where = f"experiment {experiment}"
    else:
        if not isinstance(inputs, Mapping):
            raise ConfigError(f"inputs: expected a mapping input name → spec or array, got {type(inputs).__name__}")
        specs = dict(inputs)
        arrays = {k: np.asarray(v, dtype=float).ravel() for k, v in specs.items() if _is_array(v)}
        if arrays:
            sizes = {v.size for v in arrays.values()}
            if len(sizes) != 1:
                raise ConfigError(f"inputs: arrays have different lengths {sorted(sizes)}")
            n = sizes.pop()
            if duration is not None and abs((n - 1) * dt - duration) > 0.5 * dt:
                raise ConfigError(f"duration: {duration:g} s does not match the {n} input samples at dt = {dt:g} s")
            if n < 2:
                raise ConfigError("inputs: arrays need at least 2 samples")
            t = np.arange(n, dtype=float) * dt
        elif duration is None:
            raise ConfigError("duration: required when the inputs are specs (no arrays fix the length)")
        else:
            t = time_grid(duration, dt)
        meta = {"specs": {k: ("array" if k in arrays else v) for k, v in specs.items()}}
        where = "inputs"
    u: dict[str, np.ndarray] = {}
    for k, spec in specs.items():
        if _is_array(spec):
            u[k] = np.asarray(spec, dtype=float).ravel()
        else:
            u[k] = generate(spec, t, f"{where}.{k}")
    dropped = []
    for k in list(u):
        if k not in model.input_names:
            if np.any(u[k] != 0.0):
                raise ConfigError(f"{where}.{k}: model {model.name} has no input {k!r} "
                                  f"(inputs: {', '.join(model.input_names) or 'none'})")
            dropped.append(k)  # an input held at zero is what a model without it assumes
            del u[k]
    missing = [k for k in model.input_names if k not in u]
    if missing:
        raise ConfigError(f"{where}: no signal for model input {missing[0]!r} of {model.name}")
    if dropped:
        meta["dropped_zero_inputs"] = dropped
    return t, u, meta


def _is_array(v: Any) -> bool:
    """An array of samples (not a spec, a list of specs or a constant)."""
    if isinstance(v, np.ndarray):
        return True
    return isinstance(v, (list, tuple)) and len(v) > 1 and all(
        isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) for x in v)
