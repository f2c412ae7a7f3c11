"""Simulate a config's model into a canonical dataset (``trms-id simulate``)."""

from __future__ import annotations

from pathlib import Path


from ..errors import ConfigError, ModelError
from ..integrators import IntegratorOptions
from .model_setup import model_from_config


def run_simulate(config: str | Path, out: str | Path) -> Path:
    """Simulate as a simulation config says and write the canonical dataset; returns the CSV path."""
    from ..config import load_simulation_config
    from ..data import write_dataset
    from ..data.synthetic import make_synthetic

    sc = load_simulation_config(config)
    model = model_from_config(sc.model)
    unknown = [k for k in sc.parameters if k not in model.parameters]
    if unknown:
        raise ConfigError(f"parameters.{unknown[0]}: model {model.name} has no parameter {unknown[0]!r}")
    try:
        integ = IntegratorOptions.from_mapping(sc.integrator, "integrator")
        model.parameters.with_values(dict(sc.parameters))
    except ModelError as exc:
        raise ConfigError(str(exc)) from None
    ds = make_synthetic(model, sc.experiment, inputs=sc.inputs, true_params=dict(sc.parameters),
                        x0=dict(sc.x0) or None, noise=sc.noise, seed=sc.seed, duration=sc.duration, dt=sc.dt,
                        decimate=sc.decimate, integrator=integ, name=sc.name)
    return write_dataset(ds, Path(out))
