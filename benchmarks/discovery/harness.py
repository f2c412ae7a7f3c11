"""Discovery-benchmark harness: cases, a resumable two-process runner, outcome records and exact binomial summaries.

A *suite* module (``selfgen``, ``mismatch``, ``generic``) exposes

* ``TITLE``, ``NOTES`` (strings), ``FAMILIES`` (family name -> one-line description),
* ``cases(seeds: int, quick: bool) -> list[Case]``,
* ``run(case: Case) -> dict``: one discovery run, returning :func:`outcome_fields` plus suite details,
* ``discovery_options() -> DiscoveryOptions`` and ``thresholds() -> dict`` (the decision thresholds, fixed before
  anything runs and stored with every record).

:func:`run_cases` runs the cases in worker processes (``spawn``), one JSON file per case in a cache directory, so
a stopped run resumes where it stopped; a cached record is reused only if it was produced by the same code
(:func:`code_fingerprint`) and the same thresholds. :func:`summarise` turns records into rates with
Clopper–Pearson intervals: top-1 and correct-verdict rates with two-sided 95 % intervals, the false-alarm rate on
null cases (``found`` *or* ``ambiguous`` counts as a false alarm, discovery.md §5) and the false-discovery rate
among named effects, each with its one-sided 95 % upper bound (0 of n gives 1 − 0.05^(1/n) ≈ 3/n).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import logging
import math
import multiprocessing
import os
import subprocess
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from scipy import stats

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
LEVEL = 0.95
NAMED = ("found", "ambiguous")  # verdicts that name an effect (a false alarm on a null case)
#: verdicts that name nothing and report no failure: the correct answers on a null case
NULL_OK = ("nothing_missing", "unexplained", "no_candidates")
#: options that set resources or the search space, not decision thresholds (the benchmark runs one
#: discovery per worker process, so the loop's own refit workers are 1)
RESOURCE_OPTIONS = ("library", "workers")
#: Targets of issue 13 item 7, fixed here before any benchmark run.
TARGETS = {"top1_at_s10": 0.90, "top1_at_s3": 0.70, "false_alarm_upper95": 0.05}
#: Files whose content decides a case's outcome (presentation code — harness, run, regenerate — is excluded,
#: so changing a table layout does not invalidate the cache).
_OUTCOME_GLOBS = ("trms_id/**/*.py", "benchmarks/discovery/simulators.py", "benchmarks/discovery/selfgen.py",
                  "benchmarks/discovery/mismatch.py", "benchmarks/discovery/generic.py",
                  "benchmarks/discovery/common.py", "benchmarks/discovery/models/*.py")


@dataclass(frozen=True)
class Case:
    """One benchmark case.

    Parameters
    ----------
    suite : str
        Suite module name (``mismatch``, ``generic``, ``selfgen``).
    family : str
        Rig family inside the suite (``2dof``, ``gyro``, ``carriage``, ``tanks``, ...).
    effect : str or None
        Label of the injected effect (the suite maps it to the truth and to the library names counted as
        correct); ``None`` for a null case.
    strength : float
        s = RMS(y_with − y_without)/σ of the injected effect (0 for a null case).
    seed : int
        Seed of the data (noise, drawn parameter values).
    noise : str
        ``white``, ``coloured`` (0.5·σ white + AR(1) φ = 0.995 with stationary σ) or ``drift`` (σ white plus a
        random walk of RMS σ per record); suites may add their own kinds (e.g. the self-generated controls).
    """

    suite: str
    family: str
    effect: str | None
    strength: float
    seed: int
    noise: str = "white"

    @property
    def is_null(self) -> bool:
        return self.effect is None

    @property
    def key(self) -> str:
        what = f"{self.effect}-s{self.strength:g}" if self.effect else "null"
        return f"{self.family}-{what}-{self.noise}-seed{self.seed}"

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# --- code version and thresholds -----------------------------------------------------------------------------

def code_fingerprint(root: Path = ROOT) -> str:
    """SHA-256 (16 hex digits) over the files that decide a case's outcome (see ``_OUTCOME_GLOBS``)."""
    h = hashlib.sha256()
    files = sorted({p for g in _OUTCOME_GLOBS for p in root.glob(g) if p.is_file()})
    for p in files:
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def git_version(root: Path = ROOT) -> dict:
    """Commit, branch and whether the work tree has uncommitted changes (``None`` fields outside a git checkout)."""
    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=20)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    status = git("status", "--porcelain", "--untracked-files=no", "--", "trms_id", "benchmarks/discovery")
    return {"commit": git("rev-parse", "HEAD"), "branch": git("rev-parse", "--abbrev-ref", "HEAD"),
            "dirty": None if status is None else bool(status)}


