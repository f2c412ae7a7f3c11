"""Run discovery benchmark suites: ``python benchmarks/discovery/run.py --suite mismatch|generic|selfgen|all``.

Full run (20 seeds by default; ~2 h for all suites on 2 cores): writes ``benchmarks/discovery/results_<suite>.json``
and ``.md`` with the command, the code version and the thresholds in their header. Cases are cached one file each
under ``benchmarks/discovery/cache/`` (git-ignored), so an interrupted run resumes; a cached case is reused only if
the code that decides outcomes and the thresholds are unchanged.

``--quick``: a few cases per suite (< 2 min), written to ``benchmarks/discovery/quick/`` (git-ignored) and compared
case by case with the committed full results (verdict, named effects, top-1 candidate); exit code 1 on a mismatch.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make ``benchmarks.discovery`` importable from the repo root
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from benchmarks.discovery import common, harness  # noqa: E402
from trms_id.errors import TrmsIdError  # noqa: E402

HERE = Path(__file__).resolve().parent
SUITES = ("mismatch", "generic", "selfgen")
DEFAULT_SEEDS = {"mismatch": 20, "generic": 20, "selfgen": 3}
#: Fields of a quick-run record that must equal the committed full-run record of the same case.
COMPARED = ("verdict", "found", "ambiguous", "top1")


def result_paths(suite: str, quick: bool, out: Path | None = None) -> Path:
    """Stem of the result files of a suite (``<stem>.json``, ``<stem>.md``); a sensitivity run (``--set``) adds
    the names of the options it sets (``results_generic_stationarity_veto``)."""
    base = Path(out) if out is not None else (HERE / "quick" if quick else HERE)
    keys = sorted(common.option_overrides())
    return base / ("_".join([f"results_{suite}"] + keys))


def committed_results(suite: str) -> Path:
    """The committed result file of a suite (``results_<suite>.json`` next to this script), which the quick
    subsets are compared with."""
    return result_paths(suite, False).with_suffix(".json")


def run_suite(suite: str, *, seeds: int | None = None, quick: bool = False, workers: int = 2,
              cache: Path | None = None, out: Path | None = None, command: str = "", note: str = "",
              verbose: bool = True, from_cache: bool = False) -> dict:
    """Run one suite and write its result files; returns the result document.

    ``from_cache``: run nothing; summarise the cases whose valid records are cached (a partial result says so in
    its header: ``complete`` false, ``cases_done`` < ``cases_planned``)."""
    mod = importlib.import_module(f"benchmarks.discovery.{suite}")
    seeds = DEFAULT_SEEDS[suite] if seeds is None else seeds
    cases = mod.cases(seeds=seeds, quick=quick)
    thresholds = mod.thresholds()
    fingerprint = harness.code_fingerprint()
    header = {"suite": suite, "title": mod.TITLE, "command": command or _command(suite, seeds, quick),
              "git": harness.git_version(), "fingerprint": fingerprint, "thresholds": thresholds,
              "overrides": common.option_overrides(),
              "targets": harness.TARGETS, "families": mod.FAMILIES, "seeds": seeds, "quick": quick,
              "workers": workers, "cases_planned": len(cases), "started": _now(), "versions": _versions()}
    if note:
        header["note"] = note
    t0 = time.perf_counter()

    def progress(rec: dict, done: int, total: int) -> None:
        if verbose:
            named = ", ".join(rec.get("found", [])) or ("{" + ", ".join(rec.get("ambiguous", [])) + "}"
                                                         if rec.get("ambiguous") else "")
            print(f"[{done}/{total}] {suite} {rec['name']}: {rec['verdict']} {named} top1={rec.get('top1')} "
                  f"({rec.get('wall_time', 0):.0f} s){'  ' + rec['error'] if rec.get('error') else ''}", flush=True)

    if from_cache:
        found = [harness.load_cached(cache or HERE / "cache", c, fingerprint, thresholds) for c in cases]
        records = [r for r in found if r is not None]
    else:
        records = harness.run_cases(f"benchmarks.discovery.{suite}", cases, cache or HERE / "cache",
                                    thresholds=thresholds, fingerprint=fingerprint, workers=workers,
                                    progress=progress)
    header["cases_done"] = len(records)
    header["complete"] = len(records) == len(cases)
    header["finished"] = _now()
    header["elapsed"] = time.perf_counter() - t0
    summary = harness.summarise(records)
    doc = {"header": header, "summary": summary, "records": records}
    stem = result_paths(suite, quick, out)
    stem.parent.mkdir(parents=True, exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps(doc, indent=1, default=str) + "\n")
    stem.with_suffix(".md").write_text(harness.summary_markdown(mod.TITLE, summary, records, header,
                                                                list(mod.NOTES)))
    return doc


def compare_with_committed(doc: dict, committed: Path) -> list[str]:
    """Differences between the records of ``doc`` and the committed result file of the same suite."""
    if not committed.is_file():
        return [f"{committed}: no committed results to compare with"]
    ref = {r["name"]: r for r in json.loads(committed.read_text())["records"]}
    diffs = []
    for r in doc["records"]:
        c = ref.get(r["name"])
        if c is None:
            diffs.append(f"{r['name']}: not in {committed.name}")
            continue
        for f in COMPARED:
            if r.get(f) != c.get(f):
                diffs.append(f"{r['name']}: {f} = {r.get(f)!r}, committed {c.get(f)!r}")
    return diffs


def _command(suite: str, seeds: int, quick: bool) -> str:
    """The command that regenerates a suite's results (cases run, or taken from the cache when unchanged)."""
    cmd = f"python benchmarks/discovery/run.py --suite {suite}"
    for k, v in sorted(common.option_overrides().items()):
        cmd += f" --set {k}={json.dumps(v)}"
    if quick:
        return cmd + " --quick"
    return cmd + ("" if seeds == DEFAULT_SEEDS[suite] else f" --seeds {seeds}")


