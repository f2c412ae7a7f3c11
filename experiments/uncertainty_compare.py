"""Gauss–Newton, HAC and block-bootstrap intervals on the measured EMPS and helicopter records.

Usage::

    python experiments/uncertainty_compare.py [--resamples 20] [--only emps|heli ...]

Question: do the intervals cover the spread of the estimates across training sets? For each system the
same config is fitted on three training sets, and every fit reports the Gauss–Newton standard error
(``σ̂²(JᵀJ)⁻¹``, white residuals), the HAC one (Newey–West, Andrews bandwidth, VAR(1) prewhitening) and the
block-bootstrap one (circular blocks of free-run residuals, ``--resamples`` refits):

* **EMPS** (``configs/emps.yaml``): the training record cut into thirds (0–8.28, 8.28–16.56, 16.56–24.84 s),
  and the whole record beside the published values (Janot, Gautier & Brunot 2019: M 95.1 kg,
  Fv 203.5 N·s/m, Fc 20.4 N, offset −3.16 N);
* **helicopter** (``configs/discover_heli2dof_pitch.yaml``, single shooting): each of the three pitch-motor
  runs (May17, May19_1, May19_2) as the training set.

Per parameter: the three estimates, their sample standard deviation (the across-set spread), the median
standard error of each method and the ratio spread / median stderr (≈ 1 when intervals are honest; with
three sets the spread itself is uncertain by a factor of about 2), and how many of the three pairs of sets
agree within their combined 95 % intervals (|θ_i − θ_j| ≤ 1.96·√(se_i² + se_j²)). Writes
``experiments/results/uncertainty_compare.json`` and ``.md``. Needs the data directory
(``$TRMS_ID_DATA`` or ``../shared/data``); ≈ 1 h on 2 shared cores with the default resamples.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trms_id.config import load_config  # noqa: E402
from trms_id.estimation import EstimationProblem  # noqa: E402
from trms_id.pipeline import (apply_parameter_config, estimation_options, load_data,  # noqa: E402
                              model_from_config, per_experiment_names)

OUT = ROOT / "experiments" / "results" / "uncertainty_compare"
PUBLISHED_EMPS = {"M": 95.1, "Fv": 203.5, "Fc": 20.4, "offset": -3.16}  # Janot, Gautier & Brunot (2019)


def _sets(system: str):
    """(config, [(label, config with that training set)]) of a system."""
    if system == "emps":
        cfg = load_config(ROOT / "configs" / "emps.yaml")
        (src,) = cfg.data.train
        edges = (0.0, 8.28, 16.56, 24.84)
        sets = [(f"{a:g}-{b:g} s", dataclasses.replace(src, window=(a, b), name=f"emps_{k}"))
                for k, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]
        whole = ("whole record", src)
    else:
        cfg = load_config(ROOT / "configs" / "discover_heli2dof_pitch.yaml")
        srcs = cfg.data.train + cfg.data.validation + cfg.data.test
        sets = [(s.measured.replace("heli2dof_pitch_", ""), s) for s in srcs]
        whole = None
        cfg = dataclasses.replace(cfg, estimation=dataclasses.replace(cfg.estimation, method="single_shooting"))
    return cfg, sets, whole


def _fit(cfg, src, uncertainty: dict):
    cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, train=(src,), validation=(), test=()),
                              estimation=dataclasses.replace(cfg.estimation, uncertainty=uncertainty))
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    loaded = load_data(cfg, model)
    t0 = time.perf_counter()
    res = EstimationProblem(model, loaded.experiments["train"], params, estimation_options(cfg),
                            per_experiment_names(params, cfg.parameters)).solve()
    return res, time.perf_counter() - t0


def _record(res, wall) -> dict:
    return {"success": bool(res.success), "fit_status": res.fit_status, "solver_status": res.status,
            "wall_time_s": wall, "method": res.uncertainty_method, "details": dict(res.uncertainty_details),
            "whiteness_p": {ex.name: dict(ex.whiteness_p) for ex in res.experiments},
            "estimates": {e.name: {"value": e.value, "stderr": e.stderr, "stderr_gauss_newton": e.stderr_gauss_newton,
                                   "unit": e.unit} for e in res.estimates}}


def run_system(system: str, resamples: int) -> dict:
    cfg, sets, whole = _sets(system)
    out: dict = {"config": str(cfg.path.relative_to(ROOT)), "sets": {}, "whole": None}
    jobs = list(sets) + ([whole] if whole else [])
    for label, src in jobs:
        hac, t_hac = _fit(cfg, src, {"method": "hac"})
        boot, t_boot = _fit(cfg, src, {"method": "block_bootstrap", "resamples": resamples, "seed": 0})
        rec = {"hac": _record(hac, t_hac), "block_bootstrap": _record(boot, t_boot)}
        print(f"{system} {label}: {hac.status} ({t_hac:.0f} s), bootstrap {boot.uncertainty_details.get('converged')}"
              f"/{resamples} ({t_boot:.0f} s)", flush=True)
        if whole is not None and label == whole[0]:
            out["whole"] = rec
        else:
            out["sets"][label] = rec
    out["summary"] = _summary(out["sets"])
    return out


def _summary(sets: dict) -> dict:
    names = list(next(iter(sets.values()))["hac"]["estimates"])
    rows = {}
    for n in names:
        vals = [s["hac"]["estimates"][n]["value"] for s in sets.values()]
        se = {"gauss_newton": [s["hac"]["estimates"][n]["stderr_gauss_newton"] for s in sets.values()],
              "hac": [s["hac"]["estimates"][n]["stderr"] for s in sets.values()],
              "block_bootstrap": [s["block_bootstrap"]["estimates"][n]["stderr"] for s in sets.values()]}
        spread = float(np.std(vals, ddof=1))
        row = {"values": vals, "spread_sd": spread}
        for m, ses in se.items():
            if any(x is None for x in ses):
                row[m] = None
                continue
            med = float(np.median(ses))
            agree = sum(abs(vals[i] - vals[j]) <= 1.96 * math.hypot(ses[i], ses[j])
                        for i in range(3) for j in range(i + 1, 3))
            row[m] = {"median_stderr": med, "spread_over_stderr": spread / med if med > 0 else None,
                      "pairs_agreeing": int(agree)}
        rows[n] = row
    return rows


def _markdown(doc: dict) -> str:
    lines = ["# Interval methods on measured data", "",
             f"Generated by `{doc['command']}`; see the script's docstring for what is fitted.", ""]
    for system, res in doc["systems"].items():
        lines += [f"## {system} ({res['config']})", "",
                  "| parameter | estimates on the three sets | spread (sd) | GN stderr | spread/GN | pairs agreeing GN "
                  "| HAC stderr | spread/HAC | pairs agreeing HAC | bootstrap stderr | spread/boot | pairs agreeing boot |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for n, r in res["summary"].items():
            cells = [n, ", ".join(f"{v:.4g}" for v in r["values"]), f"{r['spread_sd']:.3g}"]
            for m in ("gauss_newton", "hac", "block_bootstrap"):
                x = r[m]
                cells += (["–", "–", "–"] if x is None else
                          [f"{x['median_stderr']:.3g}", "–" if x["spread_over_stderr"] is None
                           else f"{x['spread_over_stderr']:.1f}", f"{x['pairs_agreeing']}/3"])
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        if res.get("whole"):
            w = res["whole"]
            lines += ["Whole record beside the published values (Janot, Gautier & Brunot 2019):", "",
                      "| parameter | estimate | published | GN 95 % interval | HAC 95 % interval | bootstrap 95 % interval |",
                      "|---|---|---|---|---|---|"]
            for n, e in w["hac"]["estimates"].items():
                b = w["block_bootstrap"]["estimates"][n]
                iv = lambda se: "–" if se is None else f"{e['value'] - 1.96 * se:.4g} … {e['value'] + 1.96 * se:.4g}"  # noqa: E731,E501
                lines.append(f"| {n} | {e['value']:.4g} | {PUBLISHED_EMPS.get(n, '–')} | {iv(e['stderr_gauss_newton'])} "
                             f"| {iv(e['stderr'])} | {iv(b['stderr'])} |")
            lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resamples", type=int, default=20)
    ap.add_argument("--only", nargs="*", choices=("emps", "heli"), default=None)
    args = ap.parse_args(argv)
    systems = args.only or ["emps", "heli"]
    doc = {"command": "python experiments/uncertainty_compare.py " + " ".join(argv or sys.argv[1:]),
           "resamples": args.resamples, "systems": {}}
    path = OUT.with_suffix(".json")
    if path.is_file():  # --only refreshes one system and keeps the other
        old = json.loads(path.read_text(encoding="utf-8"))
        doc["systems"] = {k: v for k, v in old.get("systems", {}).items() if k not in systems}
    for s in systems:
        doc["systems"][s] = run_system(s, args.resamples)
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    OUT.with_suffix(".md").write_text(_markdown(doc), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