def default_thresholds() -> dict:
    """The loop's decision thresholds: every field of the default ``DiscoveryOptions`` (with a sensitivity run's
    ``--set`` overrides) except the library."""
    from .common import discovery_options_class, option_overrides

    d = options_dict(discovery_options_class()(**option_overrides()))
    for resource in RESOURCE_OPTIONS:
        d.pop(resource, None)
    return d


def options_dict(options: Any) -> dict:
    """JSON-safe dict of a (frozen dataclass) options object."""
    if hasattr(options, "to_dict"):
        return json.loads(json.dumps(options.to_dict(), default=str))
    return json.loads(json.dumps(dataclasses.asdict(options), default=str))


# --- outcome of one discovery run ----------------------------------------------------------------------------

def outcome_fields(res: Any, case: Case, correct_names: Sequence[str], *,
                   ambiguous_ok: Sequence[str] = (), sigma: Mapping[str, float] | None = None) -> dict:
    """The fields every record carries, read from a :class:`~trms_id.discovery.DiscoveryResult`.

    This is the one place that reads the discovery result, so a change of the loop's API is absorbed here.

    Parameters
    ----------
    res : DiscoveryResult
    case : Case
    correct_names : sequence of str
        Library effects that count as the injected effect (empty for a null case).
    ambiguous_ok : sequence of str
        If given, ``ambiguous`` naming exactly this set is the correct verdict (the truth is structurally
        identical to another effect on these data, discovery.md §2 G2).
    sigma : mapping output -> float, optional
        Noise level for the Σ MSE/σ² test scores (default: the one discovery used).
    """
    sigma = dict(sigma or getattr(res, "sigma", {}) or {})
    verdict = str(res.verdict)
    found = [str(f) for f in res.found]
    ambiguous = [str(a) for a in res.ambiguous]
    # (getattr fallbacks: the baseline row runs the same harness on main's loop, which predates these fields)
    iterations = getattr(res, "iterations", ()) or ()
    cands = list(getattr(res, "first_ranking", None) or (iterations[0].candidates if iterations else ()))
    names = [c.effect.name for c in cands]
    top1 = res.top_candidate
    correct_set = set(correct_names)
    if case.is_null:
        correct = verdict in NULL_OK
    elif ambiguous_ok:
        correct = verdict == "ambiguous" and set(ambiguous) == set(ambiguous_ok)
    else:
        correct = verdict == "found" and bool(found) and found[0] in correct_set
    false_named = [f for f in found if f not in correct_set] if verdict == "found" else []
    if verdict == "ambiguous" and not (set(ambiguous) & correct_set):
        false_named = ["{" + ", ".join(ambiguous) + "}"]
    rec = {
        "verdict": verdict, "found": found, "ambiguous": ambiguous, "top1": top1,
        "top1_correct": (not case.is_null) and top1 in correct_set,
        "rank_true": min((names.index(n) + 1 for n in correct_set if n in names), default=None),
        # places of the truth in the two pre-refit rankings (output-space score, force-space R²), where known
        "rank_true_score": min((c.rank_score for c in cands if c.effect.name in correct_set
                                and getattr(c, "rank_score", None) is not None), default=None),
        "rank_true_force": min((c.rank_force for c in cands if c.effect.name in correct_set
                                and getattr(c, "rank_force", None) is not None), default=None),
        "ranking": names[:8], "candidates_scored": len(names),
        # the first ranking's refits (validation score after, rules passed, adjusted LR p), so that a rule for
        # ordering or choosing can be evaluated on committed records without rerunning the suite
        "refits": _first_refits(res),
        "correct": bool(correct), "false_alarm": case.is_null and verdict in NAMED,
        "false_named": false_named, "named": len(found) if verdict == "found" else (1 if verdict == "ambiguous" else 0),
        "correct_names": sorted(correct_set), "ambiguous_ok": sorted(ambiguous_ok),
        "wall_time_discover": float(getattr(res, "wall_time", float("nan"))),
    }
    rec["solver_success"] = bool(res.final_result.success and res.nominal_result.success)
    rec["nominal_status"] = str(res.nominal_result.status)
    nominal_time = getattr(res, "nominal_fit_time", None)
    if nominal_time is None and hasattr(res.nominal_result, "wall_time_solve"):
        nominal_time = res.nominal_result.wall_time_build + res.nominal_result.wall_time_solve
    rec["nominal_fit_time"] = _finite(nominal_time)
    rec["speed_ratio"] = _finite(getattr(res, "speed_ratio", None))
    rec["peak_memory_mb"] = {k: _finite(v) for k, v in dict(getattr(res, "peak_memory_mb", {}) or {}).items()}
    rec["at_bounds"] = [dict(b) for b in getattr(res, "at_bounds", ())]
    rec["steps_failed"] = [f"{s.step}: {s.reason}" for s in getattr(res, "steps", ()) if s.status == "failed"]
    rec["rule_failures"] = list(getattr(res, "rule_failures", ()))
    for split in ("train", "validation", "test"):
        try:
            rec[f"{split}_score_before"] = _finite(res.before.score(split, sigma))
            rec[f"{split}_score_after"] = _finite(res.after.score(split, sigma))
        except (AttributeError, KeyError, ValueError, ZeroDivisionError):
            rec[f"{split}_score_before"] = rec[f"{split}_score_after"] = None
    try:
        rec["test_mse_before"] = {k: _finite(v) for k, v in res.before.mse("test").items()}
        rec["test_mse_after"] = {k: _finite(v) for k, v in res.after.mse("test").items()}
    except (AttributeError, KeyError):
        pass
    rec["effect_estimates"] = []
    if verdict == "found" and getattr(res, "accepted", ()):
        try:
            rec["effect_estimates"] = [{k: (v if not isinstance(v, float) else _finite(v)) for k, v in e.items()}
                                       for e in res.accepted[0].effect_estimates()]
        except (AttributeError, TypeError):
            pass
    return rec


