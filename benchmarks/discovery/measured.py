"""Discovery on the measured recordings (issue 13 item 8): the cases, their summaries and the drift comparison.

Each case is a ``configs/discover_*.yaml`` run exactly as ``trms-id discover CONFIG`` runs it
(:func:`trms_id.cli.discover.run_discover`), into ``experiments/results/discovery_measured/<case>/`` (the run
folder: ``discovery.json``, ``report.md``, figures, ``augmented.yaml``). :func:`case_summary` condenses a result
into what the write-up quotes and what the drift check compares: verdict, named effects, key parameters, free-run
MSE before/after per split and output, and the speed figure (discover wall time over the nominal fit's, peak
memory). ``summary.json`` next to the run folders holds every case's summary.

The CI case ``emps_plain_ci`` is the EMPS case on a reduced window (``configs/discover_emps_plain_ci.yaml``): quick
enough for ``tests/test_discovery_measured.py`` to rerun and compare with the committed summary.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "experiments" / "results" / "discovery_measured"
SUMMARY = RESULTS / "summary.json"
#: Tolerances of the drift check (relative): estimates of the same optimum agree far closer than this; a
#: different optimum, verdict or effect does not.
PARAM_RTOL = 0.02
MSE_RTOL = 0.05


@dataclass(frozen=True)
class MeasuredCase:
    """One measured-data discovery case.

    Parameters
    ----------
    name : str
        Folder name under ``experiments/results/discovery_measured/``.
    config : str
        Config path relative to the repository root.
    datasets : tuple of str
        Manifest datasets the case needs (the case is skipped, with a reason, when one is absent).
    key_parameters : tuple of str
        Nominal parameters whose before/after values the summary keeps and the drift check compares.
    """

    name: str
    config: str
    datasets: tuple[str, ...]
    key_parameters: tuple[str, ...] = ()


CASES = (
    MeasuredCase("heli2dof_viscous", "configs/discover_heli2dof_viscous.yaml",
                 ("heli2dof_pitch_may17", "heli2dof_pitch_may19_1", "heli2dof_pitch_may19_2", "heli2dof_yaw_may17",
                  "heli2dof_yaw_may19_1", "heli2dof_yaw_may19_2"), ("b_v", "b_h", "T_m", "T_t", "k_p_t", "G")),
    MeasuredCase("emps_plain", "configs/discover_emps_plain.yaml", ("emps_training",), ("M", "Fv", "offset")),
    MeasuredCase("aero_pitch_viscous", "configs/discover_aero_pitch_viscous.yaml", ("aero_pitch_step",),
                 ("T_r", "K_w", "G", "b_v")),
    # the full hand-built structure (Coulomb friction, reaction torque): issue 13 measured a decoy accepted here
    MeasuredCase("heli2dof_pitch", "configs/discover_heli2dof_pitch.yaml",
                 ("heli2dof_pitch_may17", "heli2dof_pitch_may19_1", "heli2dof_pitch_may19_2"),
                 ("fc_v", "b_v", "fc_h", "b_h", "G")),
)
CI_CASE = MeasuredCase("emps_plain_ci", "configs/discover_emps_plain_ci.yaml", ("emps_training",),
                       ("M", "Fv", "offset"))
ALL_CASES = CASES + (CI_CASE,)

#: cases of CASES whose committed result is pending, with why (stated in the write-up; the test requires the reason
#: there and a committed result for every other case). Run them with regenerate.py --only measured --cases NAME.
PENDING: dict[str, str] = {}


def case_by_name(name: str) -> MeasuredCase:
    for c in ALL_CASES:
        if c.name == name:
            return c
    raise KeyError(f"no measured discovery case {name!r} (cases: {', '.join(c.name for c in ALL_CASES)})")


def missing_data(case: MeasuredCase, data_dir: str | Path | None = None) -> list[str]:
    """Datasets of ``case`` not present (with their recorded sha256) in the data directory; empty: it can run."""
    from trms_id.data.measured import dataset_status

    status = dataset_status(data_dir)
    return [f"{n} ({status.get(n, 'not in the manifest')})" for n in case.datasets if status.get(n) != "present"]


def run_case(case: MeasuredCase, out: Path, *, options=None) -> dict:
    """Run discover on the case's config into the folder ``out`` (replaced); returns the case summary."""
    from trms_id.cli.discover import run_discover
    from trms_id.discovery import DiscoveryOptions

    out = Path(out)
    with tempfile.TemporaryDirectory(prefix=f"discover_{case.name}_") as tmp:
        t0 = time.perf_counter()
        folder, res = run_discover(ROOT / case.config, Path(tmp) / case.name,
                                   options=options or DiscoveryOptions())
        wall = time.perf_counter() - t0
        summary = case_summary(case, res, wall)
        (Path(folder) / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        if out.exists():
            shutil.rmtree(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(folder, out)
    _relativise(out)
    return summary


def _relativise(folder: Path) -> None:
    """Replace absolute repository paths in the committed text files by repository-relative ones."""
    for p in folder.rglob("*"):
        if p.suffix in (".json", ".md", ".yaml") and p.is_file():
            text = p.read_text(encoding="utf-8")
            new = text.replace(str(ROOT) + "/", "").replace(str(ROOT), ".")
            if new != text:
                p.write_text(new, encoding="utf-8")


def _f(v: Any) -> float | None:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _estimates(result) -> dict[str, dict]:
    return {e.name: {"value": _f(e.value), "stderr": _f(e.stderr), "at_bound": bool(e.at_bound)}
            for e in getattr(result, "estimates", ())}


def case_summary(case: MeasuredCase, res, wall_time: float) -> dict:
    """What the write-up quotes and the drift check compares, from a DiscoveryResult."""
    before, after = _estimates(res.nominal_result), _estimates(res.final_result)
    mse = {}
    for split in ("train", "validation", "test"):
        b, a = res.before.mse(split), res.after.mse(split)
        if b:
            mse[split] = {o: {"before": _f(b[o]), "after": _f(a.get(o))} for o in b}
    nrmse = {}
    for split in ("train", "validation", "test"):
        b, a = res.before.nrmse(split), res.after.nrmse(split)
        if b:
            nrmse[split] = {o: {"before": _f(b[o]), "after": _f(a.get(o))} for o in b}
    accepted = []
    for r in res.accepted:
        accepted.append({"name": r.candidate.effect.name, "title": r.candidate.effect.title,
                         "estimates": [{k: (_f(v) if isinstance(v, float) else v) for k, v in e.items()}
                                       for e in r.effect_estimates()]})
    ranking = [{"name": c.effect.name, "score": _f(getattr(c, "score", None)),
                "partial_r2": _f(getattr(c, "partial_r2", None))} for c in list(res.first_ranking)[:10]]
    refits = []
    for it in res.iterations:
        for r in it.refits:
            refits.append({"iteration": it.index, "name": r.candidate.effect.name, "accepted": bool(r.accepted),
                           "validation_before": _f(getattr(r, "val_before", None)),
                           "validation_after": _f(getattr(r, "val_after", None)),
                           "reasons": list(getattr(r, "reasons", ()))})
    out = {
        "case": case.name, "config": case.config, "verdict": res.verdict, "headline": res.headline,
        "found": list(res.found), "ambiguous": list(res.ambiguous), "separating": res.separating,
        "accepted": accepted, "key_parameters": {n: {"before": before.get(n, {}).get("value"),
                                                    "after": after.get(n, {}).get("value")}
                                                for n in case.key_parameters},
        "mse": mse, "nrmse": nrmse, "ranking": ranking, "refits": refits,
        "at_bounds": [dict(b) for b in res.at_bounds], "improvements": list(res.improvements),
        "rule_failures": list(res.rule_failures),
        "steps_failed": [f"{s.step}: {s.reason}" for s in res.steps if s.status == "failed"],
        "nominal_status": str(res.nominal_result.status), "final_status": str(res.final_result.status),
        "speed": {"discover_wall_time_s": _f(res.wall_time), "nominal_fit_time_s": _f(res.nominal_fit_time),
                  "ratio": _f(res.speed_ratio), "run_wall_time_s": _f(wall_time),
                  "peak_memory_mb": {k: _f(v) for k, v in dict(res.peak_memory_mb).items()}},
    }
    derived = derived_quantities(case, out, after)
    if derived:
        out["derived"] = derived
    return out


def derived_quantities(case: MeasuredCase, summary: Mapping, after: Mapping[str, Mapping]) -> dict:
    """Physical values of role effects given per unit inertia: EMPS Coulomb force Fc = M·fc (N)."""
    if not case.name.startswith("emps"):
        return {}
    m = (after.get("M") or {}).get("value")
    for acc in summary["accepted"]:
        if acc["name"].split("@")[0] in ("coulomb", "stribeck") and m:
            for e in acc["estimates"]:
                if e.get("name", "").startswith("fc"):
                    return {"Fc_N": m * e["value"], "Fc_published_N": 20.4,
                            "source": "Fc = M·fc (the role effect adds −fc·tanh(v/ε) to dv/dt); published value: "
                                      "Janot, Gautier & Brunot (2019)"}
    return {}


def compare(new: Mapping, old: Mapping, *, param_rtol: float = PARAM_RTOL, mse_rtol: float = MSE_RTOL) -> list[str]:
    """Differences between two summaries of one case that mean the committed result no longer matches the code:
    verdict, named effects, key parameters (relative ``param_rtol``), effect estimates and MSEs (``mse_rtol``).
    Timings are not compared."""
    diffs = []
    for k in ("verdict", "found", "ambiguous"):
        if new.get(k) != old.get(k):
            diffs.append(f"{k}: {new.get(k)!r}, committed {old.get(k)!r}")

    def close(a, b, rtol):
        if a is None or b is None:
            return a is None and b is None
        return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)

    for n, v in old.get("key_parameters", {}).items():
        nv = new.get("key_parameters", {}).get(n, {})
        for when in ("before", "after"):
            if not close(nv.get(when), v.get(when), param_rtol):
                diffs.append(f"parameter {n} {when}: {nv.get(when)!r}, committed {v.get(when)!r}")
    for a_new, a_old in zip(new.get("accepted", []), old.get("accepted", [])):
        for e_new, e_old in zip(a_new["estimates"], a_old["estimates"]):
            if not close(e_new.get("value"), e_old.get("value"), param_rtol):
                diffs.append(f"{a_old['name']} {e_old.get('name')}: {e_new.get('value')!r}, committed "
                             f"{e_old.get('value')!r}")
    for split, outs in old.get("mse", {}).items():
        for o, v in outs.items():
            nv = new.get("mse", {}).get(split, {}).get(o, {})
            for when in ("before", "after"):
                if not close(nv.get(when), v.get(when), mse_rtol):
                    diffs.append(f"MSE {split} {o} {when}: {nv.get(when)!r}, committed {v.get(when)!r}")
    return diffs


def load_summaries(path: Path = SUMMARY) -> dict:
    return json.loads(Path(path).read_text()) if Path(path).is_file() else {}


def write_summaries(summaries: Mapping, header: Mapping, path: Path = SUMMARY) -> None:
    """``summary.json`` and its Markdown rendering ``summary.md`` next to it."""
    doc = {"header": dict(header), "cases": dict(summaries)}
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=1) + "\n")
    Path(path).with_suffix(".md").write_text(summary_markdown(doc))


