"""Fleets of fits on Dask: one task per dataset × start × bootstrap resample, resumable, gathered and summarised."""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
import logging
import math
import os
import re
import shutil
import tempfile
import time
import traceback
import uuid
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from .config import DataSource, FitConfig, ParameterConfig, load_config
from .errors import ConfigError, TrmsIdError

log = logging.getLogger(__name__)

FORMAT = "trms-id-fleet-1"
DONE = ("converged", "failed")
"""Task states that count as finished (kept on resume); ``error`` tasks are run again."""

OUTLIER_Z = 3.5
"""|robust z| above which a unit is an outlier (Iglewicz & Hoaglin 1993, modified z-score)."""

MULTISTART_RTOL = 1e-4
"""Starts whose cost is within this fraction of the best cost count as having reached the same minimum."""

FAULT_ENV = "TRMS_ID_FLEET_FAULT"
"""Testing hook: ``exit:<task_id>`` makes the worker process running that task die (a lost worker);
``exit:<task_id>:<marker file>`` does so only once (while the marker file does not exist yet)."""

_PURPOSE_START, _PURPOSE_RESAMPLE, _PURPOSE_TASK = 0, 1, 2  # SeedSequence spawn-key prefixes
_SAFE = re.compile(r"[^A-Za-z0-9_.\-]")


# --- planning ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class FleetUnit:
    """One unit of the fleet: a dataset file, or a folder of dataset files (one experiment each)."""

    name: str
    files: tuple[Path, ...]


@dataclass(frozen=True)
class FleetTask:
    """One independent fit: a unit, a start and a resample (0 = the data as recorded).

    ``initial`` holds the start values of the free parameters (empty: the config's values);
    ``picks`` the drawn block or experiment indices of a bootstrap resample (empty for resample 0).
    """

    task_id: str
    unit: str
    files: tuple[str, ...]
    start: int
    resample: int
    seed: int
    initial: Mapping[str, float] = field(default_factory=dict)
    scheme: str = "none"  # "none" (resample 0), "blocks" or "experiments"
    picks: tuple[int, ...] = ()
    blocks: int = 0
    data_sha256: Mapping[str, str] = field(default_factory=dict)
    spec_hash: str = ""

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["files"] = list(self.files)
        d["picks"] = list(self.picks)
        d["initial"] = dict(self.initial)
        d["data_sha256"] = dict(self.data_sha256)
        return d


@dataclass(frozen=True)
class FleetPlan:
    """Every task of a fleet run, with the settings that derived them."""

    config: FitConfig
    units: tuple[FleetUnit, ...]
    tasks: tuple[FleetTask, ...]
    multistart: int
    bootstrap: int
    blocks: int
    master_seed: int
    free_parameters: tuple[str, ...]
    model_name: str
    config_hash: str

    def fingerprint(self) -> dict:
        """What a resumed run must share with the first one (the task set itself may grow)."""
        return {"config_hash": self.config_hash, "master_seed": self.master_seed, "blocks": self.blocks}


def resolve_datasets(spec: str | Sequence[str], base: Path | None = None) -> tuple[FleetUnit, ...]:
    """The fleet's units from ``--datasets``: globs, file paths or folders, comma- or list-separated.

    Parameters
    ----------
    spec : str or sequence of str
        Each item a glob (``"data/unit_*.csv"``), a dataset file, or a folder whose ``*.csv``
        datasets form one unit with several experiments; items may also be joined by commas.
    base : Path, optional
        Folder relative items resolve from (default: the working directory — these are
        command-line arguments, not config paths).

    Returns
    -------
    tuple of FleetUnit
        In the order given, duplicates removed; a unit is named after the file stem or folder name.
    """
    base = Path.cwd() if base is None else Path(base)
    items = [spec] if isinstance(spec, (str, Path)) else list(spec)
    parts = [p.strip() for item in items for p in str(item).split(",") if p.strip()]
    if not parts:
        raise ConfigError("--datasets: no dataset given")
    paths: list[Path] = []
    for part in parts:
        pattern = part if Path(part).is_absolute() else str(base / part)
        if glob.has_magic(part):
            hits = sorted(Path(h) for h in glob.glob(pattern))
            # a glob such as data/* also matches the .yaml sidecars: the dataset is its .csv
            hits = [h for h in hits if h.is_dir() or h.suffix == ".csv"]
            if not hits:
                raise ConfigError(f"--datasets: {part!r} matches no dataset file")
            paths += hits
        else:
            p = Path(pattern)
            if not p.exists():
                raise ConfigError(f"--datasets: {part} does not exist")
            paths.append(p)
    units: list[FleetUnit] = []
    seen: dict[str, Path] = {}
    for p in dict.fromkeys(q.resolve() for q in paths):
        if p.is_dir():
            files = tuple(sorted(p.glob("*.csv")))
            if not files:
                raise ConfigError(f"--datasets: folder {p} holds no .csv dataset")
            name = p.name
        else:
            files, name = (p,), p.stem
        name = _SAFE.sub("_", name)
        if name in seen:
            raise ConfigError(f"--datasets: {seen[name]} and {p} would both be unit {name!r}; rename one")
        seen[name] = p
        units.append(FleetUnit(name, files))
    return tuple(units)


