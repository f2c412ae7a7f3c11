"""Coverage of nominal 95 % intervals by covariance method on white and AR(1)-coloured synthetic noise.

Usage::

    python experiments/uncertainty_calibration.py [--seeds 100] [--boot-seeds 20] [--resamples 30]

Model: the first-order lag of ``tests/models/first_order.py`` (gain K, time constant T, sensor offset b;
truth K = 2, T = 0.5 s, b = 0.1 m), a PRBS drive (2 Hz bit rate), 25 s at 20 Hz (500 samples), fitted from
K = 1.5, T = 0.8, b = 0 with the project's estimator (multiple shooting, one start). Noise on the output, from
the project's noise code (``trms_id.data.noise``) with one seed per realisation:

* ``white``: σ = 0.02;
* ``ar1_0.9`` / ``ar1_0.98``: AR(1) of stationary σ = 0.05 and pole 0.9 / 0.98, plus white σ = 0.005.

For each case and method the fraction of (seed, parameter) pairs whose interval ``value ± 1.96·stderr``
contains the truth is counted, with a Clopper–Pearson 95 % interval of that fraction; and the median ratio
of the method's standard error to the Gauss–Newton one. Writes ``experiments/uncertainty_calibration.json``
and ``.md`` (the committed numbers come from the default arguments).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trms_id.data.synthetic import make_synthetic  # noqa: E402
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment, UncertaintyOptions  # noqa: E402
from trms_id.models.registry import build_model, load_system_file  # noqa: E402

TRUTH = {"K": 2.0, "T": 0.5, "b": 0.1}
START = {"K": 1.5, "T": 0.8, "b": 0.0}
INPUT = {"u": {"type": "prbs", "frequency": 2.0, "order": 9, "amplitude": 1.0, "seed": 1}}
CASES = {
    "white": {"y": {"sigma": 0.02}},
    "ar1_0.9": {"y": {"ar1_sigma": 0.05, "ar1_phi": 0.9, "sigma": 0.005}},
    "ar1_0.98": {"y": {"ar1_sigma": 0.05, "ar1_phi": 0.98, "sigma": 0.005}},
}
METHODS = {
    "gauss_newton": {"method": "gauss_newton"},
    "sandwich": {"method": "sandwich"},
    "hac": {"method": "hac"},
    "hac (no prewhitening)": {"method": "hac", "prewhiten": False},
    "block_bootstrap": {"method": "block_bootstrap"},
}


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--boot-seeds", type=int, default=20, help="seeds for the (costly) block bootstrap")
    ap.add_argument("--resamples", type=int, default=30, help="bootstrap resamples per fit")
    ap.add_argument("--out", type=Path, default=ROOT / "experiments" / "uncertainty_calibration")
    args = ap.parse_args(argv)
    model = build_model(load_system_file(ROOT / "tests" / "models" / "first_order.py"))
    rows = []
    for case, noise in CASES.items():
        for label, spec in METHODS.items():
            n_seeds = args.boot_seeds if spec["method"] == "block_bootstrap" else args.seeds
            if spec["method"] == "block_bootstrap":
                spec = {**spec, "resamples": args.resamples}
            hits, ratios, fails = 0, [], 0
            t0 = time.perf_counter()
            for seed in range(n_seeds):
                ds = make_synthetic(model, inputs=INPUT, true_params=TRUTH, noise=noise, seed=seed, duration=25.0,
                                    dt=0.05)
                exp = Experiment(name="lag", t=ds.t, u=ds.columns(("u",)), y=ds.columns(("y",)), outputs=("y",),
                                 x0={"x": 0.0}, x0_free="none")
                opts = EstimationOptions(uncertainty=UncertaintyOptions(**{**spec, "seed": seed}
                                                                        if spec["method"] == "block_bootstrap"
                                                                        else spec))
                res = EstimationProblem(model, exp, model.parameters.with_values(START), opts).solve()
                if not res.success or any(e.stderr is None for e in res.estimates):
                    fails += 1
                    continue
                for e in res.estimates:
                    hits += abs(e.value - TRUTH[e.name]) <= 1.96 * e.stderr
                    ratios.append(e.stderr / e.stderr_gauss_newton)
            n = 3 * (n_seeds - fails)
            lo, hi = clopper_pearson(hits, n)
            rows.append({"noise": case, "method": label, "seeds": n_seeds, "failed_fits": fails, "intervals": n,
                         "coverage": hits / n, "coverage_ci95": [lo, hi],
                         "median_stderr_ratio_to_gauss_newton": float(np.median(ratios)),
                         "wall_time_s": time.perf_counter() - t0})
            print(f"{case:9s} {label:22s} coverage {hits / n:.3f} [{lo:.3f}, {hi:.3f}]  "
                  f"se/se_GN {np.median(ratios):.2f}  ({n_seeds} seeds, {time.perf_counter() - t0:.0f} s)",
                  flush=True)
    doc = {"command": "python experiments/uncertainty_calibration.py " + " ".join(argv or sys.argv[1:]),
           "model": "tests/models/first_order.py", "truth": TRUTH, "start": START, "samples": 500,
           "nominal": 0.95, "rows": rows}
    args.out.with_suffix(".json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    lines = ["# Coverage of 95 % intervals by covariance method", "",
             "Generated by `python experiments/uncertainty_calibration.py` (defaults: 100 seeds, 20 for the "
             "bootstrap with 30 resamples each); see the script's docstring for the model, the data and the noise.",
             "Coverage = fraction of (seed, parameter) pairs whose interval value ± 1.96·stderr contains the "
             "truth (3 parameters per seed); bracket: Clopper–Pearson 95 % interval of that fraction.", "",
             "| noise | method | seeds | coverage | 95 % CI | median stderr / Gauss–Newton |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["coverage_ci95"]
        lines.append(f"| {r['noise']} | {r['method']} | {r['seeds']} | {r['coverage']:.3f} | [{lo:.3f}, {hi:.3f}] "
                     f"| {r['median_stderr_ratio_to_gauss_newton']:.2f} |")
    args.out.with_suffix(".md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
