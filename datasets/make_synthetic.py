"""Regenerate ``datasets/synthetic/`` bit for bit: the seeds' experiments simulated with the default TRMS models.

Usage::

    python datasets/make_synthetic.py            # (re)write datasets/synthetic/
    python datasets/make_synthetic.py --check    # regenerate into a temporary folder and compare bytes;
                                                 # exit 1 if any file differs, is missing or is extra

Contents: Rahideh Table 3 modes 1–5 on ``trms.newton`` and the four 1-DOF inputs (Rahideh Figs 11–14) on
``trms.horizontal`` / ``trms.vertical``, all with the models' default parameters and initial states.

Choices (defaults of this script, not values from the seeds):

- Inputs are held constant over each stored sample (``STORE_DT`` = 20 ms) and integrated by RK4 with
  ``SUBSTEPS`` = 20 steps per sample, i.e. the 1 ms step of Rahideh §2.2. Holding the inputs at the
  stored rate means that a model re-simulated from the stored inputs reproduces the stored outputs
  exactly (up to noise), which recovery tests need; 50 Hz is ample for beam dynamics below ~2 Hz, and
  keeps the folder well under 1 MB (full ``repr`` precision is ~20 bytes a value).
- Durations are the experiments' defaults (20 s; ``pitch_sine`` 50 s, one period of 0.02 Hz).
- Measurement noise on the angles: white Gaussian σ = 0.5 mrad, then quantisation by an encoder of
  16384 counts/rev (0.38 mrad step). The default models answer Table 3 with angle swings of about
  10–100 mrad, so this keeps the signal-to-noise ratio useful while exercising the quantiser.
  Inputs are stored exactly (they are commanded voltages).
- One fixed noise seed per dataset (``SEED``), recorded in each sidecar.

Bit-for-bit equality holds for the same library versions on the same platform; a different libm or
CasADi build may change the last digit of a few values, which ``--check`` reports as a difference.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # run from a checkout without installing

from trms_id.data import Dataset, write_dataset  # noqa: E402
from trms_id.data.regenerate import regenerate  # noqa: E402
from trms_id.data.inputs import get_experiment  # noqa: E402
from trms_id.integrators import IntegratorOptions  # noqa: E402
from trms_id.models.registry import build_model, load_system_file  # noqa: E402
from trms_id.data.synthetic import make_synthetic  # noqa: E402

STORE_DT = 0.02  # s, stored sample time and input hold interval
SUBSTEPS = 20  # RK4 steps per stored sample → 1 ms integration step (Rahideh §2.2)
ANGLE_NOISE = {"sigma": 5e-4, "counts_per_rev": 16384}  # rad; a default, not a seed value
ANGLES = ("alpha_v", "alpha_h")

# (dataset name, named experiment, noise seed); the model is the experiment's (inputs.Experiment.model).
DATASETS = (
    ("rahideh_mode_1", "rahideh_mode_1", 1),
    ("rahideh_mode_2", "rahideh_mode_2", 2),
    ("rahideh_mode_3", "rahideh_mode_3", 3),
    ("rahideh_mode_4", "rahideh_mode_4", 4),
    ("rahideh_mode_5", "rahideh_mode_5", 5),
    ("yaw_sine", "yaw_sine", 6),
    ("yaw_square", "yaw_square", 7),
    ("pitch_sine", "pitch_sine", 8),
    ("pitch_square", "pitch_square", 9),
)


def generate_trms(out: Path) -> list[Path]:
    """Write every dataset of :data:`DATASETS` and the folder README into ``out``."""
    integ = IntegratorOptions("rk4", substeps=SUBSTEPS)
    models: dict = {}
    written = []
    rows = []
    for name, exp_name, seed in DATASETS:
        exp = get_experiment(exp_name)
        if exp.model not in models:
            models[exp.model] = build_model(exp.model)
        model = models[exp.model]
        noise = {o: ANGLE_NOISE for o in model.output_names if o in ANGLES}
        ds = make_synthetic(model, exp_name, noise=noise, seed=seed, dt=STORE_DT, integrator=integ, name=name)
        ds = Dataset(ds.name, ds.t, ds.signals, ds.units, {**ds.meta, "script": "datasets/make_synthetic.py"})
        written.append(write_dataset(ds, out))
        rows.append(f"| `{name}` | {exp.source} | `{exp.model}` | {exp.duration:g} | {', '.join(ds.names)} |")
    readme = out / "README.md"
    readme.write_text(_README.format(dt=STORE_DT, sub=SUBSTEPS, sigma=ANGLE_NOISE["sigma"],
                                     counts=ANGLE_NOISE["counts_per_rev"], rows="\n".join(rows)), encoding="utf-8")
    return written + [readme]


def generate_emps_demo(out: Path) -> list[Path]:
    """A tiny EMPS dataset set exercising the same machinery (for tests while the TRMS models are absent)."""
    model = build_model(load_system_file(HERE.parent / "configs" / "models" / "emps.py"))
    integ = IntegratorOptions("rk4", substeps=2)
    written = []
    for name, spec, seed in (
        ("emps_prbs", {"type": "prbs", "frequency": 20.0, "amplitude": 1.0, "order": 7, "seed": 3}, 11),
        ("emps_sine", {"type": "sine", "frequency": 2.0, "amplitude": 0.5}, 12),
    ):
        ds = make_synthetic(model, inputs={"u": spec}, noise={"q": {"sigma": 1e-5, "quant_step": 1e-6}},
                            seed=seed, duration=1.0, dt=STORE_DT / 4, integrator=integ, name=name)
        written.append(write_dataset(ds, out))
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate datasets/synthetic/ bit for bit.")
    ap.add_argument("--check", action="store_true",
                    help="regenerate into a temporary folder and compare bytes with --out; exit 1 on a difference")
    ap.add_argument("--out", type=Path, default=HERE / "synthetic", help="dataset folder (default: %(default)s)")
    ap.add_argument("--demo-emps", action="store_true", help=argparse.SUPPRESS)  # machinery test without TRMS
    args = ap.parse_args(argv)
    return regenerate(generate_emps_demo if args.demo_emps else generate_trms, args.out, args.check)


_README = """# Synthetic TRMS datasets

Generated by `datasets/make_synthetic.py` — do not edit; regenerate with `python datasets/make_synthetic.py`
and verify with `python datasets/make_synthetic.py --check`.

Each dataset is `<name>.csv` (column `t` in s, then the model inputs in V and outputs in rad, full float
precision) with a sidecar `<name>.yaml` (units, sample time, row count, and `meta`: generating model and
structure, true parameters, initial state, input specification, integrator, noise and seed).

Stored sample time {dt:g} s; inputs held over each sample (zero-order hold) and integrated with RK4,
{sub} steps per sample. Angle measurements carry white noise σ = {sigma:g} rad and {counts} counts/rev encoder
quantisation (chosen defaults, not seed values). Durations and zero offsets/phases are defaults: the seeds
give only input type, frequency and amplitude.

| dataset | source | model | duration (s) | columns |
|---|---|---|---|---|
{rows}
"""


if __name__ == "__main__":
    sys.exit(main())
