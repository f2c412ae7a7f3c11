"""Reproduce every fit of experiments/real_data_fits.md on the measured recordings (../shared/data).

Usage::

    python experiments/run_real_fits.py [--work runs/real_fits] [--only NAME ...]

Each fit is run exactly as ``trms-id fit configs/<name>.yaml`` would run it (``trms_id.pipeline.run_fit``), into
a fresh run folder under ``--work`` (ignored by git). The small derived results — ``result.json``, ``report.md``
and one or two figures — are then copied to ``experiments/results/<name>/``; the recordings themselves are never
copied. On top of the standard run folders the script computes what the write-up quotes:

* the helicopter structures compared on the held-out runs with ``trms-id compare`` (Table-4 style);
* the EMPS parameters beside the published reference values, and the one-interval prediction error beside the
  free-run error (a free run of the integrating plant may drift; a short prediction may not);
* the AERO rotor time constant and thrust at the operating point, and the thrust-map identifiability probe;
* the MPU6050 scale factor of each run and their spread.

Everything lands in ``experiments/results/real_fits_summary.json``. Needs the data directory
(``$TRMS_ID_DATA`` or ``../shared/data``); exits with status 2 when a dataset is missing.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trms_id.cli import main as cli_main  # noqa: E402
from trms_id.config import load_config  # noqa: E402
from trms_id.data.measured import dataset_status  # noqa: E402
from trms_id.pipeline import estimation_options, load_data, run_fit  # noqa: E402

RESULTS = ROOT / "experiments" / "results"

# name -> figures (file names in the run folder's figures/) worth committing
FITS: dict[str, tuple[str, ...]] = {
    "heli2dof": ("validation_heli2dof_pitch_may19_2.png", "validation_heli2dof_yaw_may19_2.png"),
    "heli2dof_viscous": ("validation_heli2dof_yaw_may19_2.png",),
    "heli2dof_nocentrifugal": ("validation_heli2dof_yaw_may19_2.png",),
    "emps": ("train_emps_training.png",),
    "emps_segments": (),
    "aero_pitch": ("train_aero_pitch_step.png",),
    "aero_pitch_thrustmap": (),
    "mpu6050": (),  # 300 s of 20 Hz ripple is unreadable at page size: a zoomed figure is drawn below
    "mpu6050_yaw_fast": (),
    "mpu6050_pitch_slow": (),
    "mpu6050_roll_fast": (),
}
DATASETS = {
    "heli2dof": ("heli2dof_pitch_may17", "heli2dof_pitch_may19_1", "heli2dof_pitch_may19_2", "heli2dof_yaw_may17",
                 "heli2dof_yaw_may19_1", "heli2dof_yaw_may19_2"),
    "emps": ("emps_training",),
    "aero_pitch": ("aero_pitch_step",),
    "mpu6050": ("mpu6050_yaw_slow", "mpu6050_yaw_fast", "mpu6050_pitch_slow", "mpu6050_roll_fast"),
}
# Janot, Gautier & Brunot (2019), EMPS reference model (datasets/manifest.yaml, emps_training)
EMPS_PUBLISHED = {"M": 95.1, "Fv": 203.5, "Fc": 20.4, "offset": -3.16}
GYRO_RUNS = {"mpu6050": ("mpu6050_yaw_slow", "z"), "mpu6050_yaw_fast": ("mpu6050_yaw_fast", "z"),
             "mpu6050_pitch_slow": ("mpu6050_pitch_slow", "y"), "mpu6050_roll_fast": ("mpu6050_roll_fast", "x")}


def _family(name: str) -> str:
    return next(k for k in DATASETS if name.startswith(k))


def fit_one(name: str, work: Path) -> dict:
    """Run configs/<name>.yaml into work/<name> and copy the small results; returns the outcome's key numbers."""
    folder = work / name
    if folder.exists():
        shutil.rmtree(folder)
    outcome = run_fit(ROOT / "configs" / f"{name}.yaml", out=folder)
    dest = RESULTS / name
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    if FITS[name] or name in ("emps", "mpu6050"):  # these two get figures drawn here as well
        (dest / "figures").mkdir()
    for f in ("result.json", "report.md"):
        shutil.copy2(folder / f, dest / f)
    for fig in FITS[name]:
        shutil.copy2(folder / "figures" / fig, dest / "figures" / fig)
    res = outcome.result
    mse = {split: {exp: {o: m["mse"] for o, m in rec["metrics"].items()} for exp, rec in recs.items()}
           for split, recs in outcome.evaluation.items() if recs}
    return {"success": bool(outcome.success), "fit_status": outcome.status,
            "problems": list(outcome.diagnostics.problems), "status": res.status, "iterations": res.iterations,
            "wall_time_s": res.wall_time_build + res.wall_time_solve,
            "uncertainty": res.uncertainty_method,
            "parameters": {e.name: {"value": e.value, "stderr": e.stderr, "stderr_gauss_newton": e.stderr_gauss_newton,
                                    "at_bound": e.at_bound, "unit": e.unit}
                           for e in res.estimates},
            "mse": mse, "identifiability": res.identifiability.to_dict(), "outcome": outcome}


