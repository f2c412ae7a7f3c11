"""trms-id fit-many: fleet planning, Dask execution (local cluster and separate processes), failures, resume."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

distributed = pytest.importorskip("distributed")

from trms_id.cli import main  # noqa: E402
from trms_id.config import parse_config  # noqa: E402
from trms_id.errors import ConfigError  # noqa: E402
from trms_id.fleet import (  # noqa: E402
    FAULT_ENV,
    plan_fleet,
    robust_z,
    run_fleet,
    summarize,
    synthetic_gyro_fleet,
    task_config,
)
from trms_id.pipeline import run_fit  # noqa: E402

N_UNITS = 8
FREE = ("sf_x", "bias_x", "tau_x")


def _raw_config(train: Path) -> dict:
    return {
        "name": "gyro_fleet",
        "model": {"name": "gyro.output", "options": {"axes": "x"}},
        # start away from every unit's truth (|sf| ≤ 0.03, |bias| ≤ 0.02, τ 6–16 ms)
        "parameters": {"sf_x": {"value": 0.0}, "bias_x": {"value": 0.0}, "tau_x": {"value": 0.01}},
        "data": {"train": [str(train)]},
        "estimation": {"shooting_interval": 10, "initial_states": {"default": "estimate"},
                       "noise_sigma": {"rate_meas_x": 0.002}, "max_iter": 100},
        "report": {"plots": False},
    }


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Eight synthetic single-axis gyros with distinct true parameters and a fit config."""
    folder = tmp_path_factory.mktemp("fleet")
    paths = synthetic_gyro_fleet(folder / "data", N_UNITS, seed=7, duration=2.0)
    cfg = folder / "fit.yaml"
    cfg.write_text(yaml.safe_dump(_raw_config(paths[0])), encoding="utf-8")
    return {"folder": folder, "paths": paths, "config": cfg}


LOST_TASK = "unit_lost.s0.b0"


@pytest.fixture(scope="module")
def dask_processes(tmp_path_factory):
    """A Dask scheduler and one worker started as separate processes on 127.0.0.1.

    The worker dies once when it runs task ``LOST_TASK`` (the fault hook, one-shot through a marker
    file), and the scheduler gives up on a task after one lost worker (allowed-failures 0), so the
    lost-worker test sees the loss as a task error instead of a silent retry.
    """
    folder = tmp_path_factory.mktemp("dask")
    sfile, marker = folder / "scheduler.json", folder / "lost.marker"
    env = {k: v for k, v in os.environ.items() if k != FAULT_ENV}
    common = ["--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--scheduler-file", str(sfile), *common],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env={**env, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"})]
    try:
        deadline = time.monotonic() + 60
        while not sfile.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sfile.read_text(encoding="utf-8"))["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
                                       "127.0.0.1", "--nworkers", "1", "--nthreads", "1", *common],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env={**env, FAULT_ENV: f"exit:{LOST_TASK}:{marker}"}))
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield {"address": address, "marker": marker}
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def scheduler_address(dask_processes):
    return dask_processes["address"]


def _task_json(out: Path, task_id: str) -> dict:
    return json.loads((out / "tasks" / task_id / "task.json").read_text(encoding="utf-8"))


# --- planning and statistics (no cluster) ------------------------------------------------------------

