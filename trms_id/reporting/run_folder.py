"""The run folder: created before the work starts, never overwritten, always left with a final status."""

from __future__ import annotations

import json
import logging
import math
import os
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import yaml

from .. import interrupts
from ..errors import ConfigError, Terminated, TrmsIdError


def create_run_folder(requested: Path, where: str = "--out") -> Path:
    """Create ``requested``; if it exists and is not empty, create ``<requested>-2``, ``-3``, ... instead.

    ``where`` names the option or config key the folder came from: a path that is a file, or a
    folder that cannot be created or written, is a :class:`ConfigError` naming it.
    """
    requested = Path(requested)
    candidate, k = requested, 1
    try:
        while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
            if candidate == requested and not candidate.is_dir():
                raise ConfigError(f"{where}: {requested} exists and is a file, not a folder")
            k += 1
            candidate = requested.with_name(f"{requested.name}-{k}")
        candidate.mkdir(parents=True, exist_ok=True)
        (candidate / "figures").mkdir(exist_ok=True)
        probe = candidate / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{where}: cannot create or write the folder {candidate}: "
                          f"{exc.strerror or type(exc).__name__}") from None
    return candidate


def jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, paths and non-finite floats into JSON-safe values."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(jsonable(data), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


def write_yaml(path: Path, data: Any) -> None:
    path.write_text(yaml.safe_dump(jsonable(data), sort_keys=False, allow_unicode=True), encoding="utf-8")


STATUSES = ("running", "converged", "unreliable", "failed", "error", "interrupted", "partial")
"""Values of ``status.json``'s ``status``. Final ones and their exit codes: ``converged`` 0; ``unreliable``
1 (the solver stopped, but the data do not support the estimates); ``failed`` 1 (the solver failed);
``error`` 2 for a configuration or data error, 1 for anything else; ``interrupted`` 130 (SIGINT) or 143
(SIGTERM); ``partial`` 3 (``fit-many``: some tasks did not converge or did not run)."""


def write_status(folder: Path, status: str, message: str = "", warnings: Sequence[str] = (), **extra: Any) -> None:
    """``status.json``: ``{"status", "message", "warnings", "time"}`` (UTC), plus ``extra`` fields.

    Written to a temporary file and renamed, so a reader (or an interrupt) never sees half a file.
    """
    if status not in STATUSES:
        raise ValueError(f"unknown run status {status!r} (one of {', '.join(STATUSES)})")
    doc = {"status": status, "message": message, "warnings": list(warnings),
           "time": datetime.now(timezone.utc).isoformat(timespec="seconds"), **extra}
    tmp = folder / "status.json.tmp"
    write_json(tmp, doc)
    os.replace(tmp, folder / "status.json")


def interrupt_status(exc: BaseException) -> tuple[str, str]:
    """(status, message) for an exception that ended a run."""
    if isinstance(exc, Terminated):
        return "interrupted", "terminated (SIGTERM)"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted", "interrupted (SIGINT / Ctrl-C)"
    if isinstance(exc, TrmsIdError):
        return "error", f"{type(exc).__name__}: {exc}"
    if isinstance(exc, SystemExit):
        return "error", f"exit {exc.code}"
    return "error", f"{type(exc).__name__}: {exc}"


class _WarningCollector(logging.Handler):
    """Collects the WARNING (and worse) records of the ``trms_id`` loggers while a run is under way."""

    def __init__(self) -> None:
        super().__init__(level=logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.messages.append(record.getMessage())
        except Exception:  # noqa: BLE001 — a malformed log call must not end the run
            self.messages.append(str(record.msg))


@dataclass
class RunStatus:
    """The final status of a run, set by the code inside :func:`run_status` (``finish``)."""

    folder: Path
    status: str | None = None
    message: str = ""
    extra: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def finish(self, status: str, message: str = "", **extra: Any) -> None:
        """Record the final status; written when the ``with`` block ends."""
        if status not in STATUSES or status == "running":
            raise ValueError(f"not a final run status: {status!r}")
        self.status, self.message, self.extra = status, message, extra

    def warn(self, message: str) -> None:
        self.warnings.append(message)


@contextmanager
def run_status(folder: Path, logger: str = "trms_id") -> Iterator[RunStatus]:
    """``with run_status(folder) as st: ...; st.finish("converged", msg)`` — a final status on every way out.

    Writes ``running`` on entry. On exit writes what ``st.finish`` set; if the block raised, writes
    ``interrupted`` (KeyboardInterrupt, :class:`Terminated`) or ``error`` with the exception's
    message, and re-raises; a block that ends without ``finish`` is an ``error`` (a bug). Warnings
    logged under ``logger`` meanwhile go into ``warnings``.
    """
    folder = Path(folder)
    st = RunStatus(folder)
    collector = _WarningCollector()
    log = logging.getLogger(logger)
    log.addHandler(collector)
    try:
        write_status(folder, "running")
        try:
            yield st
        except BaseException as exc:
            ended = interrupts.interrupt_behind(exc) or exc
            status, message = interrupt_status(ended)
            try:
                write_status(folder, status, message, [*st.warnings, *collector.messages], **st.extra)
            except OSError as write_exc:  # the folder itself is gone or full: keep the original error
                logging.getLogger(__name__).error("could not write the final status of %s: %s", folder, write_exc)
            if ended is not exc:  # an interrupt wrapped by a C extension ends the run as the interrupt
                raise ended from exc
            raise
        if st.status is None:
            write_status(folder, "error", "the run ended without a final status (a bug: please report it)",
                         [*st.warnings, *collector.messages])
        else:
            write_status(folder, st.status, st.message, [*st.warnings, *collector.messages], **st.extra)
    finally:
        log.removeHandler(collector)
