"""Rahideh Table 4 reproduction: fit four models to the synthetic-rig data and compare them with ``trms-id compare``.

Usage::

    python experiments/table4.py --overwrite           # ≈ 1.5 min for the four fits, ≈ 4 min more for the ablation
    python experiments/table4.py --no-ablation --out /tmp/t4

Steps

1. Fit ``configs/table4_{lagrange,newton,chalupa,tf}.yaml`` (data: ``datasets/table4/``, made by
   ``datasets/make_table4.py``; train on Table 3 modes 1–3, validate on mode 4, test on mode 5) into
   ``<out>/runs/<model>``.
2. ``trms-id compare`` the four runs on their held-out data (modes 4 and 5) → ``<out>/comparison/`` in the
   format of Rahideh Table 4 (one column per model, one row per output), as Markdown, CSV and LaTeX.
3. Ablation (unless ``--no-ablation``): the Newtonian model with the Lagrangian model's linear couplings, and
   the Lagrangian model with the rig's friction law, cable law and both, fitted alike; their configs are
   written to ``<out>/ablation/configs/``, the comparison of the whole ladder to ``<out>/ablation/comparison/``.
4. ``<out>/summary.json`` / ``summary.md`` (solver status, iterations, wall time, MSE per split) and one
   overlay figure of every model's free run on the test mode, ``<out>/test_mode_5.png``.

Run folders keep ``config.resolved.yaml`` (data paths rewritten relative to the folder, so ``trms-id compare``
works on a fresh checkout), ``status.json``, ``result.json``, ``parameters.csv``, ``report.md`` and, for the four
Table 4 models, one figure (the test mode); the other per-experiment figures are deleted and the ablation runs
make none, to keep the committed outputs small. Wall times are of a 2-core machine shared with other jobs.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

sys.path.insert(0, str(ROOT / "datasets"))

import make_table4  # noqa: E402  (the rig truth, declared once)
from trms_id.config import load_config  # noqa: E402
from trms_id.data import read_dataset  # noqa: E402
from trms_id.errors import TrmsIdError  # noqa: E402
from trms_id.pipeline import run_fit  # noqa: E402
from trms_id.reporting.fit_report import split_mse  # noqa: E402
from trms_id.reporting.plots import data_label  # noqa: E402

DEFAULT_OUT = ROOT / "experiments" / "results" / "table4"
SPLITS = ("train", "validation", "test")
KEEP_FIGURE = "test_table4_mode_5.png"
OUTPUT_LABELS = {"alpha_h": "yaw", "alpha_v": "pitch"}

# (column label, run folder name, config) — Rahideh Table 4's two columns first, in its order.
MODELS = (
    ("Lagrange", "lagrange", ROOT / "configs" / "table4_lagrange.yaml"),
    ("Newton", "newton", ROOT / "configs" / "table4_newton.yaml"),
    ("Chalupa", "chalupa", ROOT / "configs" / "table4_chalupa.yaml"),
    ("TF", "tf", ROOT / "configs" / "table4_tf.yaml"),
)

_STRIBECK = {"friction_pitch": {"kind": "stribeck"}, "friction_yaw": {"kind": "stribeck"}}
_CUBIC = {"cable": {"kind": "polynomial", "degree": 3}}


def _rig_start() -> dict:
    """Parameter overrides that start a rig-structure fit at the declared rig truth (datasets/make_table4.py)."""
    params = {k: {"value": v} for k, v in make_table4.RIG["parameters"].items() if not k.startswith("iface_")}
    params["h"] = {"value": make_table4.RIG["options"]["h"], "vary": True}
    params["m_h"] = {"value": make_table4.RIG["options"]["m_h"], "vary": False}
    return params


# Each ablation: label, run name, base config, model.terms to add, parameters to remove / override, what it
# tests. Unless overridden, starting values are the model defaults, exactly as in the main configs.
ABLATIONS = (
    {"label": "Newton + linear couplings", "name": "newton_linear_couplings", "base": "newton",
     "terms": {"coupling_tail_pitch": "linear", "coupling_main_yaw": "linear"},
     "rename": {"k_t": "k_t_lin", "k_m": "k_m_lin"},  # the linear gains' own names (their unit is N·m·s/rad)
     "what": "the seed's Newtonian model with the Lagrangian model's rotor couplings k_t·ω_t, k_m·ω_m·cos α_v"},
    {"label": "Lagrange + Stribeck", "name": "lagrange_stribeck", "base": "lagrange", "terms": dict(_STRIBECK),
     "what": "the Lagrangian model with the rig's friction law"},
    {"label": "Lagrange + cubic cable", "name": "lagrange_cubic_cable", "base": "lagrange", "terms": dict(_CUBIC),
     "drop": ("k_cable",), "what": "the Lagrangian model with the rig's cable law"},
    {"label": "rig structure, truth start", "name": "rig_structure_truth_start", "base": "lagrange",
     "terms": {**_STRIBECK, **_CUBIC}, "drop": ("k_cable",), "start": "rig",
     "what": "the rig's structure started at the rig truth: a consistency check (MSE at the noise floor σ²)"},
)
# Optional (--rig-from-defaults, ≈ 8 min here): the rig's structure started from the model defaults.
RIG_FROM_DEFAULTS = {"label": "rig structure, default start", "name": "rig_structure_default_start",
                     "base": "lagrange", "terms": {**_STRIBECK, **_CUBIC}, "drop": ("k_cable",),
                     "what": "the rig's structure started from the model defaults, like every other fit"}
# The ladder shown in the ablation comparison, from the seed's Newtonian model to the rig's structure.
LADDER = ("Newton", "Newton + linear couplings", "Lagrange", "Lagrange + Stribeck", "Lagrange + cubic cable",
          "rig structure, truth start")


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def relative_data_paths(cfg: dict, config_folder: Path, source_folder: Path) -> dict:
    """A config dict whose data file paths (relative to ``source_folder`` or absolute) are relative to ``config_folder``."""
    cfg = copy.deepcopy(cfg)
    for split in SPLITS:
        entries = cfg.get("data", {}).get(split) or []
        for i, entry in enumerate(entries):
            key = "file"
            if isinstance(entry, str):
                entry = {"file": entry}
            if key in entry:
                p = Path(entry[key])
                p = p if p.is_absolute() else (source_folder / p)
                entry[key] = os.path.relpath(p.resolve(), config_folder.resolve())
            entries[i] = entry if len(entry) > 1 else entry.get("file", entry)
    return cfg


def _portable_run_folder(folder: Path) -> None:
    """Relative data paths in config.resolved.yaml, and only the test-mode figure."""
    resolved = folder / "config.resolved.yaml"
    cfg = yaml.safe_load(resolved.read_text(encoding="utf-8"))
    cfg = relative_data_paths(cfg, folder, folder)
    resolved.write_text(yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True), encoding="utf-8")
    figures = folder / "figures"
    if figures.is_dir():
        for png in figures.glob("*.png"):
            if png.name != KEEP_FIGURE:
                png.unlink()
        if not any(figures.iterdir()):
            figures.rmdir()


def fit(label: str, config: Path, folder: Path, root: Path) -> tuple[dict, object]:
    """One fit into ``folder``; returns its summary record (paths relative to ``root``) and the FitOutcome.

    The folder is written even if the solver fails (iteration limit): that is recorded, not raised.
    """
    _log(f"[table4] fitting {label}: {config.relative_to(ROOT) if config.is_relative_to(ROOT) else config}")
    t0 = time.perf_counter()
    outcome = run_fit(config, out=folder)
    wall = time.perf_counter() - t0
    _portable_run_folder(outcome.folder)
    res = outcome.result
    record = {
        "label": label, "model": outcome.model.name, "folder": os.path.relpath(outcome.folder, root),
        "success": bool(outcome.success), "status": res.status, "iterations": int(res.iterations),
        "cost": float(res.cost), "wall_time_s": round(wall, 1),
        "n_free_parameters": len(res.estimates),
        "at_bound": [e.name for e in res.estimates if e.at_bound],
        "mse": {s: split_mse(outcome.evaluation, s) for s in SPLITS if outcome.evaluation.get(s)},
    }
    _log(f"[table4]   {label}: {res.status} after {res.iterations} iterations, {wall:.0f} s; held-out MSE "
         + ", ".join(f"{OUTPUT_LABELS.get(o, o)} {v:.3g}" for o, v in record["mse"].get("validation", {}).items()))
    return record, outcome


def compare(runs: list[Path], labels: list[str], out: Path) -> Path:
    """``trms-id compare`` (the command line, as a user runs it) of ``runs`` into ``out``."""
    cmd = [sys.executable, "-m", "trms_id.cli", "compare", *map(str, runs), "--out", str(out), "--labels", *labels]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    if done.returncode != 0:
        raise RuntimeError(f"trms-id compare failed ({done.returncode}): {done.stderr.strip()}")
    figures = out / "figures"
    if figures.is_dir() and not any(figures.iterdir()):
        figures.rmdir()  # the run-folder helper makes one; a comparison has no figures
    return out


def overlay_figure(outcomes: dict, path: Path, split: str = "test", data: str = "data") -> None:
    """Recorded output and every model's free run on one held-out experiment (top: yaw, bottom: pitch).

    ``data`` names the recorded curve by the dataset's provenance (``trms_id.reporting.plots.data_label``).
    """
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    first = next(iter(outcomes.values())).evaluation[split]
    name = next(iter(first))
    rec0 = first[name]
    for ax, out_name in zip(axes, ("alpha_h", "alpha_v")):
        j = rec0["outputs"].index(out_name)
        ax.plot(rec0["t"], rec0["y"][:, j], color="0.2", lw=1.4, label=f"rig ({data})")
        for k, (label, oc) in enumerate(outcomes.items()):
            rec = oc.evaluation[split][name]
            ax.plot(rec["t"], rec["y_sim"][:, rec["outputs"].index(out_name)], lw=1.0, color=f"C{k}", label=label)
        ax.set_ylabel(f"{OUTPUT_LABELS[out_name]} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize="small", ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Free runs on the {split} experiment {name} (fitted on modes 1–3)")
    fig.savefig(path, dpi=90)


def _ablation_configs(out: Path, ablations) -> list[tuple[str, str, Path]]:
    """Write the ablation configs (derived from the main configs) and return (label, name, path)."""
    folder = out / "ablation" / "configs"
    folder.mkdir(parents=True, exist_ok=True)
    base = {name: yaml.safe_load(cfg.read_text(encoding="utf-8")) for _, name, cfg in MODELS}
    written = []
    for ab in ablations:
        cfg = copy.deepcopy(base[ab["base"]])
        cfg["name"] = f"table4_{ab['name']}"
        cfg["description"] = f"Table 4 ablation: {ab['what']}"
        cfg["model"].setdefault("terms", {}).update(copy.deepcopy(ab["terms"]))
        for p in ab.get("drop", ()):
            cfg["parameters"].pop(p, None)
        for old, new in ab.get("rename", {}).items():
            cfg["parameters"][new] = cfg["parameters"].pop(old)
        start = _rig_start() if ab.get("start") == "rig" else {}
        for p, override in start.items():
            cfg["parameters"][p] = {**(cfg["parameters"].get(p) or {}), **override}
        # no figures: the ablation runs are read through their tables (keeps the committed outputs small)
        cfg["report"] = {"title": f"Table 4 ablation — {ab['label']}", "plots": False}
        cfg = relative_data_paths(cfg, folder, ROOT / "configs")
        path = folder / f"table4_{ab['name']}.yaml"
        changes = f"model.terms {json.dumps(ab['terms'])}"
        if ab.get("drop"):
            changes += f"; removed parameters {list(ab['drop'])}"
        if ab.get("rename"):
            changes += "; parameters renamed " + ", ".join(f"{a} -> {b}" for a, b in ab["rename"].items())
        if start:
            changes += "; parameters started at the rig truth of datasets/make_table4.py"
        header = (f"# Generated by experiments/table4.py from configs/table4_{ab['base']}.yaml: {ab['what']}.\n"
                  f"# Changes: {changes}. Everything else (free parameters, data split, estimator) as the base.\n")
        path.write_text(header + yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True), encoding="utf-8")
        written.append((ab["label"], ab["name"], path))
    return written


def summary_markdown(records: list[dict], title: str) -> str:
    rows = []
    for r in records:
        mse = r["mse"]
        cells = [f"{mse.get(s, {}).get(o, float('nan')):.3g}" for s in SPLITS for o in ("alpha_h", "alpha_v")]
        rows.append(f"| {r['label']} | `{r['model']}` | {r['status']} | {r['iterations']} | {r['wall_time_s']:.0f} | "
                    f"{r['n_free_parameters']} | {r['cost']:.4g} | " + " | ".join(cells) + " |")
    head = ("| model | system | solver | iter. | wall (s) | free | cost | train yaw | train pitch | validation yaw | "
            "validation pitch | test yaw | test pitch |\n|" + "---|" * 13)
    return f"## {title}\n\nFree-run MSE (rad²) per split; cost = ½·Σ(residual/σ)² at the optimum.\n\n{head}\n" \
           + "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Rahideh Table 4 reproduction on the synthetic rig.")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="results folder (default: %(default)s)")
    ap.add_argument("--overwrite", action="store_true", help="delete an existing results folder first")
    ap.add_argument("--no-ablation", action="store_true", help="only the four Table 4 fits and their comparison")
    ap.add_argument("--rig-from-defaults", action="store_true",
                    help="also fit the rig's structure from the model defaults (slow: ≈ 8 min here)")
    args = ap.parse_args(argv)
    out: Path = args.out
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            print(f"error: {out} exists and is not empty (use --overwrite to replace it)", file=sys.stderr)
            return 2
        shutil.rmtree(out)
    out.mkdir(parents=True)
    t_start = time.perf_counter()
    try:
        records, outcomes, folders = [], {}, {}
        for label, name, config in MODELS:
            rec, oc = fit(label, config, out / "runs" / name, out)
            records.append(rec)
            outcomes[label] = oc
            folders[label] = oc.folder
        compare([folders[m[0]] for m in MODELS], [m[0] for m in MODELS], out / "comparison")
        test_source = load_config(MODELS[0][2]).data.test[0]
        overlay_figure(outcomes, out / "test_mode_5.png", data=data_label(read_dataset(test_source.path).meta))
        summary = {"table4": records}
        md = ["# Table 4 reproduction: fit summary", "",
              "Generated by `experiments/table4.py`; the comparison tables are in `comparison/` (Table 4) and "
              "`ablation/comparison/`.", "", summary_markdown(records, "Table 4 models")]
        if not args.no_ablation:
            ab_records = []
            ablations = ABLATIONS + ((RIG_FROM_DEFAULTS,) if args.rig_from_defaults else ())
            ladder = list(LADDER) + ([RIG_FROM_DEFAULTS["label"]] if args.rig_from_defaults else [])
            for label, name, config in _ablation_configs(out, ablations):
                rec, oc = fit(label, config, out / "ablation" / "runs" / name, out)
                ab_records.append(rec)
                folders[label] = oc.folder
            compare([folders[label] for label in ladder], ladder, out / "ablation" / "comparison")
            summary["ablation"] = ab_records
            md.append(summary_markdown(ab_records, "Ablation"))
        summary["wall_time_s"] = round(time.perf_counter() - t_start, 1)
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        md.append(f"Total wall time {summary['wall_time_s']:.0f} s.")
        (out / "summary.md").write_text("\n".join(md) + "\n", encoding="utf-8")
    except TrmsIdError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    table = (out / "comparison" / "comparison.md").read_text(encoding="utf-8")
    print(table)
    print(f"results in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
