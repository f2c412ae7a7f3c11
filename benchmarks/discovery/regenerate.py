"""Regenerate every committed discovery result with one command, or check that they still match the code.

    python benchmarks/discovery/regenerate.py              # suites (results_*.json/.md) + measured cases
    python benchmarks/discovery/regenerate.py --check      # rerun, compare with the committed results, write nothing
    python benchmarks/discovery/regenerate.py --quick      # quick subsets: each suite's --quick cases and the
                                                           # reduced-window measured case, compared (CI)
    python benchmarks/discovery/regenerate.py --only measured   # or: mismatch generic selfgen measured ci
    python benchmarks/discovery/regenerate.py --only measured --cases emps_plain   # one measured case

Committed results: ``benchmarks/discovery/results_<suite>.{json,md}`` (``run.py --suite``) and
``experiments/results/discovery_measured/<case>/`` plus ``summary.json`` (one run of ``trms-id discover`` per
``configs/discover_*.yaml``, :mod:`benchmarks.discovery.measured`). ``--check`` and ``--quick`` compare verdicts,
named effects, key parameters (relative 2 %) and MSEs (relative 5 %), never timings; the exit code is 1 on any
difference. Measured cases whose recordings are absent are skipped with the reason.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from benchmarks.discovery import harness, measured, run as bench_run  # noqa: E402

TARGETS = ("mismatch", "generic", "selfgen", "measured", "ci")


def regenerate_measured(cases, *, check: bool) -> int:
    """Run the measured cases; write their folders and summary.json, or (``check``) compare only."""
    committed = measured.load_summaries().get("cases", {})
    new: dict = dict(committed)
    rc = 0
    for case in cases:
        missing = measured.missing_data(case)
        if missing:
            print(f"measured {case.name}: skipped, recordings absent: {', '.join(missing)}")
            continue
        t0 = time.perf_counter()
        if check:
            with tempfile.TemporaryDirectory() as tmp:
                summary = measured.run_case(case, Path(tmp) / case.name)
        else:
            summary = measured.run_case(case, measured.RESULTS / case.name)
        print(f"measured {case.name}: {summary['verdict']} {summary['found']} "
              f"({time.perf_counter() - t0:.0f} s, discover/nominal {summary['speed']['ratio']})", flush=True)
        if check:
            old = committed.get(case.name)
            diffs = ["no committed summary"] if old is None else measured.compare(summary, old)
            for d in diffs:
                print(f"  drift {case.name}: {d}")
            rc = max(rc, 1 if diffs else 0)
        new[case.name] = summary
    if not check:
        measured.write_summaries(new, {"command": "python benchmarks/discovery/regenerate.py --only measured ci",
                                       "git": harness.git_version(), "fingerprint": harness.code_fingerprint(),
                                       "written": time.strftime("%Y-%m-%d %H:%M:%S %Z")})
    return rc


def write_overview() -> Path:
    """``benchmarks/discovery/results.md`` from the committed suite results and the baseline of main."""
    import json

    here = Path(bench_run.HERE)
    docs = [json.loads(p.read_text()) for p in (here / f"results_{s}.json" for s in bench_run.SUITES) if p.is_file()]
    base = [json.loads(p.read_text()) for p in (here / "baseline_main" / f"results_{s}.json" for s in bench_run.SUITES)
            if p.is_file()]
    out = here / "results.md"
    out.write_text(harness.overview_markdown(docs, base))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="rerun and compare with the committed results; write nothing")
    ap.add_argument("--quick", action="store_true", help="quick subsets only, compared with the committed results")
    ap.add_argument("--only", nargs="+", choices=TARGETS, help="restrict to these targets")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases", nargs="+", metavar="CASE",
                    help="measured cases to run (default: all; names of benchmarks.discovery.measured.ALL_CASES)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    targets = args.only or (("mismatch", "generic", "selfgen", "ci") if args.quick else TARGETS)
    rc = 0
    for suite in ("mismatch", "generic", "selfgen"):
        if suite not in targets:
            continue
        if args.quick or args.check:
            doc = bench_run.run_suite(suite, quick=args.quick, workers=args.workers,
                                      out=Path(tempfile.mkdtemp(prefix=f"check_{suite}_")))
            diffs = bench_run.compare_with_committed(doc, bench_run.committed_results(suite))
            for d in diffs:
                print(f"  drift {suite}: {d}")
            rc = max(rc, 1 if diffs else 0)
        else:
            bench_run.run_suite(suite, workers=args.workers)
    if not (args.quick or args.check):
        write_overview()
    cases = []
    if "measured" in targets and not args.quick:
        cases += list(measured.CASES)
    if "ci" in targets:
        cases.append(measured.CI_CASE)
    if args.cases:
        cases = [measured.case_by_name(n) for n in args.cases]
    if cases:
        rc = max(rc, regenerate_measured(cases, check=args.check or args.quick))
    print("no drift" if rc == 0 else "DRIFT: committed results no longer match the code")
    return rc


if __name__ == "__main__":
    sys.exit(main())
