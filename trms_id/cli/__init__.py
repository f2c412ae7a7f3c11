"""The ``trms-id`` command line: argument parsing and exit codes (``main``) and what each command prints."""

from .main import EXIT_OK, EXIT_SOLVER_FAILED, EXIT_USAGE, main

__all__ = ["EXIT_OK", "EXIT_SOLVER_FAILED", "EXIT_USAGE", "main"]
