# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The measured two-rotor helicopter: competing structures, held-out comparison, discovery
#
# Open-loop records of a Quanser-type 2-DOF helicopter (`heli2dof_*` datasets of `datasets/manifest.yaml`,
# loaded through `trms_id.data.measured`; angles in rad, see `experiments/measured_data_units.md`). The user model
# `configs/models/heli2dof.py` is fitted in three structures that differ in one physical assumption each:
#
# | config | structure |
# |---|---|
# | `configs/heli2dof.yaml` | Coulomb + viscous friction, centrifugal lift and yaw Coriolis torque, stop, lags |
# | `configs/heli2dof_viscous.yaml` | the same with purely viscous friction on both axes |
# | `configs/heli2dof_nocentrifugal.yaml` | the same without the centrifugal and Coriolis torques |
#
# All three train on the May17 and May19_1 runs (pitch-motor and yaw-motor) and are compared on the held-out
# May19_2 runs. Then the discovery loop runs on the pitch-motor records (`configs/discover_heli2dof_pitch.yaml`).
#
# The recordings are not part of the repository: without the data directory (`$TRMS_ID_DATA`, default
# `../shared/data`) the notebook says so and skips every step. **Quick mode** (`TRMS_ID_QUICK=1`): the first
# seconds of each record and a few iterations — a check that every step runs, not a result.

# %%
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # headless when run as a script (CI); inline figures in Jupyter
import matplotlib.pyplot as plt
import numpy as np
import yaml

import trms_id
from trms_id.analysis.discovery import DiscoveryOptions, ModelSpec, discover
from trms_id.config import load_config, parse_config
from trms_id.data.measured import data_dir, dataset_status
from trms_id.models.registry import load_system_file
from trms_id.pipeline import (apply_parameter_config, compare_runs, estimation_options, load_data,
                              model_from_config, run_fit)
from trms_id.reporting.fit_report import split_mse
from trms_id.reporting.tables import MseTable, markdown_table

