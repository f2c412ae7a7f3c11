"""Config → data → model → estimation problem → solve → evaluation → run folder.

One module per stage, imports pointing down the list:

* :mod:`.model_setup` — the model, parameter overrides and estimator options a config asks for;
* :mod:`.loading` — data entries → model signals in SI units → estimation experiments (``load_data``);
* :mod:`.fitting` — one fit: solve, held-out evaluation, verdict, run folder (``run_fit``);
* :mod:`.comparing` — fitted run folders on the same data (``compare_runs``);
* :mod:`.simulating`, :mod:`.regressing` — ``trms-id simulate`` and ``trms-id regress``.
"""

from .comparing import FittedRun, compare_runs, load_run, run_labels
from .fitting import (FitOutcome, default_run_folder, evaluate, fit_verdict, held_out_findings, resolved_config,
                      run_fit)
from .loading import (SPLITS, Continuation, LoadedData, check_data_support, continued_initial_state,
                      initial_state_spec, load_data, load_segments, load_source, measured_outputs)
from .model_setup import apply_parameter_config, estimation_options, model_from_config, per_experiment_names
from .regressing import RegressOutcome, run_regress
from .simulating import run_simulate

__all__ = [
    "SPLITS", "Continuation", "FitOutcome", "FittedRun", "LoadedData", "RegressOutcome", "apply_parameter_config",
    "check_data_support", "compare_runs", "continued_initial_state", "default_run_folder", "estimation_options",
    "evaluate", "fit_verdict", "held_out_findings", "initial_state_spec", "load_data", "load_run", "load_segments",
    "load_source", "measured_outputs", "model_from_config", "per_experiment_names", "resolved_config", "run_fit",
    "run_labels", "run_regress", "run_simulate",
]
