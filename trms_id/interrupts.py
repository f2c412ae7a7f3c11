"""Interrupts (SIGINT, SIGTERM) that must end a run even when they land inside a solver.

Python runs signal handlers between bytecodes; inside IPOPT that is in one of our callbacks or in
CasADi's own interrupt check, which catches the exception, logs ``KeyboardInterruptException`` and
returns as if the solve had stopped normally. The command line's handlers therefore *record* the
interrupt here before raising it, and the estimator re-raises a recorded interrupt after every solve
(:func:`reraise_pending`), so a signalled run always ends ``interrupted``.
"""

from __future__ import annotations

_pending: BaseException | None = None


def record(exc: BaseException) -> BaseException:
    """Remember ``exc`` (an interrupt being raised) until :func:`reraise_pending` or :func:`clear`."""
    global _pending
    _pending = exc
    return exc


def reraise_pending() -> None:
    """Raise the recorded interrupt, if any (and forget it)."""
    global _pending
    exc, _pending = _pending, None
    if exc is not None:
        raise exc


def clear() -> None:
    global _pending
    _pending = None


def interrupt_behind(exc: BaseException) -> BaseException | None:
    """The interrupt that ``exc`` stands for, or None.

    ``exc`` itself when it is one; else a KeyboardInterrupt in its cause/context chain — a signal that
    lands inside a C extension's conversion (CasADi's ``DM.__array__``) surfaces as ``SystemError: …
    returned a result with an exception set`` whose context is the KeyboardInterrupt; else, for such a
    SystemError, the recorded interrupt."""
    if isinstance(exc, KeyboardInterrupt):
        return exc
    seen, e = set(), exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, KeyboardInterrupt):
            return e
        e = e.__cause__ or e.__context__
    if isinstance(exc, SystemError) and _pending is not None:
        return _pending
    return None
