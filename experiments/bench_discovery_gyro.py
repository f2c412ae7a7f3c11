"""Undeclared-effect benchmark on the MEMS rate gyro (issue 5): G1 quadrature, G2 zero-rate output, G3 Euler term.

Model ``gyro.nonlinear`` with the ideal drive (θ_z = Z₀·cos ω_zn·t) and ``time_scale`` T = 1/ω_n, so the
data grid is in units of T: 20 samples per drive period, 40 periods per record (the sense axis at
Q = 50 — a benchmark default, lower than the model's 1e3 so that the sense transient settles within a
short record). Only the sense angle θ_x is measured, σ = 1e-7 rad (benchmark default). Platform rate
Ω_y: constant 10 rad/s and a slow sine 10 ± 5 rad/s (train), 8 rad/s (validation), 12 ∓ 4 rad/s
(test); Ω̇_y enters as the input ``rate_dot_y``. G2 is structurally identical to a platform-rate offset (library
entry RB) on every record of one mounting: the correct verdict there is ``ambiguous {G2, RB}``. Effects sized by
s = RMS(θ_x,with − θ_x,without)/σ on the changing-rate training record (G3 acts only there). Plus the five
negative controls of discovery.md §2. The scenarios are :func:`trms_id.analysis.bench.gyro_case`.
Run ``python experiments/bench_discovery_gyro.py [--strengths 3 10] [--seeds 3] [--no-controls]``; writes
experiments/results/bench_discovery_gyro.{json,md}.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trms_id.analysis.bench import CONTROLS, GYRO_TRUTH, gyro_case, run_grid, summarise, summary_markdown

TITLE = ("Undeclared-effect benchmark, MEMS gyro (gyro.nonlinear, ideal drive, θ_x measured, σ = 1e-7 rad, "
         "20 samples/period, 40 periods)")
NOTES = ("Top-1: the first candidate of the output-space score ranking is the injected effect (G2: G2 or RB, "
         "structurally identical). Correct verdict: the first accepted effect is the injected one; for G2, "
         "`ambiguous` with exactly {G2, RB} named (discovery.md §2); for a negative control, nothing accepted. "
         "Test score: MSE/σ² on the test record (1 at the noise floor). Oracle: the true structure refitted on "
         "the same data (for G2 the loop adds nothing, so its after/oracle ratio measures what the ambiguity costs).")


def _markdown(records: list[dict]) -> str:
    return summary_markdown(TITLE, summarise(records), records, [NOTES])


def _progress(rec: dict) -> None:
    print(f"{rec['name']}: {rec['verdict']} {rec['found']} {rec.get('ambiguous', [])} top1={rec['top1']} "
          f"({rec['wall_time']:.0f} s)", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--strengths", type=float, nargs="+", default=[3.0, 10.0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--effects", nargs="+", default=list(GYRO_TRUTH))
    ap.add_argument("--no-controls", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results" / "bench_discovery_gyro"))
    args = ap.parse_args(argv)
    run_grid(lambda e, s, seed: gyro_case(e, s, seed), args.effects, args.strengths, args.seeds, Path(args.out),
             _markdown, _progress, controls=() if args.no_controls else CONTROLS,
             run_control=lambda c, seed: gyro_case(None, 0.0, seed, c), summary=summarise)
    return 0


if __name__ == "__main__":
    sys.exit(main())
