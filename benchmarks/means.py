"""Measure the estimator's design choices (issue 7, "Means: measure each") on the benchmark problems.

Each variant changes one EstimationOptions setting from the defaults and fits the same data as
``run.py`` (same cases, same start, same truth), in fresh worker processes, trms-id only:

    python benchmarks/means.py                       # writes benchmarks/means.json and means.md
    python benchmarks/means.py --cases trms_1x30 --out /tmp/means

The table gives each variant's total time (initial simulation + graph build + solve), iterations and
maximum relative parameter error, and its time over the default's in the same run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run  # noqa: E402  (the benchmark's cases and isolated worker)

#: (label, EstimationOptions overrides, why it is measured)
VARIANTS = (
    ("default", {}, "multiple shooting, 10 samples per interval, Gauss–Newton, MUMPS, 2 threads"),
    ("1 thread", {"threads": 1}, "thread-parallel interval maps"),
    ("SPRAL", {"linear_solver": "spral"}, "IPOPT's other shipped sparse linear solver"),
    ("5 samples / interval", {"shooting_interval": 5}, "choice of shooting interval"),
    ("20 samples / interval", {"shooting_interval": 20}, "choice of shooting interval"),
    ("exact Hessian", {"hessian": "exact"}, "Gauss–Newton against the exact Lagrangian Hessian"),
    ("single shooting", {"method": "single_shooting"}, "multiple against single shooting (same derivatives)"),
)

DEFAULT_CASES = ("trms_1x30", "trms_1x60_1k", "gyro_0p2")


def measure(case_names, time_limit: float) -> dict:
    specs = [s for s in run.case_specs(quick=False) if s["group"] in case_names]
    rows = []
    for label, overrides, why in VARIANTS:
        for spec in specs:
            print(f"[means] {label:24s} {spec['name']} ...", flush=True)
            rec = run.run_one(spec, "trms_id", isolate=True, timeout=time_limit, estimator_options=overrides)
            rows.append({"variant": label, "options": overrides, "why": why, "case": spec["name"],
                         "samples": run.n_samples(spec), "record": rec})
    return {"meta": run._meta(False, argparse.Namespace(no_isolate=False, time_limit=time_limit)), "rows": rows}


def to_markdown(res: dict) -> str:
    cases = list(dict.fromkeys(r["case"] for r in res["rows"]))
    base = {r["case"]: r["record"].get("wall_time_total") for r in res["rows"] if r["variant"] == "default"}
    lines = ["# Estimator design choices, measured (issue 7)", "",
             f"Run {res['meta']['date']}, commit {res['meta']['commit']}, {res['meta']['cpu_count']} CPUs. "
             "One option changed from the defaults per row; same data and start as benchmarks/run.py. "
             "Cells: total s (initial simulation + graph build + solve) / IPOPT iterations / max relative "
             "parameter error / time over the default.", "",
             "| variant | what it measures | " + " | ".join(cases) + " |",
             "|---|---|" + "---|" * len(cases)]
    for label, _, why in VARIANTS:
        cells = [label, why]
        for c in cases:
            r = next((x["record"] for x in res["rows"] if x["variant"] == label and x["case"] == c), None)
            if r is None or r.get("status") != "ok":
                cells.append("—" if r is None else r.get("status", "—"))
                continue
            t, b = r["wall_time_total"], base.get(c)
            ratio = f"{t / b:.2f}×" if b else "—"
            conv = "" if r.get("success") else " (not converged)"
            cells.append(f"{t:.3g} s / {r['iterations']} / {run._fmt(r['errors'].get('max_rel'))} / {ratio}{conv}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(DEFAULT_CASES),
                    help=f"comma-separated subset of {', '.join(run.CASE_NAMES)} (sweep excluded)")
    ap.add_argument("--out", default=str(HERE), help="folder for means.json and means.md")
    ap.add_argument("--time-limit", type=float, default=600.0, help="seconds per fit before it is killed")
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    unknown = [c for c in names if c not in run.CASE_NAMES or c == "sweep"]
    if unknown:
        print(f"error: --cases: unknown case {unknown[0]!r}", file=sys.stderr)
        return 2
    res = measure(names, args.time_limit)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "means.json").write_text(json.dumps(run._clean(res), indent=1, allow_nan=False))
    md = to_markdown(res)
    (out / "means.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