def _now() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S %Z")


def _versions() -> dict:
    import casadi
    import numpy
    import scipy

    return {"python": sys.version.split()[0], "casadi": casadi.__version__, "numpy": numpy.__version__,
            "scipy": scipy.__version__}


def _parse_overrides(ap: argparse.ArgumentParser, items: list[str]) -> dict:
    """``OPTION=VALUE`` pairs as a dict, each option a field of ``DiscoveryOptions`` and each value JSON."""
    fields = common.discovery_options_class().__dataclass_fields__
    out = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or key not in fields:
            ap.error(f"--set {item!r}: expected OPTION=VALUE with OPTION one of DiscoveryOptions' fields")
        try:
            out[key] = json.loads(raw)
        except json.JSONDecodeError:
            ap.error(f"--set {item!r}: the value must be JSON (true, 0.05, \"text\")")
    try:
        common.discovery_options_class()(**out)
    except (TrmsIdError, TypeError, ValueError) as exc:  # the options' own validation names the field
        ap.error(f"--set: {exc}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", choices=SUITES + ("all",), default="all")
    ap.add_argument("--seeds", type=int, help="seeds per case (default: 20; selfgen 3)")
    ap.add_argument("--quick", action="store_true", help="a few cases, compared with the committed results")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--cache", type=Path, help="case cache directory (default benchmarks/discovery/cache)")
    ap.add_argument("--out", type=Path, help="directory of the result files (default: next to this script)")
    ap.add_argument("--note", default="", help="a sentence stored in the result header (e.g. which code ran)")
    ap.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE", dest="overrides",
                    help="sensitivity run: a discovery option set to a JSON value (repeatable), e.g. "
                         "--set stationarity_veto=true; results go to results_<suite>_<option>.*")
    ap.add_argument("--from-cache", action="store_true",
                    help="run nothing: summarise the cached cases (a partial result is marked incomplete)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if args.overrides:
        os.environ[common.OVERRIDES_ENV] = json.dumps(_parse_overrides(ap, args.overrides))
    suites = SUITES if args.suite == "all" else (args.suite,)
    rc = 0
    for suite in suites:
        doc = run_suite(suite, seeds=args.seeds, quick=args.quick, workers=args.workers, cache=args.cache,
                        out=args.out, note=args.note, from_cache=args.from_cache)
        checks = doc["summary"]["targets"]
        print(f"== {suite}: " + ", ".join(f"{k} {v['value']:.3f} ({'met' if v['pass'] else 'NOT met'})"
                                         for k, v in checks.items()), flush=True)
        if args.quick:
            diffs = compare_with_committed(doc, committed_results(suite))
            for d in diffs:
                print(f"  drift: {d}")
            rc = max(rc, 1 if diffs else 0)
    return rc


if __name__ == "__main__":
    sys.exit(main())
