"""Undeclared-effect benchmark on the 2-DOF TRMS (issue 5): T3 (gyroscopic on pitch) and T4 (main-rotor reaction on yaw).

The nominal structure is ``trms.newton`` without the gyroscopic torque, without both rotor → beam
couplings and with viscous-only friction; the truth adds back one of them (T3: slot ``gyroscopic`` = on
with k_g scaled; T4: slot ``coupling_main_yaw`` = momentum with k_m scaled), sized by
s = max over outputs RMS(y_with − y_without)/σ on the first training input. σ = 1 mrad on both angles,
50 Hz, 10 s records, train = 2, validation = 1, test = 1 experiments (2-input sine/square mixes), plus the
five negative controls of discovery.md §2. The scenarios are :func:`trms_id.analysis.bench.two_dof_case`.
Run ``python experiments/bench_discovery_2dof.py [--strengths 3 10] [--seeds 3] [--no-controls]``; writes
experiments/results/bench_discovery_2dof.{json,md}.
"""

from __future__ import annotations

import sys
from pathlib import Path

from trms_id.analysis.bench import TWO_DOF_TRUTH, grid_main, two_dof_case

TITLE = "Undeclared-effect benchmark, 2-DOF TRMS (trms.newton, σ = 1 mrad, 50 Hz, 10 s records)"
NOTES = ("Top-1: the first candidate of the output-space score ranking is the injected effect (T4: T4i or T4, the "
         "truth is the spin-up form T4i). Correct verdict: the first accepted effect is the injected one; for a "
         "negative control, nothing accepted. Test score: Σ over outputs of MSE/σ² on the test record (2 at the "
         "noise floor). Oracle: the true structure refitted on the same data. Parameter error of T4 compares the "
         "J_m of T4i with the truth's k_m (the same torque form).")


def main(argv=None) -> int:
    return grid_main(argv, __doc__, TWO_DOF_TRUTH, two_dof_case,
                     Path(__file__).resolve().parent / "results" / "bench_discovery_2dof", TITLE, NOTES)


if __name__ == "__main__":
    sys.exit(main())