def test_plan_ids_seeds_starts_and_resamples(fleet):
    plan = plan_fleet(fleet["config"], [str(p) for p in fleet["paths"][:2]], multistart=3, bootstrap=2, blocks=4,
                      seed=11)
    assert len(plan.tasks) == 2 * 3 * 3
    ids = [t.task_id for t in plan.tasks]
    assert len(set(ids)) == len(ids) and "unit_01.s2.b1" in ids
    assert len({t.seed for t in plan.tasks}) == len(plan.tasks)
    assert plan.free_parameters == FREE
    by_id = {t.task_id: t for t in plan.tasks}
    # start 0 is the config's guess; the others are inside the bounds and the same for every resample
    assert by_id["unit_00.s0.b0"].initial == {}
    s1 = by_id["unit_00.s1.b0"].initial
    assert s1 == by_id["unit_00.s1.b2"].initial and s1 != by_id["unit_01.s1.b0"].initial
    assert -0.5 <= s1["sf_x"] <= 0.5 and -1 <= s1["bias_x"] <= 1 and 0.001 <= s1["tau_x"] <= 0.1
    # resamples: `blocks` block indices in range, the same for every start, none for resample 0
    r1 = by_id["unit_00.s0.b1"]
    assert r1.scheme == "blocks" and len(r1.picks) == 4 and all(0 <= i < 4 for i in r1.picks)
    assert r1.picks == by_id["unit_00.s2.b1"].picks and by_id["unit_00.s0.b0"].picks == ()
    # draws depend only on (master seed, unit, index): a smaller plan gives the same tasks
    small = plan_fleet(fleet["config"], [str(fleet["paths"][1])], multistart=2, bootstrap=1, blocks=4, seed=11)
    for t in small.tasks:
        assert t == by_id[t.task_id]
    other = plan_fleet(fleet["config"], [str(fleet["paths"][1])], multistart=2, bootstrap=1, blocks=4, seed=12)
    assert other.tasks[1].initial != by_id[other.tasks[1].task_id].initial

    # the block-bootstrap config: one windowed experiment per drawn block, estimated initial states
    cfg = task_config(plan.config, r1)
    t = np.loadtxt(fleet["paths"][0], delimiter=",", skiprows=1, usecols=0)
    edges = np.round(np.linspace(0, t.size - 1, 5)).astype(int)
    assert [s.window for s in cfg.data.train] == [(t[edges[j]], t[edges[j + 1]]) for j in r1.picks]
    assert len({s.label for s in cfg.data.train}) == 4
    assert cfg.estimation.multistart == 1 and cfg.estimation.seed == r1.seed and not cfg.data.validation
    assert cfg.parameters["tau_x"].value == 0.01  # start 0 keeps the config's value
    c1 = task_config(plan.config, by_id["unit_00.s1.b0"])
    assert c1.parameters["tau_x"].value == s1["tau_x"] and c1.data.train[0].path == fleet["paths"][0].resolve()


def test_plan_errors_name_the_argument(fleet, tmp_path):
    with pytest.raises(ConfigError, match=r"--datasets: '.*/nothing_\*\.csv' matches no dataset file"):
        plan_fleet(fleet["config"], [str(tmp_path / "nothing_*.csv")])
    with pytest.raises(ConfigError, match="--bootstrap: expected an integer >= 0, got -1"):
        plan_fleet(fleet["config"], [str(fleet["paths"][0])], bootstrap=-1)
    twin = tmp_path / "other"
    twin.mkdir()
    for suffix in (".csv", ".yaml"):
        (twin / f"unit_00{suffix}").write_bytes(fleet["paths"][0].with_suffix(suffix).read_bytes())
    with pytest.raises(ConfigError, match="would both be unit 'unit_00'"):
        plan_fleet(fleet["config"], [str(fleet["paths"][0]), str(twin / "unit_00.csv")])
    # a glob over a data folder takes the .csv datasets, not their .yaml sidecars
    plan = plan_fleet(fleet["config"], [str(fleet["paths"][0].parent / "unit_0[12]*")])
    assert [u.name for u in plan.units] == ["unit_01", "unit_02"]


def test_folder_unit_resamples_its_experiments(fleet, tmp_path):
    rig = tmp_path / "rig_a"  # one unit recorded three times
    rig.mkdir()
    for k in range(3):
        for suffix in (".csv", ".yaml"):
            (rig / f"run{k}{suffix}").write_bytes(fleet["paths"][k].with_suffix(suffix).read_bytes())
    plan = plan_fleet(fleet["config"], [str(rig)], bootstrap=2)
    assert [u.name for u in plan.units] == ["rig_a"] and len(plan.units[0].files) == 3
    orig, boot = plan.tasks[0], plan.tasks[1]
    assert [s.label for s in task_config(plan.config, orig).data.train] == ["run0", "run1", "run2"]
    assert boot.scheme == "experiments" and len(boot.picks) == 3
    cfg = task_config(plan.config, boot)
    assert [s.path.name for s in cfg.data.train] == [f"run{i}.csv" for i in boot.picks]
    assert len({s.label for s in cfg.data.train}) == 3  # a record drawn twice is two experiments
    assert cfg.estimation.initial_states == plan.config.estimation.initial_states  # whole records: as configured


