"""Benchmarks of ``trms-id discover`` (issue 13 items 7–9): harness, suites, independent simulators, measured cases.

Not part of the installed library: run from a source checkout (``python benchmarks/discovery/run.py``,
``python benchmarks/discovery/regenerate.py``); tests import it as ``benchmarks.discovery`` with the repository
root on ``sys.path`` (pytest's ``pythonpath`` setting in ``pyproject.toml``).
"""
