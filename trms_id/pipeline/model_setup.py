"""Model and parameters from a config: the model built, parameter overrides applied, estimator options."""

from __future__ import annotations

from typing import Mapping


from ..config import FitConfig, ModelConfig, ParameterConfig
from ..errors import ConfigError, ModelError
from ..integrators import IntegratorOptions
from ..models.base import Model
from ..models.registry import build_model, get_system, load_system_file
from ..params import ParameterSet


# --- model and parameters ----------------------------------------------------------------

def model_from_config(mc: ModelConfig) -> Model:
    """Build the configured model (registry name or user file) with its terms and options."""
    if mc.file is not None:
        system = load_system_file(mc.file)
    else:
        try:
            system = get_system(mc.name)
        except ModelError as exc:
            raise ConfigError(f"model.name: {exc}") from None
    return build_model(system, terms=mc.terms, add=mc.add, options=mc.options, effects=mc.effects)


def apply_parameter_config(params: ParameterSet, overrides: Mapping[str, ParameterConfig],
                           model_name: str = "model") -> ParameterSet:
    """Model parameters with the config's overrides; every inconsistency names ``parameters.<name>``."""
    out = params
    for name, pc in overrides.items():
        path = f"parameters.{name}"
        if name not in out:
            raise ConfigError(f"{path}: model {model_name} has no parameter {name!r}{_did_you_mean(name, out)} "
                              f"(parameters: {', '.join(out.names)})")
        cur = out[name]
        if pc.unit is not None:
            # Parameter units are compound (N·m·s/rad, ...): the config may restate the model's unit as a
            # check, but values are always in the model's SI units, so any other unit is an error.
            if pc.unit != cur.unit:
                raise ConfigError(f"{path}.unit: the model's unit is {cur.unit!r}, the config says {pc.unit!r}; "
                                  "parameters are given in the model's SI units")
        value = cur.value if pc.value is None else pc.value
        lower = cur.lower if pc.lower is None else pc.lower
        upper = cur.upper if pc.upper is None else pc.upper
        if not lower < upper and not (lower == upper == value):
            raise ConfigError(f"{path}: lower ({lower:g}) must be < upper ({upper:g})")
        if not lower <= value <= upper:
            raise ConfigError(f"{path}: value {value:g} outside its bounds [{lower:g}, {upper:g}]")
        try:
            out = out.updated(name, value=value, lower=lower, upper=upper,
                              vary=cur.vary if pc.vary is None else pc.vary,
                              scale=cur.scale if pc.scale is None else pc.scale)
        except ModelError as exc:
            raise ConfigError(f"{path}: {exc}") from None
    if not out.free():
        raise ConfigError("parameters: no parameter is free (vary: true) — nothing to estimate")
    return out


def _did_you_mean(name: str, params: ParameterSet) -> str:
    """A suggestion for a parameter name the model lacks: a longer name it starts (a gain renamed with its unit,
    e.g. ``k_t`` → ``k_t_lin``) or a close spelling, with unit and meaning."""
    import difflib

    candidates = [n for n in params.names if n.startswith(name + "_")] or difflib.get_close_matches(
        name, params.names, n=2, cutoff=0.75)
    if not candidates:
        return ""
    return "; did you mean " + " or ".join(f"{n} ({params[n].unit}, {params[n].description})"
                                           for n in candidates[:2]) + "?"


def per_experiment_names(params: ParameterSet, overrides: Mapping[str, ParameterConfig]) -> tuple[str, ...]:
    """Parameters marked ``per_experiment: true``; each must be free after the overrides."""
    names = tuple(n for n, pc in overrides.items() if pc.per_experiment)
    for n in names:
        if n not in params:
            raise ConfigError(f"parameters.{n}.per_experiment: the model has no parameter {n!r}")
        if not params[n].vary:
            raise ConfigError(f"parameters.{n}.per_experiment: the parameter is fixed (vary: false); only a free "
                              "parameter can be estimated per experiment")
    return names


def estimation_options(cfg: FitConfig):
    from ..estimation import EstimationOptions
    from ..estimation.options import linear_solver_available

    e = cfg.estimation
    try:
        integ = IntegratorOptions.from_mapping(e.integrator, "estimation.integrator")
    except ModelError as exc:
        raise ConfigError(str(exc)) from None
    if not linear_solver_available(e.linear_solver):
        raise ConfigError(f"estimation.linear_solver: {e.linear_solver!r} is not available in this IPOPT build "
                          "(the HSL solvers ma27/ma57/ma86/ma97 need the separately licensed HSL library); "
                          "use mumps")
    from ..errors import EstimationError
    from ..estimation import UncertaintyOptions

    try:
        unc = UncertaintyOptions.from_mapping(e.uncertainty, "estimation.uncertainty")
    except EstimationError as exc:
        raise ConfigError(str(exc)) from None
    return EstimationOptions(method=e.method, shooting_interval=e.shooting_interval, max_nodes=e.max_nodes,
                             integrator=integ,
                             hessian=e.hessian, output_weights=dict(e.output_weights),
                             noise_sigma=dict(e.noise_sigma), tol=e.tol, max_iter=e.max_iter,
                             linear_solver=e.linear_solver, multistart=e.multistart, seed=e.seed,
                             init_nodes=e.init_nodes, state_bounds=dict(e.state_bounds), fallback=e.fallback,
                             on_stall=e.on_stall, exact_max_gap=e.exact_max_gap, compile=e.compile,
                             uncertainty=unc)
