"""Discovery speed (issue 13 item 9): ``trms-id discover`` wall time over one nominal ``trms-id fit`` of the same config.

    nice -n 5 python benchmarks/discovery_speed.py                     # every case; writes discovery_speed.json/.md
    nice -n 5 python benchmarks/discovery_speed.py --cases emps heli_pitch --out /tmp/speed

For each case, in the same run and one after the other (never side by side, so that both see the same machine):
``trms-id fit CONFIG --quiet`` and ``trms-id discover CONFIG`` as child processes. Per command: wall time
(process start to exit, Python start-up and report writing included) and peak resident memory (``ru_maxrss`` of
the command's process tree from ``wait4``: the largest of the command and the refit workers it waited for).
The ratio discover/fit is the figure of the issue (target ≤ 4×). Also from the run's ``discovery.json``: the
discovery loop's own wall time over the nominal fit inside it (``performance.ratio_to_nominal_fit``), the
verdict, the refits run and where the time went (nominal routes, residual force, ranking, refits per iteration).

Timings on a shared machine are noisy: only ratios measured in one run are reported, never absolute targets.
The recordings are found through ``TRMS_ID_DATA`` (default ``../shared/data`` next to the repository).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# name -> (config, what it is)
CASES = {
    "emps": ("configs/discover_emps_plain.yaml",
             "EMPS from the plain model M·q̈ = gtau·u − Fv·q̇ − offset (12.4 s train / 12.4 s validation, 1 kHz)"),
    "heli_pitch": ("configs/discover_heli2dof_pitch.yaml",
                   "helicopter pitch-motor runs, full user.heli2dof structure (1 train / 1 validation / 1 test run)"),
    "heli_viscous": ("configs/discover_heli2dof_viscous.yaml",
                     "helicopter from viscous friction and no reaction torque (4 train / 2 validation runs)"),
}
COMMIT_FILES = ("discovery_speed.json", "discovery_speed.md")


def _run(cmd: list[str], log: Path) -> dict:
    """Run ``cmd`` as a child; wall time, exit code and peak RSS of its process tree (MiB)."""
    env = dict(os.environ)
    env.setdefault("TRMS_ID_DATA", str((ROOT.parent / "shared" / "data").resolve()))
    t0 = time.perf_counter()
    with open(log, "w", encoding="utf-8") as fh:
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {"command": " ".join(cmd[2:] if cmd[:2] == [sys.executable, "-m"] else cmd), "exit_code": proc.returncode,
            "wall_time_s": wall, "peak_rss_mib": usage.ru_maxrss / 1024.0, "log": str(log)}


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "trms_id.cli.main", *args]


def _breakdown(disc: dict) -> dict:
    """Where the discover run's time went (from its discovery.json)."""
    perf = disc.get("performance", {})
    its = []
    for it in disc.get("iterations", []):
        force = it.get("force") or {}
        its.append({"iteration": it.get("index"), "wall_time_s": it.get("wall_time"),
                    "residual_force_s": force.get("wall_time"), "refits": len(it.get("refits", [])),
                    "refit_time_sum_s": sum(r.get("wall_time") or 0.0 for r in it.get("refits", [])),
                    "restarted": bool(it.get("restarted_from_better_nominal"))})
    return {"verdict": disc.get("verdict"), "found": disc.get("found"),
            "loop_wall_time_s": perf.get("wall_time"), "nominal_fit_in_loop_s": perf.get("nominal_fit_time"),
            "loop_ratio_to_nominal_fit": perf.get("ratio_to_nominal_fit"),
            "peak_memory_mb": perf.get("peak_memory_mb"), "workers": perf.get("workers"),
            "nominal_routes": [{"route": r.get("route"), "wall_time_s": r.get("wall_time"), "used": r.get("used")}
                               for r in disc.get("nominal_routes", [])],
            "iterations": its}


def run_case(name: str, work: Path) -> dict:
    config, what = CASES[name]
    work.mkdir(parents=True, exist_ok=True)
    fit = _run(_cli("fit", config, "--quiet", "--out", str(work / "fit")), work / "fit.log")
    disc = _run(_cli("discover", config, "--out", str(work / "discover")), work / "discover.log")
    rec = {"case": name, "config": config, "what": what, "fit": fit, "discover": disc,
           "ratio_discover_over_fit": disc["wall_time_s"] / fit["wall_time_s"] if fit["wall_time_s"] > 0 else None}
    jpath = work / "discover" / "discovery.json"
    if jpath.is_file():
        rec["discovery"] = _breakdown(json.loads(jpath.read_text()))
    return rec


def _load(result: dict) -> str:
    load = result.get("load_average")
    return f"{load[0]:.1f} at the start and {load[1]:.1f} at the end of the run" if load else "not recorded"