def heli_compare(work: Path) -> dict:
    """``trms-id compare`` of the helicopter structures on their held-out runs (May19_2)."""
    out = work / "heli2dof_compare"
    if out.exists():
        shutil.rmtree(out)
    runs = [str(work / n) for n in ("heli2dof", "heli2dof_viscous", "heli2dof_nocentrifugal")]
    code = cli_main(["compare", *runs, "--out", str(out), "--labels", "Coulomb + centrifugal (heli2dof)",
                     "viscous friction", "no centrifugal/Coriolis"])
    if code != 0:
        raise RuntimeError(f"trms-id compare exited with {code}")
    dest = RESULTS / "heli2dof_compare"
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for f in ("comparison.md", "comparison.csv", "comparison.tex"):
        shutil.copy2(out / f, dest / f)
    result = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    # the run folders by name (their committed copies are experiments/results/<name>/), not this machine's paths
    result["runs"] = [Path(r).name for r in result["runs"]]
    (dest / "comparison.json").write_text(json.dumps(result, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return result


def emps_extras(fit: dict) -> dict:
    """Published-value table and the one-interval prediction error of the EMPS fit."""
    from trms_id.estimation import free_run
    from trms_id.simulation import simulate

    outcome = fit["outcome"]
    rows = {}
    for name, ref in EMPS_PUBLISHED.items():
        v = fit["parameters"][name]["value"]
        rows[name] = {"identified": v, "stderr": fit["parameters"][name]["stderr"], "published": ref,
                      "relative_difference": (v - ref) / abs(ref)}
    cfg = load_config(ROOT / "configs" / "emps.yaml")
    model = outcome.model
    loaded = load_data(cfg, model)
    exp = loaded.experiments["train"][0]
    params = outcome.result.parameters
    integ = estimation_options(cfg).integrator
    k_int = cfg.estimation.shooting_interval
    q = exp.y[:, 0]
    # One-interval prediction: restart every shooting interval from the measured position and the velocity of
    # the measured position (central difference; the encoder step is 50 nm, so this velocity is exact to
    # ~1e-5 m/s), simulate one interval with the fitted parameters, compare with the measured position.
    v = np.gradient(q, exp.t)
    err = np.full(exp.n, np.nan)
    starts = np.arange(0, exp.n - 1, k_int)
    for k in starts:
        stop = min(k + k_int + 1, exp.n)
        sim = simulate(model, exp.t[k:stop], exp.u[k:stop], params.value_dict(), {"q": q[k], "v": v[k]}, integ)
        err[k + 1:stop] = sim["q"][1:] - q[k + 1:stop]
    fr = free_run(model, exp, params, dict(outcome.result.experiments[0].x0), integ)
    fr_err = fr["q"] - q
    _emps_figure(exp.t, fr_err, err, k_int, RESULTS / "emps" / "figures" / "prediction_error.png")
    ok = np.isfinite(err)
    return {"table": rows, "shooting_interval_samples": int(k_int), "shooting_interval_s": float(k_int * exp.dt),
            "one_interval_mse": float(np.mean(err[ok] ** 2)), "one_interval_max_abs": float(np.max(np.abs(err[ok]))),
            "free_run_mse": float(np.mean(fr_err ** 2)), "free_run_max_abs": float(np.max(np.abs(fr_err)))}


EMPS_WIDTHS = (1e-3, 2e-3, 5e-3, 1e-2)  # m/s, smoothing widths of sign(q̇) in the width study


def emps_width_study(work: Path) -> list[dict]:
    """The EMPS fit of configs/emps.yaml repeated with other smoothing widths of the Coulomb sign()."""
    from dataclasses import replace

    cfg = load_config(ROOT / "configs" / "emps.yaml")
    rows = []
    for w in EMPS_WIDTHS:
        terms = {"friction": {**dict(cfg.model.terms["friction"]), "width": w}}
        # six starts per width: narrow smoothing makes the cost surface rugged (distinct local optima)
        c = replace(cfg, model=replace(cfg.model, terms=terms), report=replace(cfg.report, plots=False),
                    estimation=replace(cfg.estimation, multistart=6))
        folder = work / f"emps_width_{w:g}"
        if folder.exists():
            shutil.rmtree(folder)
        o = run_fit(c, out=folder)
        r = o.result
        rows.append({"width_m_s": w, "status": r.status, "iterations": r.iterations,
                     "wall_time_s": r.wall_time_build + r.wall_time_solve,
                     **{e.name: e.value for e in r.estimates},
                     "start_costs": [st.cost for st in r.starts],
                     "distinct_optima": len({round(st.cost, 1) for st in r.starts if st.success}),
                     "free_run_mse": o.evaluation["train"]["emps_training"]["metrics"]["q"]["mse"]})
    return rows


def emps_formulation_study(work: Path) -> list[dict]:
    """configs/emps.yaml with other shooting intervals, and with the initial velocity fixed from the data."""
    from dataclasses import replace

    cfg = load_config(ROOT / "configs" / "emps.yaml")
    variants = [("shooting_interval=5", {"shooting_interval": 5}), ("shooting_interval=100", {"shooting_interval": 100}),
                # v(0) = dq/dt of the measured position at t = 0 (central difference): the record starts moving
                ("v(0) fixed at the measured 6.85 mm/s", {"initial_states": {"default": "estimate", "q": "data",
                                                                               "v": 0.00685}})]
    rows = []
    for label, change in variants:
        c = replace(cfg, estimation=replace(cfg.estimation, **change), report=replace(cfg.report, plots=False))
        folder = work / f"emps_{label.split('=')[0].split()[0]}_{len(rows)}"
        if folder.exists():
            shutil.rmtree(folder)
        o = run_fit(c, out=folder)
        r = o.result
        rows.append({"variant": label, "status": r.status, "iterations": r.iterations,
                     **{e.name: e.value for e in r.estimates}, "v0": r.experiments[0].x0["v"],
                     "free_run_mse": o.evaluation["train"]["emps_training"]["metrics"]["q"]["mse"]})
    return rows


def _emps_figure(t, fr_err, int_err, k_int, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, 1e3 * fr_err, lw=0.8, label="free run from the fitted initial state")
    ax.plot(t, 1e3 * int_err, lw=0.8, label=f"restarted every {k_int} samples from the data")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [mm]")
    ax.set_title("EMPS: free-run vs one-interval prediction error")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=90)


def aero_extras(fit: dict, probe: dict) -> dict:
    """Rotor time constant, speed and thrust at the operating point; the thrust-map probe's verdict."""
    p = {k: v["value"] for k, v in fit["parameters"].items()}
    params = fit["outcome"].result.parameters
    u = 16.51376147  # V, the recorded step (Log_Input_Voltage)
    omega = p["K_w"] * u
    s = omega / 400.0  # thrust omega_ref of configs/models/aero_pitch.py
    thrust = params["thrust_p1_r"].value * s + params["thrust_p2_r"].value * s ** 2
    torque = params["l_r"].value * thrust
    pp = {k: v["value"] for k, v in probe["parameters"].items()}
    corr = probe["outcome"].result.correlation
    names = list(probe["outcome"].result.covariance_names)
    rho = float(np.asarray(corr)[names.index("thrust_p1_r"), names.index("thrust_p2_r")])
    thrust_probe = pp["thrust_p1_r"] * (pp["K_w"] * u / 400.0) + pp["thrust_p2_r"] * (pp["K_w"] * u / 400.0) ** 2
    return {"T_r_s": p["T_r"], "T_r_stderr_s": fit["parameters"]["T_r"]["stderr"],
            "omega_ss_rad_s": omega, "omega_ss_rpm": omega * 60 / (2 * math.pi),
            "tach_ss_counts_s": omega * params["K_tach"].value,
            "thrust_N": thrust, "thrust_torque_Nm": torque,
            "thrust_map": f"F = {params['thrust_p2_r'].value:.4g} N·(ω/400 rad/s)²",
            "probe_thrust_N": thrust_probe, "probe_correlation_p1_p2": rho,
            "probe_coefficients": {"thrust_p1_r": pp["thrust_p1_r"], "thrust_p2_r": pp["thrust_p2_r"]}}


def gyro_extras(fits: dict, previous: dict) -> dict:
    """Scale factor of the rotating axis per run (``previous`` keeps runs not refitted now), their spread, a figure."""
    per = dict(previous)
    for name, (ds, axis) in GYRO_RUNS.items():
        if name not in fits:
            continue
        p = fits[name]["parameters"]
        per[ds] = {"axis": axis, "sf": p[f"sf_{axis}"]["value"], "sf_stderr": p[f"sf_{axis}"]["stderr"],
                   "tau_s": p[f"tau_{axis}"]["value"],
                   "gamma": {k: v["value"] for k, v in p.items() if k.startswith("gamma_")},
                   "bias": {k: v["value"] for k, v in p.items() if k.startswith("bias_")}}
    sf = np.array([r["sf"] for r in per.values()])
    out = {"runs": per}
    if sf.size >= 2:
        out.update(sf_mean=float(np.mean(sf)), sf_std=float(np.std(sf, ddof=1)), sf_min=float(sf.min()),
                   sf_max=float(sf.max()))
    if "mpu6050" in fits:
        _gyro_figure(fits["mpu6050"]["outcome"], RESULTS / "mpu6050" / "figures" / "zoom.png")
    return out


def _gyro_figure(outcome, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 5.0), layout="constrained")
    axes = fig.subplots(2, 1, squeeze=False)[:, 0]
    for ax, split in zip(axes, ("train", "validation")):
        name, rec = next(iter(outcome.evaluation[split].items()))
        j = list(rec["outputs"]).index("rate_meas_z")
        t = rec["t"]
        sel = (t >= t[0] + 100.0) & (t <= t[0] + 102.0)
        ax.plot(t[sel], rec["y"][sel, j], ".-", ms=3, lw=0.8, color="0.3", label="gyro z (measured)")
        ax.plot(t[sel], rec["y_sim"][sel, j], lw=1.2, color="C1", label="gyro.output from −dθ_enc/dt")
        ax.set_ylabel("rate [rad/s]")
        ax.set_title(f"{split}: {name}, 2 s", fontsize="small")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.savefig(path, dpi=90)


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items() if k != "outcome"}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=str(ROOT / "runs" / "real_fits"), help="folder for the full run folders")
    ap.add_argument("--only", nargs="*", choices=list(FITS), help="run only these fits")
    args = ap.parse_args(argv)
    status = dataset_status()
    names = args.only or list(FITS)
    needed = {d for n in names for d in DATASETS[_family(n)]}
    missing = sorted(d for d in needed if status.get(d) != "present")
    if missing:
        print(f"datasets not available: {', '.join(missing)} (set TRMS_ID_DATA)", file=sys.stderr)
        return 2
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    summary_path = RESULTS / "real_fits_summary.json"
    summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.is_file() else {}
    fits = {}
    for name in names:
        print(f"fitting {name} ...", flush=True)
        fits[name] = fit_one(name, work)
        f = fits[name]
        print(f"  {f['status']} after {f['iterations']} iterations, {f['wall_time_s']:.1f} s", flush=True)
        summary.setdefault("fits", {})[name] = _json_safe(f)
    if all((work / n / "result.json").is_file() for n in ("heli2dof", "heli2dof_viscous", "heli2dof_nocentrifugal")) \
            and any(n.startswith("heli2dof") for n in names):
        summary["heli2dof_compare"] = _json_safe(heli_compare(work))
    if "emps" in fits:
        summary["emps"] = _json_safe(emps_extras(fits["emps"]))
        summary["emps"]["width_study"] = _json_safe(emps_width_study(work))
        summary["emps"]["formulation_study"] = _json_safe(emps_formulation_study(work))
        summary["emps"]["fitted_v0"] = fits["emps"]["outcome"].result.experiments[0].x0["v"]
    if "emps_segments" in fits:
        summary["emps_segments"] = {name: {"identified": fits["emps_segments"]["parameters"][name]["value"],
                                           "stderr": fits["emps_segments"]["parameters"][name]["stderr"],
                                           "published": ref,
                                           "relative_difference": (fits["emps_segments"]["parameters"][name]["value"]
                                                                   - ref) / abs(ref)}
                                    for name, ref in EMPS_PUBLISHED.items()}
    if "aero_pitch" in fits and "aero_pitch_thrustmap" in fits:
        summary["aero_pitch"] = _json_safe(aero_extras(fits["aero_pitch"], fits["aero_pitch_thrustmap"]))
    if any(n in fits for n in GYRO_RUNS):
        summary["mpu6050"] = _json_safe(gyro_extras(fits, summary.get("mpu6050", {}).get("runs", {})))
    summary_path.write_text(json.dumps(summary, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"summary: {summary_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