def plan_fleet(config: FitConfig | str | Path, datasets: str | Sequence[str] | Sequence[FleetUnit],
               multistart: int | None = None, bootstrap: int = 0, blocks: int = 8,
               seed: int | None = None) -> FleetPlan:
    """Plan a fleet run: one task per unit × start × resample, each with seeds derived from one master seed.

    Parameters
    ----------
    config : FitConfig or path
        The fit config; its ``data.train`` is replaced by each unit's data (the first
        ``data.train`` entry is the template for column maps, window, resampling and ``x0``);
        its validation and test data are not used.
    datasets : str, sequence of str or sequence of FleetUnit
        See :func:`resolve_datasets`.
    multistart : int, optional
        Starts per unit and resample, K (default: ``estimation.multistart`` of the config). Start 0
        is the config's initial guess; the others are drawn inside the bounds (log-uniform within a
        decade either side for positive parameters, uniform within ±2 typical magnitudes otherwise).
    bootstrap : int
        Bootstrap resamples per unit, B. A unit of one record is cut into ``blocks`` contiguous
        blocks drawn with replacement (each block an experiment with its own estimated initial
        state); a unit of several records has its experiments drawn with replacement.
    blocks : int
        Blocks per record for the block bootstrap.
    seed : int, optional
        Master seed (default: ``estimation.seed`` of the config). Start values and resamples come
        from ``np.random.SeedSequence(seed, spawn_key=(purpose, crc32(unit), index))``, so a task's
        draws do not depend on which other tasks are planned.
    """
    from .pipeline import apply_parameter_config, model_from_config

    cfg = config if isinstance(config, FitConfig) else load_config(config)
    k = cfg.estimation.multistart if multistart is None else multistart
    for name, v, lo in (("--multistart", k, 1), ("--bootstrap", bootstrap, 0), ("--blocks", blocks, 2)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{name}: expected an integer >= {lo}, got {v!r}")
    master = cfg.estimation.seed if seed is None else seed
    if isinstance(master, bool) or not isinstance(master, int) or master < 0:
        where = "--seed" if seed is not None else "estimation.seed (the default master seed)"
        raise ConfigError(f"{where}: the master seed must be a non-negative integer, got {master!r}")
    if datasets and all(isinstance(u, FleetUnit) for u in datasets):
        units = tuple(datasets)
    else:
        units = resolve_datasets(datasets)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    free = [p for p in params if p.vary]
    config_hash = _hash(cfg.raw if cfg.raw else repr(replace(cfg, raw={})))
    tasks = []
    for unit in units:
        key = zlib.crc32(unit.name.encode("utf-8"))
        sha = {str(f): _file_sha256(f) for f in unit.files}
        scheme = "experiments" if len(unit.files) > 1 else "blocks"
        starts = [{}] + [_draw_start(free, _rng(master, _PURPOSE_START, key, s)) for s in range(1, k)]
        picks = [()] + [_draw_resample(len(unit.files) if scheme == "experiments" else blocks,
                                       _rng(master, _PURPOSE_RESAMPLE, key, b)) for b in range(1, bootstrap + 1)]
        for b in range(bootstrap + 1):
            for s in range(k):
                task_seed = int(np.random.SeedSequence(master, spawn_key=(_PURPOSE_TASK, key, s, b))
                                .generate_state(1)[0])
                t = FleetTask(task_id=f"{unit.name}.s{s}.b{b}", unit=unit.name,
                              files=tuple(str(f) for f in unit.files), start=s, resample=b, seed=task_seed,
                              initial=starts[s], scheme="none" if b == 0 else scheme, picks=picks[b],
                              blocks=blocks if (b > 0 and scheme == "blocks") else 0, data_sha256=sha)
                tasks.append(replace(t, spec_hash=_hash({"config": config_hash, **t.to_dict()})))
    return FleetPlan(cfg, units, tuple(tasks), k, bootstrap, blocks, master, tuple(p.name for p in free),
                     model.name, config_hash)


def _rng(master: int, purpose: int, key: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(master, spawn_key=(purpose, key, index)))


def _draw_start(free, rng: np.random.Generator) -> dict[str, float]:
    """Start values inside the bounds; the same rule as the estimator's own multistart draws."""
    out = {}
    for p in free:
        if p.lower >= 0 and p.value > 0:
            a = max(p.lower, p.value / 10) if p.lower > 0 else p.value / 10
            b = min(p.upper, p.value * 10)
            out[p.name] = float(np.exp(rng.uniform(np.log(a), np.log(b))))
        else:
            a = max(p.lower, p.value - 2 * p.typical)
            b = min(p.upper, p.value + 2 * p.typical)
            out[p.name] = float(rng.uniform(a, b))
    return out


def _draw_resample(n: int, rng: np.random.Generator) -> tuple[int, ...]:
    # sorted: the draw is a multiset, and block order does not change the least-squares cost
    return tuple(sorted(int(i) for i in rng.integers(0, n, size=n)))


def _hash(obj: Any) -> str:
    from .reporting.run_folder import jsonable

    text = json.dumps(jsonable(obj), sort_keys=True, default=str, ensure_ascii=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _file_sha256(path: Path) -> str:
    """Hash of a dataset's CSV and sidecar (``missing`` for an absent file: the task then reports it)."""
    h = hashlib.sha256()
    for p in (path, path.with_suffix(".yaml")):
        try:
            h.update(p.read_bytes())
        except OSError:
            h.update(b"missing")
    return h.hexdigest()[:16]


# --- one task (runs on a worker) ------------------------------------------------------------------

def task_config(config: FitConfig, task: FleetTask) -> FitConfig:
    """The fit config of one task: the unit's data (resampled), the start values, one start, no plots."""
    template = config.data.train[0]
    files = [Path(f) for f in task.files]
    est = replace(config.estimation, multistart=1, seed=task.seed)
    if task.scheme == "blocks":
        sources = _block_sources(template, files[0], task, config)
        # Blocks start mid-record, where states the config fixes at their initial values are
        # unknown: every initial state except the "data" ones (first sample of the block) is estimated.
        modes = {k: ("data" if v == "data" else "estimate") for k, v in config.estimation.initial_states.items()}
        modes.setdefault("default", "estimate")
        est = replace(est, initial_states=modes)
    elif task.scheme == "experiments":
        sources = [replace(template, path=files[i], name=f"{files[i].stem}.r{k}") for k, i in enumerate(task.picks)]
    else:
        sources = [replace(template, path=f, name=None) for f in files]  # experiments named by file stem
    params = dict(config.parameters)
    for name, value in task.initial.items():
        params[name] = replace(params.get(name, ParameterConfig()), value=value)
    data = replace(config.data, train=tuple(sources), validation=(), test=())
    report = replace(config.report, folder=None, plots=False)
    return replace(config, name=f"{config.name}-{task.task_id}", parameters=params, data=data, estimation=est,
                   report=report)


def _block_sources(template: DataSource, path: Path, task: FleetTask, config: FitConfig) -> list[DataSource]:
    from .data import read_dataset

    ds = read_dataset(path)
    if template.window != (None, None):
        ds = ds.window(*template.window)
    n = ds.n
    per_block = (n - 1) / task.blocks
    if template.resample is not None:
        per_block *= ds.dt / template.resample
    need = 2 * config.estimation.shooting_interval if config.estimation.method == "multiple_shooting" else 4
    if per_block < need:
        raise ConfigError(f"--blocks: {task.blocks} blocks of {path.name} leave about {per_block:.0f} samples "
                          f"each, fewer than {need} (two shooting intervals); use fewer blocks")
    edges = np.round(np.linspace(0, n - 1, task.blocks + 1)).astype(int)
    return [replace(template, path=path, name=f"{path.stem}.blk{j}.{k}",
                    window=(float(ds.t[edges[j]]), float(ds.t[edges[j + 1]])))
            for k, j in enumerate(task.picks)]


def run_task(config: FitConfig, task: FleetTask) -> dict:
    """Run one task with the pipeline (``run_fit`` into a temporary run folder).

    Never raises for a bad dataset or a failing solver: the returned ``record`` says
    ``converged``, ``failed`` (solver) or ``error`` (with the message); ``files`` maps the run
    folder's relative paths to their bytes, so the client writes them (workers need no access to
    the output folder, only to the config's and the datasets' files).
    """
    from .pipeline import run_fit

    _inject_fault(task.task_id)
    t0 = time.perf_counter()
    record: dict = {**task.to_dict(), "status": "error", "error": None}
    files: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="trms-id-task-") as tmp:
        run_dir = Path(tmp) / "run"
        try:
            outcome = run_fit(task_config(config, task), out=run_dir)
            record.update(_result_fields(outcome))
        except TrmsIdError as exc:  # bad data or config: the user's to fix (exit 2 when every task has one)
            record["error"] = f"{type(exc).__name__}: {exc}"
            record["error_kind"] = "input"
        except Exception as exc:  # a task's crash is that task's result, never the fleet's
            record["error"] = f"{type(exc).__name__}: {exc}"
            record["error_kind"] = "crash"
            record["traceback"] = traceback.format_exc()
        if run_dir.is_dir():
            files = {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in sorted(run_dir.rglob("*"))
                     if p.is_file()}
    if "result.json" in files:
        try:
            rows = json.loads(files["result.json"]).get("parameters", [])
            truth = {r["name"]: r["truth"] for r in rows if r.get("free") and r.get("truth") is not None}
            if truth:
                record["truth"] = truth
        except (ValueError, KeyError, TypeError):
            pass
    record["wall_time"] = time.perf_counter() - t0
    record["worker"] = _worker_name()
    return {"record": record, "files": files}


def _result_fields(outcome) -> dict:
    res = outcome.result
    params = {}
    for e in res.estimates:
        lo, hi = e.interval95 if e.interval95 is not None else (None, None)
        params[e.name] = {"value": e.value, "stderr": e.stderr, "lo95": lo, "hi95": hi, "at_bound": e.at_bound,
                          "initial": e.initial, "unit": e.unit}
    mse: dict[str, list[float]] = {}
    for ex in res.experiments:
        for o, v in ex.mse.items():
            mse.setdefault(o, []).append(v)
    return {"status": "converged" if outcome.success else "failed", "error": None,
            "solver_status": res.status, "message": res.message, "cost": res.cost, "iterations": res.iterations,
            "parameters": params, "mse": {o: float(np.mean(v)) for o, v in mse.items()},
            "identifiable_rank": res.identifiability.rank}


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"local-{os.getpid()}"


def _inject_fault(task_id: str) -> None:
    """Testing hook (see ``FAULT_ENV``): simulate a worker lost while running ``task_id``."""
    spec = os.environ.get(FAULT_ENV, "")
    if not spec.startswith("exit:"):
        return
    target, _, marker = spec[len("exit:"):].partition(":")
    if target != task_id:
        return
    if marker:
        if Path(marker).exists():
            return
        Path(marker).write_text(task_id, encoding="utf-8")
    os._exit(17)


# --- running a fleet --------------------------------------------------------------------------------

@dataclass(frozen=True)
class FleetProgress:
    """One finished task, as reported to the ``progress`` callback."""

    done: int
    total: int
    failed: int
    task_id: str
    status: str
    wall_time: float
    error: str | None


@dataclass
class FleetOutcome:
    """What a fleet run left: the folder, the gathered records and summary, what ran now and what waits."""

    folder: Path
    plan: FleetPlan
    records: list[dict]
    summary: dict
    ran: list[str]
    skipped: list[str]
    pending: list[str]
    scheduler: str
    n_workers: int

    @property
    def complete(self) -> bool:
        """Every task has a finished (converged or solver-failed) result."""
        return not self.pending and self.summary["counts"]["error"] == 0

    @property
    def all_succeeded(self) -> bool:
        """Every unit and resample has at least one converged start, and nothing is left to run."""
        return self.complete and all(u["ok"] for u in self.summary["units"].values()) and all(
            u["bootstrap_converged"] == self.plan.bootstrap for u in self.summary["units"].values())

    @property
    def any_succeeded(self) -> bool:
        return any(u["ok"] for u in self.summary["units"].values())


def run_fleet(plan: FleetPlan, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
              max_tasks: int | None = None, progress: Callable[[FleetProgress], object] | None = None,
              connect_timeout: float | None = None) -> FleetOutcome:
    """Run the plan's unfinished tasks on Dask, writing each result as it arrives; then gather and summarise.

    Parameters
    ----------
    plan : FleetPlan
    out : path
        Output folder. Rerunning into it resumes: tasks with a finished result of the same
        specification are skipped, ``error`` tasks (bad data, lost worker) run again.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``). Without it a local cluster of
        ``workers`` processes (default: one per core, one thread each) is started on 127.0.0.1.
    workers : int, optional
        Local-cluster size; only without ``scheduler``.
    max_tasks : int, optional
        Run at most this many of the unfinished tasks now (the rest stay pending).
    progress : callable, optional
        Called with a :class:`FleetProgress` after every finished task.
    connect_timeout : float, optional
        Seconds to wait for ``scheduler`` (default: Dask's ``distributed.comm.timeouts.connect``).
    """
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers: applies to the local cluster only; a --scheduler brings its own workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers: expected a positive integer, got {workers!r}")
    if max_tasks is not None and (isinstance(max_tasks, bool) or not isinstance(max_tasks, int) or max_tasks < 0):
        raise ConfigError(f"--max-tasks: expected a non-negative integer, got {max_tasks!r}")
    from .reporting.run_folder import run_status

    folder = _prepare_folder(Path(out), plan)
    todo = [t for t in plan.tasks if not _finished(folder, t)]
    todo_ids = {t.task_id for t in todo}
    skipped = [t.task_id for t in plan.tasks if t.task_id not in todo_ids]
    run_now = todo if max_tasks is None else todo[:max_tasks]
    ran: list[str] = []
    address, n_workers = "", 0
    # status.json of the whole fleet: interrupted / error when this call does not return normally
    with run_status(folder) as status:
        try:
            if run_now:
                with _dask_client(scheduler, workers, connect_timeout) as client:
                    address = str(client.scheduler.address)
                    n_workers = len(client.scheduler_info().get("workers", {}))
                    ran = _run_tasks(client, plan, run_now, folder, progress)
        finally:
            records = [r for r in (_read_record(folder, t) for t in plan.tasks) if r is not None]
            summary = summarize(plan, records)
            write_outputs(folder, plan, records, summary)
        pending = [t.task_id for t in plan.tasks if _read_record(folder, t) is None]
        outcome = FleetOutcome(folder, plan, records, summary, ran, skipped, pending, address, n_workers)
        status.finish(*fleet_status(outcome), counts=summary["counts"])
    return outcome


def fleet_status(outcome: "FleetOutcome") -> tuple[str, str]:
    """(status, message) of a fleet run for ``status.json`` (see ``run_folder.STATUSES``).

    ``converged``: every unit and resample has a converged start and nothing is left to run;
    ``error``: nothing converged and every task stopped on a configuration or data error (e.g. only
    corrupt datasets); ``failed``: nothing converged; ``partial``: the rest.
    """
    c = outcome.summary["counts"]
    counts = (f"{c['converged']} of {c['tasks']} tasks converged, {c['failed']} solver failed, "
              f"{c['error']} errors, {c['pending']} not run")
    if outcome.all_succeeded:
        return "converged", counts
    if not outcome.any_succeeded and not outcome.pending:
        errors = [r for r in outcome.records if r.get("status") == "error"]
        if errors and len(errors) == len(outcome.records) and all(r.get("error_kind") == "input" for r in errors):
            return "error", f"every task stopped on a configuration or data error ({counts}); first: {errors[0]['error']}"
        return "failed", counts
    return "partial", counts


@contextmanager
def _dask_client(scheduler: str | None, workers: int | None, timeout: float | None) -> Iterator:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("fit-many needs Dask: pip install 'dask[distributed]'") from None

    if scheduler is not None:
        try:
            client = Client(scheduler, **({} if timeout is None else {"timeout": timeout}))
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler: cannot connect to {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # Processes, one thread each: a fit holds the GIL in Python and CasADi code, so threads would
    # serialise. Localhost only, no dashboard (no bokeh needed).
    # The scheduler's HTTP server (health/metrics routes) still listens: on a free localhost port.
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
                           dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _run_tasks(client, plan: FleetPlan, tasks: Sequence[FleetTask], folder: Path,
               progress: Callable[[FleetProgress], object] | None) -> list[str]:
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]  # a scheduler shared by several runs must never merge our keys with theirs
    # The config goes with every task (it is small) rather than scattered once: scattered data
    # dies with the worker holding it, a task's own arguments are resent when it is rescheduled.
    futures = {client.submit(run_task, plan.config, t, key=f"trms-id-fit-{t.task_id}-{token}", retries=0): t
               for t in tasks}
    ran, failed = [], 0
    for fut in as_completed(futures):
        task = futures[fut]
        try:
            payload = fut.result()
        except Exception as exc:  # the task could not run: lost worker (KilledWorker), cancelled, ...
            payload = {"record": {**task.to_dict(), "status": "error", "error": f"{type(exc).__name__}: {exc}",
                                  "error_kind": "lost", "wall_time": math.nan, "worker": ""}, "files": {}}
        record = payload["record"]
        _write_task(folder, task, record, payload["files"])
        ran.append(task.task_id)
        failed += record["status"] != "converged"
        fut.release()
        if progress is not None:
            progress(FleetProgress(len(ran), len(tasks), failed, task.task_id, record["status"],
                                   float(record.get("wall_time") or math.nan), record.get("error")))
    return ran


# --- the output folder -------------------------------------------------------------------------------

def _prepare_folder(folder: Path, plan: FleetPlan) -> Path:
    from .reporting.run_folder import write_json

    meta = folder / "fleet.json"
    if meta.is_file():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (ValueError, OSError) as exc:
            raise ConfigError(f"--out: {meta} is unreadable ({exc}); use another output folder") from None
        for key, value in plan.fingerprint().items():
            if old.get(key) != value:
                raise ConfigError(f"--out: {folder} holds a fleet run with a different {key.replace('_', ' ')} "
                                  f"({old.get(key)!r}, now {value!r}); resume only with the same config, "
                                  "--seed and --blocks, or use another output folder")
    elif folder.exists() and not folder.is_dir():
        raise ConfigError(f"--out: {folder} exists and is a file, not a folder")
    elif folder.exists() and any(folder.iterdir()):
        raise ConfigError(f"--out: {folder} exists and is not a fit-many folder (no fleet.json); "
                          "use a new or empty folder")
    try:
        (folder / "tasks").mkdir(parents=True, exist_ok=True)
        write_json(meta.with_suffix(".json.tmp"), {})
        meta.with_suffix(".json.tmp").unlink()
    except OSError as exc:
        raise ConfigError(f"--out: cannot create or write the folder {folder}: "
                          f"{exc.strerror or type(exc).__name__}") from None
    write_json(meta, {
        "format": FORMAT, **plan.fingerprint(),
        "config": str(plan.config.path) if plan.config.path else None, "model": plan.model_name,
        "free_parameters": list(plan.free_parameters), "multistart": plan.multistart,
        "bootstrap": plan.bootstrap, "units": [{"name": u.name, "files": [str(f) for f in u.files]}
                                               for u in plan.units],
        "tasks": [t.task_id for t in plan.tasks],
        "updated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    })
    return folder


def _task_dir(folder: Path, task: FleetTask) -> Path:
    return folder / "tasks" / task.task_id


def _read_record(folder: Path, task: FleetTask) -> dict | None:
    """The stored record of this task's current specification, if one was written."""
    path = _task_dir(folder, task) / "task.json"
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("spec_hash") == task.spec_hash else None


def _finished(folder: Path, task: FleetTask) -> bool:
    rec = _read_record(folder, task)
    return rec is not None and rec.get("status") in DONE


def _write_task(folder: Path, task: FleetTask, record: dict, files: Mapping[str, bytes]) -> None:
    """Write one task's run folder, then its task.json (last and atomically: its presence marks the result)."""
    from .reporting.run_folder import jsonable

    tdir = _task_dir(folder, task)
    if tdir.exists():  # a stale or errored earlier attempt of this task: replaced by this one
        shutil.rmtree(tdir)
    tdir.mkdir(parents=True)
    for rel, data in files.items():
        p = tdir / "run" / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    if files:
        record = {**record, "run_folder": "run"}
    tmp = tdir / "task.json.tmp"
    tmp.write_text(json.dumps(jsonable(record), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    os.replace(tmp, tdir / "task.json")


def results_table(plan: FleetPlan, records: Sequence[Mapping]):
    """One row per finished task: identity, status, cost and, per free parameter, value, stderr, interval."""
    import pandas as pd

    outputs = sorted({o for r in records for o in (r.get("mse") or {})})
    rows = []
    for r in records:
        row = {k: r.get(k) for k in ("task_id", "unit", "start", "resample", "seed", "status", "error",
                                     "solver_status", "cost", "iterations", "wall_time", "worker")}
        ps = r.get("parameters") or {}
        for name in plan.free_parameters:
            p = ps.get(name, {})
            row[name] = p.get("value")
            row[f"{name}_stderr"] = p.get("stderr")
            row[f"{name}_lo95"] = p.get("lo95")
            row[f"{name}_hi95"] = p.get("hi95")
            row[f"{name}_at_bound"] = p.get("at_bound")
            row[f"{name}_initial"] = p.get("initial", (r.get("initial") or {}).get(name))
        for o in outputs:
            row[f"mse_{o}"] = (r.get("mse") or {}).get(o)
        rows.append(row)
    return pd.DataFrame(rows)


def write_outputs(folder: Path, plan: FleetPlan, records: Sequence[Mapping], summary: dict) -> list[Path]:
    """results.csv (+ results.parquet when pyarrow is importable), summary.json and report.md."""
    import importlib.util

    from .reporting.run_folder import write_json

    table = results_table(plan, records)
    written = [folder / "results.csv"]
    table.to_csv(written[0], index=False)
    if importlib.util.find_spec("pyarrow") is not None:
        try:
            table.to_parquet(folder / "results.parquet", index=False)
            written.append(folder / "results.parquet")
        except (ImportError, ValueError, TypeError) as exc:  # an optional output never fails the run
            log.warning("results.parquet not written: %s", exc)
    write_json(folder / "summary.json", summary)
    (folder / "report.md").write_text(summary_markdown(summary), encoding="utf-8")
    return written + [folder / "summary.json", folder / "report.md"]


# --- statistics and the summary ------------------------------------------------------------------------

def robust_z(values: Sequence[float]) -> np.ndarray:
    """Modified z-scores 0.6745·(x − median)/MAD (Iglewicz & Hoaglin 1993).

    With MAD = 0 (more than half the values equal) the mean absolute deviation scaled by
    1.253314 stands in for it; if that is 0 too, every score is 0.
    """
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return x
    dev = x - np.median(x)
    mad = float(np.median(np.abs(dev)))
    if mad > 0:
        return 0.6745 * dev / mad
    mean_ad = float(np.mean(np.abs(dev)))
    return dev / (1.253314 * mean_ad) if mean_ad > 0 else np.zeros_like(x)


def _best(records: Sequence[Mapping]) -> Mapping | None:
    ok = [r for r in records if r.get("status") == "converged" and r.get("cost") is not None]
    return min(ok, key=lambda r: r["cost"]) if ok else None


def summarize(plan: FleetPlan, records: Sequence[Mapping]) -> dict:
    """Per-unit parameters with intervals, multistart agreement, bootstrap intervals and fleet statistics."""
    statuses = [r.get("status") for r in records]
    counts = {"tasks": len(plan.tasks), "converged": statuses.count("converged"),
              "failed": statuses.count("failed"), "error": statuses.count("error"),
              "pending": len(plan.tasks) - len(records)}
    by_unit: dict[str, list[Mapping]] = {u.name: [] for u in plan.units}
    for r in records:
        by_unit.setdefault(r["unit"], []).append(r)
    units: dict[str, dict] = {}
    for name, recs in by_unit.items():
        original = [r for r in recs if r["resample"] == 0]
        best = _best(original)
        errors = [r["error"] for r in recs if r.get("status") == "error" and r.get("error")]
        u: dict = {"ok": best is not None, "tasks": len(recs),
                   "converged": sum(r.get("status") == "converged" for r in recs),
                   "error": errors[0] if errors else None,
                   "best_task": best["task_id"] if best else None,
                   "cost": best["cost"] if best else None,
                   "truth": dict(best.get("truth") or {}) if best else {},
                   "parameters": {p: dict(best["parameters"].get(p, {})) for p in plan.free_parameters}
                   if best else {}}
        # failed: every start on the recorded data ran and none converged; pending: some have not run
        u["state"] = "ok" if u["ok"] else ("failed" if len(original) >= plan.multistart else "pending")
        if not u["ok"] and not errors:
            failed = [r for r in original if r.get("status") == "failed"]
            u["error"] = (f"solver failed from every start ({failed[0].get('solver_status')})" if failed
                          else "not run yet")
        u["multistart"] = _multistart_summary(original) if plan.multistart > 1 else None
        boot = {}
        for b in range(1, plan.bootstrap + 1):
            rb = _best([r for r in recs if r["resample"] == b])
            if rb is not None:
                boot[b] = rb
        u["bootstrap_converged"] = len(boot)
        u["bootstrap"] = None
        if plan.bootstrap > 0:
            u["bootstrap"] = {}
            for p in plan.free_parameters:
                v = np.array([r["parameters"][p]["value"] for r in boot.values() if p in r["parameters"]], float)
                u["bootstrap"][p] = ({"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1))
                                      if v.size > 1 else None,
                                      "lo95": float(np.percentile(v, 2.5)), "hi95": float(np.percentile(v, 97.5))}
                                     if v.size else {"n": 0})
        units[name] = u
    fleet: dict[str, dict] = {}
    ok_units = [n for n, u in units.items() if u["ok"]]
    for p in plan.free_parameters:
        names = [n for n in ok_units if units[n]["parameters"].get(p, {}).get("value") is not None]
        v = np.array([units[n]["parameters"][p]["value"] for n in names], float)
        if v.size == 0:
            fleet[p] = {"n": 0}
            continue
        z = robust_z(v) if v.size >= 3 else np.zeros(v.size)
        med = float(np.median(v))
        fleet[p] = {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else None,
                    "median": med, "mad": float(np.median(np.abs(v - med))), "min": float(v.min()),
                    "max": float(v.max()), "z": {n: float(x) for n, x in zip(names, z)},
                    "outliers": [n for n, x in zip(names, z) if abs(x) > OUTLIER_Z]}
    return {"format": FORMAT, "model": plan.model_name, "config": str(plan.config.path) if plan.config.path else None,
            "master_seed": plan.master_seed, "multistart": plan.multistart, "bootstrap": plan.bootstrap,
            "blocks": plan.blocks, "free_parameters": list(plan.free_parameters), "counts": counts,
            "units": units, "fleet": fleet, "outlier_z": OUTLIER_Z, "multistart_rtol": MULTISTART_RTOL}


def _multistart_summary(records: Sequence[Mapping]) -> dict:
    """Did the starts of one unit (on its recorded data) reach the same minimum?"""
    costs = np.array([r["cost"] for r in records if r.get("status") == "converged" and r.get("cost") is not None],
                     float)
    out: dict = {"starts": len(records), "converged": int(costs.size)}
    if costs.size == 0:
        return {**out, "agree": False}
    best, worst = float(costs.min()), float(costs.max())
    within = int(np.sum(costs - best <= MULTISTART_RTOL * max(abs(best), 1e-300)))
    return {**out, "best_cost": best, "worst_cost": worst,
            "spread": (worst - best) / abs(best) if best != 0 else (worst - best), "same_minimum": within,
            "agree": within == len(records)}


def _num(v, digits: int = 5) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}g}"


def _interval(lo, hi) -> str:
    return "–" if lo is None or hi is None else f"[{_num(lo)}, {_num(hi)}]"


def summary_markdown(summary: Mapping) -> str:
    """The fleet report: counts, failures, per-unit parameters, fleet statistics, multistart, bootstrap."""
    from .reporting.tables import markdown_table

    c = summary["counts"]
    units = summary["units"]
    lines = [f"# Fleet fit of {summary['model']}", "",
             f"Config: `{summary['config']}`; master seed {summary['master_seed']}; "
             f"{len(units)} units × {summary['multistart']} start(s) × (1 + {summary['bootstrap']} bootstrap "
             f"resample(s)) = {c['tasks']} tasks.", "",
             f"Tasks: {c['converged']} converged, {c['failed']} solver failed, {c['error']} errors, "
             f"{c['pending']} not run.", ""]
    bad = [(n, u["error"]) for n, u in units.items() if not u["ok"] or u["error"]]
    label = {"ok": "ok (some tasks failed)", "failed": "FAILED", "pending": "not run yet"}
    if bad:
        lines += ["## Failed units and tasks", "",
                  markdown_table(["unit", "status", "error"],
                                 [(n, label[units[n]["state"]],
                                   str(e).replace("|", "\\|").splitlines()[0] if e else "")
                                  for n, e in bad]), ""]
    fleet = summary["fleet"]
    boot = summary["bootstrap"] > 0
    lines += ["## Parameters per unit", "",
              "Best converged start on the recorded data; Gauss–Newton 95 % interval"
              + ("; bootstrap 95 % percentile interval of the resamples" if boot else "")
              + f"; robust z-score across the fleet (outlier: |z| > {summary['outlier_z']:g}).", ""]
    for p in summary["free_parameters"]:
        unit_name = next((u["parameters"][p].get("unit") for u in units.values() if u["ok"]
                          and u["parameters"].get(p)), "")
        lines += [f"### {p} [{unit_name}]", ""]
        has_truth = any(p in u.get("truth", {}) for u in units.values())
        header = ["unit", "value"] + (["truth"] if has_truth else []) + ["stderr", "GN 95 %"]
        header += ["bootstrap 95 %", "bootstrap std", "n boot"] if boot else []
        header += ["z", "outlier"]
        rows = []
        z = fleet.get(p, {}).get("z", {})
        outl = set(fleet.get(p, {}).get("outliers", []))
        for n, u in units.items():
            if not u["ok"]:
                rows.append([n, label[u["state"]]] + [""] * (len(header) - 2))
                continue
            e = u["parameters"].get(p, {})
            row = [n, _num(e.get("value"))] + ([_num(u["truth"].get(p))] if has_truth else [])
            row += [_num(e.get("stderr"), 3), _interval(e.get("lo95"), e.get("hi95"))]
            if boot:
                bp = (u["bootstrap"] or {}).get(p, {})
                row += [_interval(bp.get("lo95"), bp.get("hi95")), _num(bp.get("std"), 3), bp.get("n", 0)]
            row += [_num(z.get(n), 3), "**yes**" if n in outl else ""]
            rows.append(row)
        lines += [markdown_table(header, rows), ""]
    lines += ["## Fleet statistics", "", "Over the units that converged (best start, recorded data).", ""]
    rows = []
    for p in summary["free_parameters"]:
        f = fleet.get(p, {})
        if not f.get("n"):
            rows.append([p, 0] + ["–"] * 6 + [""])
            continue
        rows.append([p, f["n"], _num(f["mean"]), _num(f["std"], 3), _num(f["median"]), _num(f["mad"], 3),
                     _num(f["min"]), _num(f["max"]), ", ".join(f["outliers"]) or "none"])
    lines += [markdown_table(["parameter", "units", "mean", "std", "median", "MAD", "min", "max", "outliers"],
                             rows), ""]
    if summary["multistart"] > 1:
        lines += ["## Multistart", "",
                  f"Starts at the same minimum: cost within {summary['multistart_rtol']:g} (relative) of the best.",
                  ""]
        rows = []
        for n, u in units.items():
            m = u.get("multistart") or {}
            rows.append([n, m.get("starts", 0), m.get("converged", 0), _num(m.get("best_cost"), 8),
                         _num(m.get("worst_cost"), 8), _num(m.get("spread"), 3), m.get("same_minimum", 0),
                         "yes" if m.get("agree") else "**no**"])
        lines += [markdown_table(["unit", "starts", "converged", "best cost", "worst cost", "relative spread",
                                  "same minimum", "agree"], rows), ""]
    return "\n".join(lines)


# --- a synthetic fleet (demo, tests, benchmark) ---------------------------------------------------------

def synthetic_gyro_fleet(folder: str | Path, n_units: int, seed: int = 0, duration: float = 4.0,
                         dt: float = 0.002, axes: str = "x", sigma: float = 0.002) -> list[Path]:
    """Write ``n_units`` canonical datasets of ``gyro.output`` gyros with distinct true parameters.

    Each unit draws its scale-factor error (±3 %), bias (±0.02 rad/s) and bandwidth time constant
    (1/(2π·25 Hz) … 1/(2π·10 Hz), the 10 and 20 Hz low-pass settings of consumer parts and between)
    per axis from ``np.random.default_rng(seed)``; the reference rate is a 0.1–20 Hz multisine of
    1 rad/s amplitude (an excitation chosen for identifiability, not taken from a paper), the
    measured rate gets white noise of ``sigma`` rad/s. The truth is recorded in each dataset's
    sidecar (``meta.true_parameters``).

    The bandwidths keep dt/τ ≤ 0.32 at the default 2 ms step: RK4's one-step pole
    1 − z + z²/2 − z³/6 + z⁴/24 (z = dt/τ) is not monotonic (minimum near z = 1.6), so beyond it a
    second, smaller τ gives the same discrete-time model and the fit cannot tell them apart.

    Returns
    -------
    list of Path
        The CSV files ``unit_00.csv``, ``unit_01.csv``, ...
    """
    from .data import write_dataset
    from .models.registry import build_model
    from .data.synthetic import make_synthetic

    if isinstance(n_units, bool) or not isinstance(n_units, int) or n_units < 1:
        raise ConfigError(f"n_units: expected a positive integer, got {n_units!r}")
    model = build_model("gyro.output", options={"axes": axes})
    rng = np.random.default_rng(seed)
    rates = [n for n in model.input_names]
    paths = []
    for k in range(n_units):
        truth = {}
        for a in axes:
            truth[f"sf_{a}"] = float(rng.uniform(-0.03, 0.03))
            truth[f"bias_{a}"] = float(rng.uniform(-0.02, 0.02))
            truth[f"tau_{a}"] = float(1.0 / (2 * math.pi * rng.uniform(10.0, 25.0)))
        inputs = {r: {"type": "multisine", "amplitude": 1.0, "band": [0.1, 20.0], "period": 2.0, "seed": j}
                  for j, r in enumerate(rates)}
        noise = {o: {"sigma": sigma} for o in model.output_names}
        ds = make_synthetic(model, inputs=inputs, true_params=truth, noise=noise, seed=seed * 1000 + k,
                            duration=duration, dt=dt, name=f"unit_{k:02d}")
        paths.append(write_dataset(ds, Path(folder)))
    return paths