def markdown(result: dict) -> str:
    lines = ["# Discovery speed (issue 13 item 9)", "",
             f"Regenerate: `{result['command']}` (from the repository root; commit "
             f"{result['commit']}, {result['date']}, {result['machine']}).", "",
             "Per case, one `trms-id fit` and one `trms-id discover` of the same config, run one after the other in "
             "the same run. Wall time from process start to exit; peak memory is `ru_maxrss` of the command's "
             "process tree. The loop ratio is discover's own figure (`discovery.json` `performance`): the "
             "discovery loop's wall time over the nominal fit inside it. Target: discover/fit ≤ 4×.", "",
             "The command ratio includes what both commands pay once (Python start-up and imports, loading the "
             "recordings, building the model, the report and its plots), so it is lower than the loop ratio; "
             "where only the command ratio meets the target, the loop itself does not. The machine is shared with "
             f"other jobs (1-minute load average {_load(result)}): compare ratios, not seconds.",
             "",
             "| case | fit s | discover s | discover/fit | target ≤ 4× | loop ratio | fit peak MiB | discover peak MiB "
             "| verdict | refits |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["cases"]:
        d = r.get("discovery", {})
        ratio = r["ratio_discover_over_fit"]
        refits = sum(i["refits"] for i in d.get("iterations", []))
        lr0 = d.get("loop_ratio_to_nominal_fit")
        ok = "met" if ratio is not None and ratio <= 4.0 else "**missed**"
        if ok == "met" and lr0 is not None and lr0 > 4.0:
            ok = "met by the command ratio only; **missed** by the loop"
        if r["fit"]["exit_code"] != 0 or r["discover"]["exit_code"] not in (0, 1):
            ok += f" (exit codes fit {r['fit']['exit_code']}, discover {r['discover']['exit_code']})"
        lr = d.get("loop_ratio_to_nominal_fit")
        lines.append(f"| {r['case']} | {r['fit']['wall_time_s']:.1f} | {r['discover']['wall_time_s']:.1f} | "
                     f"{ratio:.2f} | {ok} | {lr:.2f} | {r['fit']['peak_rss_mib']:.0f} | "
                     f"{r['discover']['peak_rss_mib']:.0f} | {d.get('verdict')} {', '.join(d.get('found') or [])} | "
                     f"{refits} |" if lr is not None else
                     f"| {r['case']} | {r['fit']['wall_time_s']:.1f} | {r['discover']['wall_time_s']:.1f} | "
                     f"{ratio:.2f} | {ok} | – | {r['fit']['peak_rss_mib']:.0f} | {r['discover']['peak_rss_mib']:.0f} "
                     f"| {d.get('verdict')} | {refits} |")
    lines += ["", "## Where discover's time went", ""]
    for r in result["cases"]:
        d = r.get("discovery")
        if not d:
            continue
        lines.append(f"**{r['case']}** (`{r['config']}`): {r['what']}.")
        lines.append("")
        for nr in d["nominal_routes"]:
            lines.append(f"- nominal route {nr['route']}: {nr['wall_time_s']:.1f} s" + (" (used)" if nr["used"] else ""))
        for it in d["iterations"]:
            f = it["residual_force_s"]
            lines.append(f"- iteration {it['iteration']}: {it['wall_time_s']:.1f} s; residual force "
                         + (f"{f:.1f} s" if f is not None else "–")
                         + f"; {it['refits']} refits, {it['refit_time_sum_s']:.1f} s of worker time"
                         + ("; restarted from a better nominal" if it["restarted"] else ""))
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", choices=sorted(CASES), default=list(CASES))
    ap.add_argument("--out", default=str(ROOT / "benchmarks"), help="folder of discovery_speed.json/.md")
    ap.add_argument("--work", help="folder of the run folders and logs (default: a temporary folder)")
    ap.add_argument("--render", metavar="JSON", help="only rewrite the .md next to JSON from it (no runs)")
    args = ap.parse_args(argv)
    if args.render:
        src = Path(args.render)
        src.with_suffix(".md").write_text(markdown(json.loads(src.read_text())))
        return 0
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="discovery_speed_"))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "unknown"
    cmd = "nice -n 5 python benchmarks/discovery_speed.py" + (
        f" --cases {' '.join(args.cases)}" if args.cases != list(CASES) else "")
    result = {"command": cmd, "commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "cases": [], "load_average": [os.getloadavg()[0]]}
    for name in args.cases:
        rec = run_case(name, work / name)
        result["cases"].append(rec)
        d = rec.get("discovery", {})
        print(f"{name}: fit {rec['fit']['wall_time_s']:.1f} s (peak {rec['fit']['peak_rss_mib']:.0f} MiB), "
              f"discover {rec['discover']['wall_time_s']:.1f} s (peak {rec['discover']['peak_rss_mib']:.0f} MiB, "
              f"exit {rec['discover']['exit_code']}): discover/fit = {rec['ratio_discover_over_fit']:.2f} "
              f"(target <= 4); loop ratio {d.get('loop_ratio_to_nominal_fit')}; verdict {d.get('verdict')}",
              flush=True)
    result["load_average"].append(os.getloadavg()[0])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / COMMIT_FILES[0]).write_text(json.dumps(result, indent=2) + "\n")
    (out / COMMIT_FILES[1]).write_text(markdown(result))
    print(f"wrote {out / COMMIT_FILES[0]} and {out / COMMIT_FILES[1]} (work folder {work})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