def test_robust_z_matches_the_modified_z_score():
    x = np.array([1.0, 2.0, 3.0, 4.0, 100.0])  # median 3, MAD median(2, 1, 0, 1, 97) = 1
    assert np.allclose(robust_z(x), 0.6745 * (x - 3.0))
    y = np.array([1.0, 1.0, 1.0, 1.0, 5.0])  # MAD 0: mean absolute deviation 0.8 stands in
    assert np.allclose(robust_z(y), (y - 1.0) / (1.253314 * 0.8))
    assert np.all(robust_z(np.ones(4)) == 0)


def test_summary_outliers_multistart_and_bootstrap_from_records(fleet):
    """The summary's statistics against direct computations on hand-made records."""
    plan = plan_fleet(fleet["config"], [str(p) for p in fleet["paths"][:5]], multistart=2, bootstrap=3)
    rng = np.random.default_rng(3)
    truth_sf = {u.name: 0.01 + 1e-4 * k for k, u in enumerate(plan.units)}
    truth_sf["unit_04"] = 0.05  # far from the other four
    records = []
    for t in plan.tasks:
        sf = truth_sf[t.unit] + (rng.normal(0, 1e-4) if t.resample else 0.0)
        cost = 100.0 + (50.0 if (t.unit == "unit_01" and t.start == 1) else 0.0) + t.resample
        records.append({"task_id": t.task_id, "unit": t.unit, "start": t.start, "resample": t.resample,
                        "status": "converged", "cost": cost,
                        "parameters": {p: {"value": sf if p == "sf_x" else 1.0, "stderr": 1e-4,
                                           "lo95": sf - 2e-4, "hi95": sf + 2e-4} for p in FREE}})
    s = summarize(plan, records)
    assert s["fleet"]["sf_x"]["outliers"] == ["unit_04"]
    v = np.array([truth_sf[u.name] for u in plan.units])
    assert np.isclose(s["fleet"]["sf_x"]["median"], np.median(v))
    assert np.isclose(s["fleet"]["sf_x"]["z"]["unit_04"], robust_z(v)[-1])
    assert s["units"]["unit_00"]["multistart"]["agree"] and not s["units"]["unit_01"]["multistart"]["agree"]
    assert np.isclose(s["units"]["unit_01"]["multistart"]["spread"], 0.5)
    boot = [r["parameters"]["sf_x"]["value"] for r in records if r["unit"] == "unit_02" and r["resample"] > 0
            and r["start"] == 0]
    b = s["units"]["unit_02"]["bootstrap"]["sf_x"]
    assert b["n"] == 3 and np.isclose(b["lo95"], np.percentile(boot, 2.5)) and np.isclose(b["hi95"],
                                                                                        np.percentile(boot, 97.5))


# --- running on Dask ---------------------------------------------------------------------------------------

