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

import sys
from pathlib import Path

from trms_id.analysis.bench import GYRO_TRUTH, grid_main, gyro_case

TITLE = ("Undeclared-effect benchmark, MEMS gyro (gyro.nonlinear, ideal drive, θ_x measured, σ = 1e-7 rad, "
         "20 samples/period, 40 periods)")
NOTES = ("Top-1: the first candidate of the output-space score ranking is the injected effect (G2: G2 or RB, "
         "structurally identical). Correct verdict: the first accepted effect is the injected one; for G2, "
         "`ambiguous` with exactly {G2, RB} named (discovery.md §2); for a negative control, nothing accepted. "
         "Test score: MSE/σ² on the test record (1 at the noise floor). Oracle: the true structure refitted on "
         "the same data (for G2 the loop adds nothing, so its after/oracle ratio measures what the ambiguity costs).")


def main(argv=None) -> int:
    return grid_main(argv, __doc__, GYRO_TRUTH, gyro_case,
                     Path(__file__).resolve().parent / "results" / "bench_discovery_gyro", TITLE, NOTES)


if __name__ == "__main__":
    sys.exit(main())
