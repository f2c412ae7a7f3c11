"""Grey-box parameter estimation: multiple/single-shooting weighted least squares solved with IPOPT."""

from .experiment import Experiment
from .freerun import free_run, metrics
from .options import EstimationOptions
from .problem import EstimationProblem, estimate
from .progress import IterationInfo
from .result import EstimationResult, ExperimentFit, ParameterEstimate, PhaseRecord, StartRecord
from .uncertainty import Confounding, IdentifiabilityReport

__all__ = [
    "Confounding",
    "EstimationOptions",
    "EstimationProblem",
    "EstimationResult",
    "Experiment",
    "ExperimentFit",
    "IdentifiabilityReport",
    "IterationInfo",
    "ParameterEstimate",
    "PhaseRecord",
    "StartRecord",
    "estimate",
    "free_run",
    "metrics",
]