def _first_refits(res: Any) -> list[dict]:
    """Compact rows of the first ranking's refits: name, validation score after, rules passed, adjusted LR p, and
    the largest KPSS statistic of the refit's training residuals over its 1 % critical value."""
    it = getattr(res, "first_ranked_iteration", None)
    rows = []
    for r in (getattr(it, "refits", ()) or ()):
        rows.append({"name": r.candidate.effect.name, "val_after": _finite(r.val_after),
                     "passed_rules": bool(getattr(r, "passed_rules", False)),
                     "lr_p_adjusted": _finite(getattr(r, "lr_p_adjusted", None)),
                     "kpss_ratio": _finite(getattr(r, "wander", None))})
    return rows


def _finite(v: Any) -> float | None:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def error_record(case: Case, exc: BaseException) -> dict:
    """Record of a case whose run raised: a failure of the tool, never a success; on a null, not a false alarm."""
    return {**case.to_dict(), "name": case.key, "verdict": "error", "found": [], "ambiguous": [], "top1": None,
            "top1_correct": False, "rank_true": None, "correct": False, "false_alarm": False, "false_named": [],
            "named": 0, "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))[-4000:]}


# --- running ---------------------------------------------------------------------------------------------------

TASKS_PER_WORKER = 20  # cases a worker process runs before the pool is replaced


def _worker_init() -> None:
    # One BLAS/IPOPT thread per worker: the runner already uses one process per core.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    logging.basicConfig(level=logging.WARNING)
    _exit_with_parent()


def _exit_with_parent(period: float = 2.0) -> None:
    """End this worker when the process that started it is gone: a benchmark stopped by a signal that skips its
    cleanup (SIGTERM, SIGKILL) otherwise leaves its workers running cases nobody collects, on cores a new run
    needs (seen in stop 23: two killed regenerations left four workers behind)."""
    import threading

    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _run_one(module: str, case: Case) -> tuple[dict, float]:
    """Run one case in a worker (never raises: an exception becomes an ``error`` record); returns (record, peak MB)."""
    import resource

    t0 = time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    rc0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        mod = importlib.import_module(module)
        rec = mod.run(case)
        rec = {**case.to_dict(), "name": case.key, **rec}
    except Exception as exc:  # noqa: BLE001 — a benchmark records failures, it does not stop on them
        rec = error_record(case, exc)
    rec["wall_time"] = time.perf_counter() - t0
    ru1, rc1 = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the case (this worker and any refit workers it waited for): what the case costs on an idle
    # core, unlike the wall time on a shared machine
    rec["cpu_time"] = sum(b.ru_utime + b.ru_stime - a.ru_utime - a.ru_stime for a, b in ((ru0, ru1), (rc0, rc1)))
    peak = ru1.ru_maxrss / 1024.0  # kB on Linux
    return rec, peak


def cache_path(cache_dir: Path, case: Case) -> Path:
    return Path(cache_dir) / case.suite / f"{case.key}.json"


def load_cached(cache_dir: Path, case: Case, fingerprint: str, thresholds: Mapping) -> dict | None:
    """The cached record of ``case`` if it came from the same code and thresholds, else None."""
    p = cache_path(cache_dir, case)
    if not p.is_file():
        return None
    try:
        rec = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if rec.get("fingerprint") != fingerprint or rec.get("thresholds") != json.loads(json.dumps(thresholds)):
        return None
    return rec


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def run_cases(module: str, cases: Sequence[Case], cache_dir: Path, *, thresholds: Mapping, fingerprint: str,
              workers: int = 2, progress: Callable[[dict, int, int], None] | None = None) -> list[dict]:
    """Run every case of a suite module (reusing valid cached records), ``workers`` processes at a time.

    Returns the records in the order of ``cases``. Each new record is written to the cache as soon as it
    finishes (with ``fingerprint``, ``thresholds`` and the worker's peak resident memory in MB).
    """
    records: dict[Case, dict] = {}
    todo = []
    for c in cases:
        rec = load_cached(cache_dir, c, fingerprint, thresholds)
        if rec is not None:
            records[c] = rec
        else:
            todo.append(c)
    done = len(records)
    if todo:
        log.info("%s: %d cached, %d to run on %d workers", module, done, len(todo), workers)

    def store(c: Case, rec: dict, peak: float) -> None:
        nonlocal done
        rec = {**rec, "fingerprint": fingerprint, "thresholds": json.loads(json.dumps(thresholds)),
               "peak_rss_mb": peak}
        _write_atomic(cache_path(cache_dir, c), json.dumps(rec, indent=1, default=str))
        records[c] = rec
        done += 1
        if progress is not None:
            progress(rec, done, len(cases))

    if workers <= 1:
        _worker_init()
        for c in todo:
            store(c, *_run_one(module, c))
    elif todo:
        ctx = multiprocessing.get_context("spawn")
        # A fresh pool every TASKS_PER_WORKER cases per worker bounds the memory a long run accumulates in
        # CasADi/IPOPT caches. (ProcessPoolExecutor's own max_tasks_per_child hung this run on Python 3.11 once
        # every worker had reached its quota: 40 of 100 cases done with 2 workers, no process left.)
        batch = workers * TASKS_PER_WORKER
        for start in range(0, len(todo), batch):
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
                futs = {pool.submit(_run_one, module, c): c for c in todo[start:start + batch]}
                for f in as_completed(futs):
                    store(futs[f], *f.result())
    return [records[c] for c in cases]


# --- statistics ------------------------------------------------------------------------------------------------

def clopper_pearson(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """Exact two-sided binomial interval for k successes in n trials ((nan, nan) for n = 0)."""
    if n == 0:
        return float("nan"), float("nan")
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def upper_bound(k: int, n: int, level: float = LEVEL) -> float:
    """Exact one-sided upper confidence bound of a binomial rate (0 of n: 1 − (1 − level)^(1/n))."""
    if n == 0:
        return float("nan")
    return 1.0 if k == n else float(stats.beta.ppf(level, k + 1, n - k))


def _rate(flags: Iterable[bool]) -> dict:
    f = [bool(x) for x in flags]
    k, n = sum(f), len(f)
    lo, hi = clopper_pearson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else None, "ci95": [lo, hi]}


def _with_upper(flags: Iterable[bool]) -> dict:
    r = _rate(flags)
    r["upper95"] = upper_bound(r["k"], r["n"])
    return r


def summarise(records: Sequence[dict], targets: Mapping[str, float] = TARGETS) -> dict:
    """Rates of a suite's records: per effect and strength, pooled per strength, nulls per noise kind, FDR.

    ``targets`` (``top1_at_s10``, ``top1_at_s3``, ``false_alarm_upper95``) are compared with the pooled top-1
    rates and the one-sided upper bound of the pooled null false-alarm rate.
    """
    effects = [r for r in records if r.get("effect") is not None]
    nulls = [r for r in records if r.get("effect") is None]
    per: dict[str, dict] = {}
    confusion: dict[str, dict[str, int]] = {}
    for r in effects:
        key = f"{r['family']}:{r['effect']}@s={r['strength']:g}"
        per.setdefault(key, []).append(r)
        row = confusion.setdefault(f"{r['family']}:{r['effect']}", {})
        col = _verdict_column(r)
        row[col] = row.get(col, 0) + 1
    per_effect = {k: {"family": v[0]["family"], "effect": v[0]["effect"], "strength": v[0]["strength"],
                      "top1": _rate(r["top1_correct"] for r in v), "correct": _rate(r["correct"] for r in v),
                      "rank_true_median": _median([r.get("rank_true") for r in v]),
                      "errors": sum(r["verdict"] == "error" for r in v)}
                  for k, v in per.items()}
    pooled = {}
    for s in sorted({r["strength"] for r in effects}):
        rs = [r for r in effects if r["strength"] == s]
        pooled[f"s={s:g}"] = {"top1": _rate(r["top1_correct"] for r in rs), "correct": _rate(r["correct"] for r in rs)}
    by_noise = {}
    for kind in sorted({r.get("noise", "white") for r in nulls}):
        rs = [r for r in nulls if r.get("noise", "white") == kind]
        by_noise[kind] = {"false_alarm": _with_upper(r["false_alarm"] for r in rs),
                          "verdicts": _counts(r["verdict"] for r in rs)}
    null_confusion: dict[str, dict[str, int]] = {}
    for r in nulls:
        row = null_confusion.setdefault(f"{r['family']}:null({r.get('noise', 'white')})", {})
        col = _verdict_column(r)
        row[col] = row.get(col, 0) + 1
    named = sum(int(r.get("named", 0)) for r in records)
    false_named = sum(len(r.get("false_named", [])) for r in records)
    fdr = {"false": false_named, "named": named, "rate": false_named / named if named else None,
           "upper95": upper_bound(false_named, named) if named else None}
    fa = _with_upper(r["false_alarm"] for r in nulls)
    checks = {}
    if "s=10" in pooled and pooled["s=10"]["top1"]["rate"] is not None:
        checks["top1_at_s10"] = {"value": pooled["s=10"]["top1"]["rate"], "target": targets["top1_at_s10"],
                                 "pass": pooled["s=10"]["top1"]["rate"] >= targets["top1_at_s10"]}
    if "s=3" in pooled and pooled["s=3"]["top1"]["rate"] is not None:
        checks["top1_at_s3"] = {"value": pooled["s=3"]["top1"]["rate"], "target": targets["top1_at_s3"],
                                "pass": pooled["s=3"]["top1"]["rate"] >= targets["top1_at_s3"]}
    if nulls:
        checks["false_alarm_upper95"] = {"value": fa["upper95"], "target": targets["false_alarm_upper95"],
                                         "pass": fa["upper95"] <= targets["false_alarm_upper95"]}
    wall = [r["wall_time"] for r in records if r.get("wall_time") is not None]
    cpu = [r["cpu_time"] for r in records if r.get("cpu_time") is not None]
    ratio = [r["wall_time_discover"] / r["nominal_fit_time"] for r in records
             if r.get("nominal_fit_time") and r.get("wall_time_discover") and r["nominal_fit_time"] > 0]
    return {"cases": len(records), "effect_cases": len(effects), "null_cases": len(nulls),
            "per_effect": per_effect, "pooled": pooled, "nulls": {"false_alarm": fa, "by_noise": by_noise},
            "fdr": fdr, "confusion": confusion, "null_confusion": null_confusion, "targets": checks,
            "errors": sum(r["verdict"] == "error" for r in records),
            "solver_success": _rate(bool(r.get("solver_success")) for r in records if "solver_success" in r),
            "wall_time_total": float(np.sum(wall)) if wall else None,
            "wall_time_median": float(np.median(wall)) if wall else None,
            "cpu_time_total": float(np.sum(cpu)) if cpu else None,
            "discover_over_nominal_median": float(np.median(ratio)) if ratio else None,
            "peak_rss_mb_max": max((r.get("peak_rss_mb") or 0.0 for r in records), default=None)}


def _verdict_column(r: Mapping) -> str:
    if r["verdict"] == "found":
        return r["found"][0] if r["found"] else "found?"
    if r["verdict"] == "ambiguous":
        return "ambiguous{" + ",".join(sorted(r.get("ambiguous", []))) + "}"
    return r["verdict"]


def _counts(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for i in items:
        out[i] = out.get(i, 0) + 1
    return out


def _median(vals: Sequence[Any]) -> float | None:
    v = [float(x) for x in vals if x is not None]
    return float(np.median(v)) if v else None


# --- markdown --------------------------------------------------------------------------------------------------

def _f(v: Any, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return format(v, spec)


def _pct(r: Mapping) -> str:
    if not r or r.get("n", 0) == 0:
        return "—"
    lo, hi = r["ci95"]
    return f"{r['k']}/{r['n']} = {100 * r['rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def summary_markdown(title: str, summary: Mapping, records: Sequence[dict], header: Mapping[str, Any],
                     notes: Sequence[str] = (), case_rows: bool = True) -> str:
    """Markdown of one suite: header (command, code version, thresholds), target checks, rates, nulls, cases."""
    lines = [f"# {title}", ""]
    lines += [f"Regenerate: `{header['command']}`", "",
              f"Code: commit `{header.get('git', {}).get('commit')}` (branch `{header.get('git', {}).get('branch')}`, "
              f"uncommitted changes: {header.get('git', {}).get('dirty')}), outcome fingerprint "
              f"`{header.get('fingerprint')}`; run {header.get('started')} – {header.get('finished')}; "
              f"{header.get('workers')} worker processes; cases {header.get('cases_done')}/{header.get('cases_planned')}"
              f"{'' if header.get('complete', True) else ' — INCOMPLETE: rates cover the finished cases only'}.", "",
              *([f"Note: {header['note']}", ""] if header.get("note") else []),
              "Thresholds (fixed before the run; every record carries them): `"
              + json.dumps(header.get("thresholds"), sort_keys=True) + "`", ""]
    checks = summary.get("targets", {})
    if checks:
        lines += ["| target | value | required | met |", "|---|---|---|---|"]
        for k, c in checks.items():
            lines.append(f"| {k} | {_f(c['value'], '.3f')} | {'≤' if 'false' in k else '≥'} {c['target']} | "
                         f"{'yes' if c['pass'] else '**no**'} |")
        lines.append("")
    lines += ["## Pooled over effects", "", "| strength | top-1 [95 % CI] | correct verdict [95 % CI] |",
              "|---|---|---|"]
    for s, v in summary["pooled"].items():
        lines.append(f"| {s} | {_pct(v['top1'])} | {_pct(v['correct'])} |")
    fa = summary["nulls"]["false_alarm"]
    fdr = summary["fdr"]
    lines += ["", f"Null cases: false alarms (`found` or `ambiguous`) {fa['k']}/{fa['n']}, one-sided 95 % upper bound "
                  f"{_f(fa.get('upper95'), '.3f')}.",
              f"False-discovery rate among named effects (wrong or spurious effects / all named, effect and null "
              f"cases): {fdr['false']}/{fdr['named']}, upper bound {_f(fdr['upper95'], '.3f')}.",
              f"Errors (a case that raised): {summary['errors']}. Solver success: {_pct(summary['solver_success'])}. "
              f"Wall time per case: median {_f(summary['wall_time_median'], '.1f')} s, total "
              f"{_f(summary['wall_time_total'], '.0f')} s; CPU time total {_f(summary.get('cpu_time_total'), '.0f')} s "
              f"(≈ the run time on one idle core); discover / nominal fit time (median) "
              f"{_f(summary['discover_over_nominal_median'], '.2f')}; peak worker memory "
              f"{_f(summary['peak_rss_mb_max'], '.0f')} MB.", ""]
    lines += ["## Per effect", "", "| family:effect@strength | top-1 [95 % CI] | correct [95 % CI] | median rank of truth |",
              "|---|---|---|---|"]
    for k, v in summary["per_effect"].items():
        lines.append(f"| {k} | {_pct(v['top1'])} | {_pct(v['correct'])} | {_f(v['rank_true_median'], '.1f')} |")
    lines += ["", "## Null cases by noise", "", "| noise | false alarms [one-sided 95 % upper bound] | verdicts |",
              "|---|---|---|"]
    for kind, v in summary["nulls"]["by_noise"].items():
        f = v["false_alarm"]
        lines.append(f"| {kind} | {f['k']}/{f['n']} [{_f(f['upper95'], '.3f')}] | "
                     + ", ".join(f"{a}: {b}" for a, b in sorted(v["verdicts"].items())) + " |")
    conf = {**summary["confusion"], **summary["null_confusion"]}
    if conf:
        cols = sorted({c for row in conf.values() for c in row})
        lines += ["", "## Confusion (rows: truth; columns: verdict, first named effect)", "",
                  "| truth | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
        for row, v in conf.items():
            lines.append(f"| {row} | " + " | ".join(str(v.get(c, 0)) for c in cols) + " |")
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    if case_rows:
        lines += ["", "## Cases", "", "| case | verdict | named | top-1 | rank of truth | validation score before → "
                  "after | wall s |", "|---|---|---|---|---|---|---|"]
        for r in records:
            named = ", ".join(r.get("found", [])) or ("{" + ", ".join(r.get("ambiguous", [])) + "}"
                                                       if r.get("ambiguous") else "—")
            lines.append(f"| {r['name']} | {r['verdict']} | {named} | {r.get('top1')} | {_f(r.get('rank_true'), 'd')} | "
                         f"{_f(r.get('validation_score_before'))} → {_f(r.get('validation_score_after'))} | "
                         f"{_f(r.get('wall_time'), '.0f')} |")
    return "\n".join(lines) + "\n"


def overview_markdown(docs: Sequence[Mapping], baselines: Sequence[Mapping] = ()) -> str:
    """``results.md``: one row per suite (and per baseline suite) — the issue-13 targets side by side."""
    lines = ["# Discovery benchmarks: overview", "",
             "Rows: each suite's committed result (`results_<suite>.json`) and the baseline of main before issue 13 "
             "(`baseline_main/`). Rates with exact 95 % intervals; false alarms: `found` or `ambiguous` on a null, "
             "with the one-sided 95 % upper bound (target ≤ 0.05). Regenerate: "
             "`python benchmarks/discovery/regenerate.py` (or `run.py --suite …`).", "",
             "| suite | code | seeds | top-1 s=10 (≥ 90 %) | top-1 s=3 (≥ 70 %) | correct s=10 | correct s=3 | "
             "false alarms [upper 95 %] | FDR [upper 95 %] | errors | median s/case |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, group in (("this branch", docs), ("main (baseline)", baselines)):
        for d in group:
            s, h = d["summary"], d["header"]
            p10, p3 = s["pooled"].get("s=10", {}), s["pooled"].get("s=3", {})
            fa, fdr = s["nulls"]["false_alarm"], s["fdr"]
            commit = (h.get("git") or {}).get("commit") or ""
            lines.append(f"| {h['suite']} | {label} `{commit[:7]}` | {h['seeds']} | {_pct(p10.get('top1'))} | "
                         f"{_pct(p3.get('top1'))} | {_pct(p10.get('correct'))} | {_pct(p3.get('correct'))} | "
                         f"{fa['k']}/{fa['n']} [{_f(fa.get('upper95'), '.3f')}] | {fdr['false']}/{fdr['named']} "
                         f"[{_f(fdr.get('upper95'), '.3f')}] | {s['errors']} | {_f(s.get('wall_time_median'), '.0f')} |")
    return "\n".join(lines) + "\n"
