"""Undeclared-effect benchmark of ``trms-id discover`` (issue 5): top-1 rate, FDR, oracle fraction, confusion matrix.

1-DOF horizontal TRMS (``trms.horizontal``), effects T1h, T2, T5h, T6h, T7h and the five negative controls
(scenarios: :func:`trms_id.analysis.bench.make_scenario`, tables: :func:`trms_id.analysis.bench.summarise`).
Run ``python experiments/bench_discovery.py [--quick] [--seeds N] [--out STEM]``; writes STEM.json and STEM.md
(default experiments/results/bench_discovery). ``--quick``: s = 10 only, one seed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trms_id.analysis.bench import CONTROLS, EFFECTS, make_scenario, run_case, run_grid, summarise, summary_markdown

TITLE = "Undeclared-effect benchmark (trms.horizontal, σ = 1 mrad, 50 Hz, 15 s records)"
NOTES = ("Top-1: the first candidate of the output-space score ranking (first iteration) is the injected effect. "
         "Correct verdict: the first accepted effect is the injected one; for a negative control, nothing "
         "accepted. Ambiguous: confusable candidates both passed and their validation errors did not differ "
         "significantly (the loop then names no effect). Test score: MSE/σ² on the test record (1 at the noise "
         "floor). Oracle: the true structure refitted on the same data.")


def _markdown(records: list[dict]) -> str:
    return summary_markdown(TITLE, summarise(records), records, [NOTES])


def _progress(rec: dict) -> None:
    print(f"{rec['name']}: {rec['verdict']} {rec['found']} top1={rec['top1']} ({rec['wall_time']:.1f} s)", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "bench_discovery"))
    args = ap.parse_args(argv)
    strengths = (10.0,) if args.quick else (3.0, 10.0)
    records = run_grid(lambda e, s, seed: run_case(make_scenario(e, s, seed=seed)), EFFECTS, strengths,
                       1 if args.quick else args.seeds, Path(args.out), _markdown, _progress, controls=CONTROLS,
                       run_control=lambda c, seed: run_case(make_scenario(None, seed=seed, control=c)),
                       summary=summarise)
    print(_markdown(records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