@pytest.mark.slow  # two cold worker processes: ~10 s idle, more under load
def test_local_cluster_two_workers_matches_sequential_fits(fleet, tmp_path):
    plan = plan_fleet(fleet["config"], [str(p) for p in fleet["paths"]])
    out = run_fleet(plan, tmp_path / "fleet", workers=2)
    assert out.n_workers == 2 and out.scheduler.startswith("tcp://127.0.0.1:")
    assert out.all_succeeded and len(out.ran) == N_UNITS and not out.pending
    assert len({r["worker"] for r in out.records}) == 2  # both workers fitted units
    table = pd.read_csv(tmp_path / "fleet" / "results.csv")
    assert sorted(table["unit"]) == [f"unit_{k:02d}" for k in range(N_UNITS)]
    report = (tmp_path / "fleet" / "report.md").read_text(encoding="utf-8")
    assert "## Fleet statistics" in report and "unit_07" in report
    for path in fleet["paths"]:
        seq = run_fit(parse_config(_raw_config(path), fleet["config"]), out=tmp_path / "seq" / path.stem)
        assert seq.success
        row = table[table["unit"] == path.stem].iloc[0]
        truth = yaml.safe_load(path.with_suffix(".yaml").read_text(encoding="utf-8"))["meta"]["true_parameters"]
        for e in seq.result.estimates:
            assert row[e.name] == pytest.approx(e.value, rel=1e-8, abs=1e-12), (path.stem, e.name)
            assert row[f"{e.name}_stderr"] == pytest.approx(e.stderr, rel=1e-6)
            assert abs(e.value - truth[e.name]) < 5 * e.stderr, (path.stem, e.name)  # recovered, not just equal
    # distinct units: the fleet spread of τ is far larger than any unit's standard error
    assert table["tau_x"].std() > 20 * table["tau_x_stderr"].max()


