"""Grey-box parameter estimation: multiple/single-shooting weighted least squares solved with IPOPT."""

from .diagnostics import FitDiagnostics, Finding
from .experiment import Experiment
from .freerun import free_run, metrics
from .options import EstimationOptions
from .problem import EstimationProblem, estimate
from .progress import IterationInfo
from .result import EstimationResult, ExperimentFit, ParameterEstimate, PhaseRecord, StartRecord
from .uncertainty import Confounding, IdentifiabilityReport, UncertaintyOptions

__all__ = [
    "Confounding",
    "EstimationOptions",
    "EstimationProblem",
    "EstimationResult",
    "Experiment",
    "ExperimentFit",
    "FitDiagnostics",
    "Finding",
    "IdentifiabilityReport",
    "IterationInfo",
    "ParameterEstimate",
    "PhaseRecord",
    "StartRecord",
    "UncertaintyOptions",
    "estimate",
    "free_run",
    "metrics",
]
