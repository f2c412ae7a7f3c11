"""Committed generated artefacts (dataset folders): regenerate them, or check them bit for bit."""

from __future__ import annotations

import filecmp
import sys
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from ..errors import TrmsIdError

CHECKED_SUFFIXES = (".csv", ".yaml", ".md")


def compare_folders(fresh: Path, committed: Path) -> list[str]:
    """Differences between a freshly generated folder and the committed one (empty: identical)."""
    new = {p.name for p in fresh.iterdir() if p.is_file()}
    old = ({p.name for p in committed.iterdir() if p.is_file() and p.suffix in CHECKED_SUFFIXES}
           if committed.is_dir() else set())
    problems = [f"missing in {committed}: {n}" for n in sorted(new - old)]
    problems += [f"not produced by the script (stale?): {committed / n}" for n in sorted(old - new)]
    problems += [f"differs: {committed / n}" for n in sorted(new & old)
                 if not filecmp.cmp(fresh / n, committed / n, shallow=False)]
    return problems


def regenerate(generate: Callable[[Path], Sequence[Path]], out: Path, check: bool) -> int:
    """Write ``generate(out)``, or with ``check`` regenerate into a temporary folder and compare.

    Returns the exit code: 0 written / identical, 1 different, 2 a trms-id error (printed).
    """
    try:
        if check:
            with tempfile.TemporaryDirectory() as tmp:
                generate(Path(tmp))
                problems = compare_folders(Path(tmp), out)
            for line in problems:
                print(line, file=sys.stderr)
            print(f"{out}: {'DIFFERENT' if problems else 'identical to a fresh regeneration'}")
            return 1 if problems else 0
        paths = generate(out)
    except TrmsIdError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    total = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
    print(f"wrote {len(paths)} files to {out} ({total / 1024:.0f} kB in the folder)")
    return 0
