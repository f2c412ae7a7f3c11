"""Names that become file or folder names (run folders, datasets, figures): one rule for all of them."""

from __future__ import annotations

import re

FILE_STEM = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
"""A name usable as one file or folder name on every platform: letters, digits, ``_ . -``, not starting
with ``.`` or ``-``. It cannot hold a path separator, so it never leaves the folder it is written into
(no ``..``, no absolute path)."""

MAX_LENGTH = 120
"""Longest name accepted (file systems allow 255 bytes; suffixes such as ``-fleet`` and ``-2`` are added)."""


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a file or folder name (``None`` when it can)."""
    if not isinstance(name, str) or not name:
        return f"expected a non-empty name, got {name!r}"
    if len(name) > MAX_LENGTH:
        return f"{name[:40]!r}... is longer than {MAX_LENGTH} characters"
    if not FILE_STEM.fullmatch(name):
        return (f"{name!r} is used as a file or folder name: use letters, digits and _ . - only "
                f"(no path separators or spaces, not starting with . or -), e.g. {safe_name(name)!r}")
    return None


def safe_name(name: str, fallback: str = "run") -> str:
    """``name`` with every character outside the rule replaced by ``_`` (leading ``.``/``-`` dropped)."""
    cleaned = re.sub(r"[^A-Za-z0-9_.\-]", "_", str(name)).lstrip(".-")[:MAX_LENGTH]
    return cleaned or fallback
