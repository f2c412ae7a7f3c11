"""The error types of trms-id; every user-facing failure is one of these."""


class TrmsIdError(Exception):
    """Base class: an error the command line reports without a traceback (exit code 2)."""


class ConfigError(TrmsIdError):
    """A configuration value is missing, unknown or out of range; the message names its path."""


class DataError(TrmsIdError):
    """A dataset is unreadable or invalid; the message names the file and the column."""


class ModelError(TrmsIdError):
    """A model, term or signal name is unknown, or a model is built inconsistently."""


class EstimationError(TrmsIdError):
    """An estimation problem cannot be set up (the solver failing is a result, not this error)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the command line's handler so that cleanup code runs.

    Not a TrmsIdError: it is how a run ends, not what was wrong. A KeyboardInterrupt subclass, so code
    that stops cleanly on Ctrl-C stops cleanly on SIGTERM too.
    """