def _g(v: Any, spec: str = ".4g") -> str:
    return "—" if v is None else format(v, spec)


def summary_markdown(doc: Mapping) -> str:
    """``summary.md``: one section per case — verdict, named effects, MSE before/after, key parameters, speed."""
    header = doc.get("header", {})
    lines = ["# Discovery on the measured recordings: committed results", "",
             f"Regenerate: `{header.get('command', '')}` (written {header.get('written')}, commit "
             f"`{(header.get('git') or {}).get('commit')}`, outcome fingerprint `{header.get('fingerprint')}`). "
             "Write-up: experiments/discovery_measured.md.", "",
             "| case | verdict | named | discover wall time s | nominal fit s | ratio | peak memory MB |",
             "|---|---|---|---|---|---|---|"]
    cases = doc.get("cases", {})
    for name, c in cases.items():
        sp = c["speed"]
        mem = max((v for v in (sp.get("peak_memory_mb") or {}).values() if v is not None), default=None)
        named = ", ".join(c["found"]) or ("{" + ", ".join(c["ambiguous"]) + "}" if c["ambiguous"] else "—")
        lines.append(f"| {name} | {c['verdict']} | {named} | {_g(sp.get('discover_wall_time_s'), '.0f')} | "
                     f"{_g(sp.get('nominal_fit_time_s'), '.1f')} | {_g(sp.get('ratio'), '.1f')} | {_g(mem, '.0f')} |")
    for name, c in cases.items():
        lines += ["", f"## {name} (`{c['config']}`)", "", f"Verdict: {c['headline']}", "",
                  "| split | output | MSE before | MSE after | NRMSE before | NRMSE after |", "|---|---|---|---|---|---|"]
        for split, outs in c["mse"].items():
            for o, v in outs.items():
                n = c.get("nrmse", {}).get(split, {}).get(o, {})
                lines.append(f"| {split} | {o} | {_g(v['before'])} | {_g(v['after'])} | {_g(n.get('before'), '.3f')} | "
                             f"{_g(n.get('after'), '.3f')} |")
        if c["key_parameters"]:
            lines += ["", "| parameter | before | after |", "|---|---|---|"]
            lines += [f"| {k} | {_g(v['before'])} | {_g(v['after'])} |" for k, v in c["key_parameters"].items()]
        for a in c["accepted"]:
            ests = "; ".join(f"{e.get('name')} = {_g(e.get('value'))} [{_g((e.get('interval95') or [None])[0])}, "
                             f"{_g((e.get('interval95') or [None, None])[1])}]" for e in a["estimates"])
            lines.append(f"\nAccepted {a['name']} ({a['title']}): {ests}.")
        if c.get("derived"):
            d = c["derived"]
            lines.append(f"\nDerived: Fc = {_g(d.get('Fc_N'), '.3g')} N (published {d.get('Fc_published_N')} N; "
                         f"{d.get('source')}).")
        if c["ranking"]:
            lines.append("\nFirst ranking: " + ", ".join(r["name"] for r in c["ranking"][:6]) + ".")
        for r in c["refits"]:
            if not r["accepted"] and r["reasons"]:
                lines.append(f"- iteration {r['iteration']}, {r['name']} refused: {'; '.join(r['reasons'])}")
        for k in ("improvements", "rule_failures", "steps_failed"):
            for item in c.get(k, []):
                lines.append(f"- {k.replace('_', ' ')}: {item}")
        if c.get("at_bounds"):
            lines.append("- nominal parameters at bounds: " + ", ".join(str(b.get("name")) for b in c["at_bounds"]))
    return "\n".join(lines) + "\n"