QUICK = os.environ.get("TRMS_ID_QUICK", "").strip() not in ("", "0")
ROOT = Path(trms_id.__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
WORK = Path(tempfile.mkdtemp(prefix="trms_nb_heli_"))
FIGURES = WORK / "figures" if QUICK else ROOT / "experiments" / "notebooks" / "figures"
FIGURES.mkdir(parents=True, exist_ok=True)
QUICK_END = 5.0  # s: end of every record window in quick mode
QUICK_MAX_ITER = 3
OUTPUT_LABELS = {"alpha_h": "yaw", "alpha_v": "pitch"}

STRUCTURES = {"Coulomb + centrifugal": "heli2dof", "viscous only": "heli2dof_viscous",
              "no centrifugal": "heli2dof_nocentrifugal"}
DISCOVERY_CONFIG = "discover_heli2dof_pitch"
status = {k: v for k, v in dataset_status().items() if k.startswith(("heli2dof_pitch_", "heli2dof_yaw_"))}
configs_present = all((CONFIGS / f"{n}.yaml").is_file() for n in list(STRUCTURES.values()) + [DISCOVERY_CONFIG])
HAVE_DATA = bool(status) and all(v == "present" for v in status.values()) and configs_present
if not HAVE_DATA:
    why = ("configs missing" if not configs_present else
           f"recordings not found in {data_dir()} ({', '.join(f'{k}: {v}' for k, v in status.items())})")
    print(f"measured helicopter data unavailable — {why}; skipping this notebook "
          "(set TRMS_ID_DATA to the data directory)")
else:
    print(f"quick mode: {QUICK}; data in {data_dir()}; run folders in {WORK}")

# %% [markdown]
# ## Configs (quick mode: shortened copies)


# %%
def quick_config(path: Path):
    """The config at ``path``; in quick mode every record ends at ``QUICK_END`` and IPOPT stops early."""
    if not QUICK:
        return load_config(path)
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    for split in ("train", "validation", "test"):
        for entry in raw["data"].get(split) or []:
            entry["window"] = [entry.get("window", [None])[0], QUICK_END]
    raw["estimation"]["max_iter"] = QUICK_MAX_ITER
    raw["report"] = {"plots": False}
    return parse_config(raw, path)


if HAVE_DATA:
    configs = {label: quick_config(CONFIGS / f"{name}.yaml") for label, name in STRUCTURES.items()}
    for label, cfg in configs.items():
        print(f"{label:22s} {cfg.name}: train {[s.label for s in cfg.data.train]}, "
              f"validation {[s.label for s in cfg.data.validation]}")

# %% [markdown]
# ## Fit the competing structures

# %%
if HAVE_DATA:
    outcomes = {}
    for label, cfg in configs.items():
        outcomes[label] = run_fit(cfg, out=WORK / "runs" / cfg.name)
        res = outcomes[label].result
        print(f"{label:22s} {res.status} after {res.iterations} iterations, cost {res.cost:.4g}")
        for sentence in res.identifiability.sentences():
            print("    identifiability:", sentence)

# %% [markdown]
# ## Held-out comparison
#
# `compare_runs` reloads each run folder and simulates it on its held-out records (the May19_2 runs); the
# table is in the style of Rahideh Table 4. Per-split errors follow, then the free runs on the held-out
# records.

# %%
if HAVE_DATA:
    held_out, details = compare_runs([oc.folder for oc in outcomes.values()], labels=list(outcomes))
    print(MseTable.from_mapping(held_out, labels=OUTPUT_LABELS).to_markdown())
    rows = []
    for label, oc in outcomes.items():
        for split in ("train", "validation"):
            mse = split_mse(oc.evaluation, split)
            rows.append([label, split, mse.get("alpha_v", float("nan")), mse.get("alpha_h", float("nan"))])
    print(markdown_table(["structure", "split", "MSE pitch (rad²)", "MSE yaw (rad²)"], rows))
    print("per held-out record:")
    rows = [[label, exp, m["alpha_v"]["mse"], m["alpha_h"]["mse"]]
            for label, per in details.items() for exp, m in per.items()]
    print(markdown_table(["structure", "record", "MSE pitch", "MSE yaw"], rows))

    val = {label: oc.evaluation["validation"] for label, oc in outcomes.items()}
    names = list(next(iter(val.values())))
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 2.8 * len(names)), squeeze=False, layout="constrained")
    for i, name in enumerate(names):
        rec0 = next(iter(val.values()))[name]
        for j, out in enumerate(("alpha_v", "alpha_h")):
            k = rec0["outputs"].index(out)
            ax = axes[i, j]
            ax.plot(rec0["t"], rec0["y"][:, k], color="0.15", lw=1.5, label="measured")
            for c, (label, ev) in enumerate(val.items()):
                ax.plot(ev[name]["t"], ev[name]["y_sim"][:, k], lw=0.9, color=f"C{c}", label=label)
            ax.set_title(f"{name} — {OUTPUT_LABELS[out]} (held out)", fontsize="small")
            ax.set_ylabel(f"{OUTPUT_LABELS[out]} [rad]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize="x-small")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.savefig(FIGURES / "heli_held_out.png", dpi=80)

# %% [markdown]
# ## Parameters of the reference structure

# %%
if HAVE_DATA:
    ref = outcomes["Coulomb + centrifugal"].result
    rows = []
    for e in ref.estimates:
        lo, hi = e.interval95 if e.interval95 is not None else (float("nan"), float("nan"))
        rows.append([e.name, e.value, e.stderr if e.stderr is not None else float("nan"), lo, hi, e.unit,
                     "yes" if e.at_bound else ""])
    print(markdown_table(["parameter", "value", "σ", "95 % low", "95 % high", "unit", "at bound"], rows))

# %% [markdown]
# ## Discovery on the pitch-motor runs
#
# Train on one pitch-motor run, select on the second, report on the third (`discover_heli2dof_pitch.yaml`).
# On measured data there is no declared truth: the verdict says whether any library effect passes the
# acceptance rules, and the before/after errors say by how much.

# %%
if HAVE_DATA:
    dcfg = quick_config(CONFIGS / f"{DISCOVERY_CONFIG}.yaml")
    dmodel = model_from_config(dcfg.model)
    dparams = apply_parameter_config(dmodel.parameters, dcfg.parameters, dmodel.name)
    dloaded = load_data(dcfg, dmodel)
    system = load_system_file(dcfg.model.file) if dcfg.model.file is not None else dcfg.model.name
    spec = ModelSpec(system, dict(dcfg.model.terms or {}), tuple(dict(a) for a in (dcfg.model.add or ())),
                     dict(dcfg.model.options or {}))
    dopts = DiscoveryOptions(max_additions=1, top_k=1) if QUICK else DiscoveryOptions()
    disc = discover(spec, dparams, dloaded.experiments, estimation_options(dcfg), dopts)
    print(f"verdict: {disc.verdict}; found: {', '.join(disc.found) or 'nothing'}"
          + (f"; ambiguous between {', '.join(disc.ambiguous)} ({disc.separating})" if disc.ambiguous else "")
          + ("; residuals not white but no library effect passes" if disc.unexplained else ""))
    rows = []
    for split in ("train", "validation", "test"):
        b, a = disc.before.mse(split), disc.after.mse(split)
        if b:
            rows.append([split, b.get("alpha_v", float("nan")), a.get("alpha_v", float("nan")),
                         b.get("alpha_h", float("nan")), a.get("alpha_h", float("nan"))])
    print(markdown_table(["split", "pitch before", "pitch after", "yaw before", "yaw after"], rows))
    for it in disc.iterations:
        if it.candidates:
            print(f"iteration {it.index}: top candidates",
                  ", ".join(f"{c.effect.name} (R² {c.partial_r2:.3f})" for c in it.candidates[:5]))
        for r in it.refits:
            print(f"  refit {r.candidate.effect.name}: {'accepted' if r.accepted else 'rejected'}; "
                  f"validation drop {100 * r.val_drop:.1f} %; " + ("; ".join(r.reasons) or "all rules passed"))
        for acc in disc.accepted:
            for est in acc.effect_estimates():
                print(f"  {acc.candidate.effect.name}: {est['name']} = {est['value']:.4g} {est['unit']}")

    name, rec_b = next(iter(disc.before.records["test"].items()))
    rec_a = disc.after.records["test"][name]
    fig, ax = plt.subplots(figsize=(9, 3.2), layout="constrained")
    k = rec_b["outputs"].index("alpha_v")
    ax.plot(rec_b["t"], rec_b["y"][:, k], color="0.15", lw=1.4, label=f"{name} (test)")
    ax.plot(rec_b["t"], rec_b["y_sim"][:, k], color="C0", lw=0.9, label="nominal")
    ax.plot(rec_a["t"], rec_a["y_sim"][:, k], color="C2", lw=0.9, ls="--", label="after discovery")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("pitch [rad]")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.savefig(FIGURES / "heli_discovery.png", dpi=80)

# %% [markdown]
# Reading the result: on measured data a structure that wins on its training runs but not on the held-out
# May19_2 runs has learned the runs, not the helicopter; the held-out table above is the one to trust. The
# discovery verdict on measured data is an hypothesis for the next experiment (the effect library names,
# for every confusable pair, the experiment that would separate them), not a proof.