def test_corrupt_dataset_is_reported_and_exit_code_is_partial(fleet, tmp_path, scheduler_address, capsys):
    bad = tmp_path / "unit_bad.csv"
    lines = fleet["paths"][2].read_text(encoding="utf-8").splitlines()
    bad.write_text("\n".join(lines[: len(lines) // 2]) + "\n", encoding="utf-8")  # truncated recording
    (tmp_path / "unit_bad.yaml").write_bytes(fleet["paths"][2].with_suffix(".yaml").read_bytes())
    out = tmp_path / "out"
    code = main(["fit-many", str(fleet["config"]), "--datasets", str(fleet["paths"][0]), str(bad),
                 str(fleet["paths"][1]), "--scheduler", scheduler_address, "--out", str(out), "--quiet"])
    assert code == 3
    stdout = capsys.readouterr().out
    assert "failed units: unit_bad (DataError" in stdout and "truncated" in stdout
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["counts"] == {"tasks": 3, "converged": 2, "failed": 0, "error": 1, "pending": 0}
    assert summary["units"]["unit_00"]["ok"] and summary["units"]["unit_01"]["ok"]
    assert not summary["units"]["unit_bad"]["ok"] and "unit_bad.csv" in summary["units"]["unit_bad"]["error"]
    assert "| unit_bad | FAILED | DataError" in (out / "report.md").read_text(encoding="utf-8")


def test_only_corrupt_datasets_exit_2_and_every_fleet_leaves_a_final_status(fleet, tmp_path, scheduler_address,
                                                                             capsys):
    # issue 15 item 14: nothing but data errors is a data error (exit 2), not "the solver failed" (exit 1)
    bad = []
    for k in (2, 3):
        p = tmp_path / f"unit_bad{k}.csv"
        lines = fleet["paths"][k].read_text(encoding="utf-8").splitlines()
        p.write_text("\n".join(lines[: len(lines) // 2]) + "\n", encoding="utf-8")
        p.with_suffix(".yaml").write_bytes(fleet["paths"][k].with_suffix(".yaml").read_bytes())
        bad.append(str(p))
    out = tmp_path / "bad"
    assert main(["fit-many", str(fleet["config"]), "--datasets", *bad, "--scheduler", scheduler_address,
                 "--out", str(out), "--quiet"]) == 2
    status = json.loads((out / "status.json").read_text(encoding="utf-8"))
    assert status["status"] == "error" and "every task stopped on a configuration or data error" in status["message"]
    assert _task_json(out, "unit_bad2.s0.b0")["error_kind"] == "input"
    capsys.readouterr()
    good = tmp_path / "good"
    assert main(["fit-many", str(fleet["config"]), "--datasets", str(fleet["paths"][0]), "--scheduler",
                 scheduler_address, "--out", str(good), "--quiet"]) == 0
    assert json.loads((good / "status.json").read_text(encoding="utf-8"))["status"] == "converged"
    partial = tmp_path / "partial"
    assert main(["fit-many", str(fleet["config"]), "--datasets", str(fleet["paths"][0]), bad[0], "--scheduler",
                 scheduler_address, "--out", str(partial), "--quiet"]) == 3
    assert json.loads((partial / "status.json").read_text(encoding="utf-8"))["status"] == "partial"


@pytest.mark.slow  # a local cluster in a fresh interpreter
def test_sigterm_stops_fit_many_with_status_interrupted_and_keeps_finished_tasks(fleet, tmp_path):
    import signal

    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "trms_id.cli", "fit-many", str(fleet["config"]), "--datasets",
                             *map(str, fleet["paths"]), "--multistart", "6", "--workers", "1", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "tasks").is_dir() and any((out / "tasks").glob("*/task.json")):
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 143, err[-2000:]
    status = json.loads((out / "status.json").read_text(encoding="utf-8"))
    assert status["status"] == "interrupted" and "SIGTERM" in status["message"]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["counts"]["converged"] >= 1 and summary["counts"]["pending"] >= 1  # finished work kept


def test_fit_many_out_that_is_a_file_exits_2(fleet, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x", encoding="utf-8")
    for out in (afile, afile / "sub"):
        assert main(["fit-many", str(fleet["config"]), "--datasets", str(fleet["paths"][0]),
                     "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: --out: ") and "Traceback" not in err, err
    assert afile.read_text(encoding="utf-8") == "x"


def test_fit_many_on_a_separately_started_scheduler_and_worker(fleet, tmp_path, scheduler_address, capsys):
    out = tmp_path / "out"
    code = main(["fit-many", str(fleet["config"]), "--datasets", ",".join(str(p) for p in fleet["paths"][3:5]),
                 "--scheduler", scheduler_address, "--out", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    assert "[2/2]" in captured.err and "2 converged" in captured.out
    with distributed.Client(scheduler_address, timeout=30) as client:
        workers = set(client.scheduler_info()["workers"])
    for unit in ("unit_03", "unit_04"):
        rec = _task_json(out, f"{unit}.s0.b0")
        assert rec["status"] == "converged" and rec["worker"] in workers
        assert (out / "tasks" / f"{unit}.s0.b0" / "run" / "result.json").is_file()


def test_resume_runs_only_the_remaining_tasks(fleet, tmp_path, scheduler_address, capsys):
    out = tmp_path / "out"
    args = ["fit-many", str(fleet["config"]), "--datasets", *[str(p) for p in fleet["paths"][:4]],
            "--scheduler", scheduler_address, "--out", str(out), "--quiet"]
    assert main([*args, "--max-tasks", "2"]) == 3  # interrupted: partial
    assert "ran 2 now, 0 already done" in capsys.readouterr().out
    first = {d.name: (d / "task.json").stat().st_mtime_ns for d in (out / "tasks").iterdir()
             if (d / "task.json").is_file()}
    assert len(first) == 2
    assert main(args) == 0
    assert "ran 2 now, 2 already done" in capsys.readouterr().out
    after = {d.name: (d / "task.json").stat().st_mtime_ns for d in (out / "tasks").iterdir()}
    assert len(after) == 4 and all(after[k] == v for k, v in first.items())  # finished tasks untouched
    assert len(pd.read_csv(out / "results.csv")) == 4
    # a different master seed is a different fleet: never mixed into this folder
    assert main([*args, "--seed", "5"]) == 2
    assert "different master seed" in capsys.readouterr().err


def test_lost_worker_keeps_finished_results(fleet, tmp_path, dask_processes):
    lost = tmp_path / "unit_lost.csv"  # a good dataset; the worker running its fit dies
    for suffix in (".csv", ".yaml"):
        lost.with_suffix(suffix).write_bytes(fleet["paths"][6].with_suffix(suffix).read_bytes())
    plan = plan_fleet(fleet["config"], [str(fleet["paths"][0]), str(fleet["paths"][1]), str(lost),
                                        str(fleet["paths"][3])])
    address = dask_processes["address"]
    first = run_fleet(plan, tmp_path / "out", scheduler=address)
    assert dask_processes["marker"].is_file()  # the worker really died
    status = {r["task_id"]: r for r in first.records}
    assert status[LOST_TASK]["status"] == "error" and "KilledWorker" in status[LOST_TASK]["error"]
    done = {k for k, r in status.items() if r["status"] == "converged"}
    assert done and not first.pending and first.summary["counts"]["error"] == 4 - len(done)
    assert "unit_lost" in (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    stamps = {k: (tmp_path / "out" / "tasks" / k / "task.json").stat().st_mtime_ns for k in done}
    second = run_fleet(plan, tmp_path / "out", scheduler=address)  # the restarted worker survives now
    assert sorted(second.ran) == sorted(set(status) - done) and sorted(second.skipped) == sorted(done)
    assert second.all_succeeded
    assert all((tmp_path / "out" / "tasks" / k / "task.json").stat().st_mtime_ns == v for k, v in stamps.items())


def test_multistart_and_block_bootstrap(fleet, tmp_path, scheduler_address):
    plan = plan_fleet(fleet["config"], [str(fleet["paths"][5])], multistart=2, bootstrap=3, blocks=4)
    out = run_fleet(plan, tmp_path / "out", scheduler=scheduler_address)
    assert out.all_succeeded and len(out.ran) == 8
    unit = out.summary["units"]["unit_05"]
    assert unit["multistart"]["agree"] and unit["multistart"]["converged"] == 2
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    for p in FREE:
        orig = unit["parameters"][p]
        boot = table[table["resample"] > 0]
        best = boot.loc[boot.groupby("resample")["cost"].idxmin(), p].to_numpy()
        b = unit["bootstrap"][p]
        assert b["n"] == 3
        assert b["lo95"] == pytest.approx(np.percentile(best, 2.5)) and b["hi95"] == pytest.approx(
            np.percentile(best, 97.5))
        # resampling changed the data (distinct estimates), and the fits stayed near the original one
        assert len(set(np.round(best, 12))) == 3 and orig["lo95"] < orig["value"] < orig["hi95"]
        assert np.all(np.abs(best - orig["value"]) < 10 * orig["stderr"])
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "## Multistart" in report and "bootstrap 95 %" in report
    # each bootstrap fit used the drawn blocks as its experiments
    task = next(t for t in plan.tasks if t.resample == 1 and t.start == 0)
    resolved = yaml.safe_load((tmp_path / "out" / "tasks" / task.task_id / "run" / "config.resolved.yaml")
                              .read_text(encoding="utf-8"))
    assert [d["name"] for d in resolved["data"]["train"]] == [f"unit_05.blk{j}.{k}" for k, j in
                                                               enumerate(task.picks)]


def test_usage_errors_exit_2(fleet, tmp_path, capsys):
    import dask

    cfg = str(fleet["config"])
    assert main(["fit-many", cfg, "--datasets", str(fleet["paths"][0]), "--scheduler", "tcp://127.0.0.1:1",
                 "--workers", "2", "--out", str(tmp_path / "a")]) == 2
    assert "--workers: applies to the local cluster only" in capsys.readouterr().err
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "keep.txt").write_text("x", encoding="utf-8")
    assert main(["fit-many", cfg, "--datasets", str(fleet["paths"][0]), "--out", str(tmp_path / "b")]) == 2
    assert "is not a fit-many folder" in capsys.readouterr().err
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):  # nothing listens on port 9
        assert main(["fit-many", cfg, "--datasets", str(fleet["paths"][0]), "--scheduler", "tcp://127.0.0.1:9",
                     "--out", str(tmp_path / "c")]) == 2
    assert "--scheduler: cannot connect to tcp://127.0.0.1:9" in capsys.readouterr().err
