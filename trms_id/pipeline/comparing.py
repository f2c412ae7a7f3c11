"""Fitted run folders evaluated on the same data (``trms-id compare``)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..config import DataSource, FitConfig
from ..errors import ConfigError, ModelError
from ..models.base import Model
from ..params import ParameterSet
from .model_setup import model_from_config, apply_parameter_config, per_experiment_names, estimation_options
from .loading import LoadedData, load_data
from .fitting import evaluate


@dataclass
class FittedRun:
    folder: Path
    config: FitConfig
    model: Model
    parameters: ParameterSet


def load_run(folder: str | Path) -> FittedRun:
    """A run folder's model with its fitted parameter values (from config.resolved.yaml and result.json)."""
    import json

    from ..config import parse_config
    import yaml

    folder = Path(folder)
    cfg_path, res_path = folder / "config.resolved.yaml", folder / "result.json"
    for p in (cfg_path, res_path):
        if not p.is_file():
            raise ConfigError(f"{folder}: not a finished run folder ({p.name} missing)")
    try:
        raw = yaml.safe_load(cfg_path.read_text(encoding="utf-8"))
        result = json.loads(res_path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{folder}: unreadable run files: {exc}") from None
    cfg = parse_config(raw, cfg_path)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    values = {r["name"]: r["value"] for r in result.get("parameters", []) if r.get("value") is not None}
    try:
        params = params.with_values(values)
    except ModelError as exc:
        raise ConfigError(f"{res_path}: {exc}") from None
    return FittedRun(folder, cfg, model, params)


def compare_runs(folders: Sequence[str | Path], data_files: Sequence[str | Path] | None = None,
                 labels: Sequence[str] | None = None, import_spec: Mapping | None = None) -> tuple[dict, dict]:
    """Free-run MSE of each fitted run on the same data.

    Each run is labelled with its config ``name`` (``labels`` overrides); runs whose config names
    coincide are told apart by their run folder names. ``data_files`` may be canonical datasets or raw
    recordings; a raw one is imported with ``import_spec`` (a config entry's ``import:`` keys; default:
    detect everything), exactly as a config entry pointing at it would be. Returns ``(table, details)`` where
    ``table[label][output]`` is the MSE averaged over the evaluation experiments and
    ``details[label][experiment][output]`` the per-experiment metrics.
    """
    runs = [load_run(f) for f in folders]
    if labels and len(labels) != len(runs):
        raise ConfigError(f"--labels: {len(labels)} labels for {len(runs)} runs")
    if labels and len(set(labels)) != len(labels):
        dup = next(x for x in labels if list(labels).count(x) > 1)
        raise ConfigError(f"--labels: label {dup!r} is given twice")
    names = list(labels) if labels else run_labels(runs)
    table: dict = {}
    details: dict = {}
    for label, run in zip(names, runs):
        # Same integrator and weights as the run's own fit, so the comparison re-simulates what was fitted.
        opts = estimation_options(run.config)
        per = per_experiment_names(run.parameters, run.config.parameters)
        if data_files:
            sources = tuple(_data_source(f, import_spec) for f in data_files)
        else:
            splits = run.config.data
            sources = splits.validation + splits.test or splits.train
        if not data_files and any(s.continue_from for s in sources):
            # held-out records that continue a training record: simulate the training records from their
            # fitted initial states (result.json) to reach the states the held-out ones start from
            loaded = load_data(run.config, run.model)
            ev = evaluate(run.model, run.parameters, loaded, _FittedStates(run.folder, loaded), opts.integrator,
                          opts, per)
            recs = {**ev["validation"], **ev["test"]} or ev["train"]
        else:
            cfg = replace(run.config, data=replace(run.config.data, train=tuple(replace(s, continue_from=None)
                                                                                 for s in sources),
                                                   validation=(), test=()))
            loaded = load_data(cfg, run.model)
            ev = evaluate(run.model, run.parameters,
                          LoadedData(loaded.datasets, {"test": loaded.experiments["train"]}), None,
                          opts.integrator, opts, per)
            recs = ev["test"]
        mse: dict[str, list[float]] = {}
        details[label] = {}
        for name, rec in recs.items():
            details[label][name] = rec["metrics"]
            for o, m in rec["metrics"].items():
                mse.setdefault(o, []).append(m["mse"])
        table[label] = {o: float(np.mean(v)) for o, v in mse.items()}
    return table, details


def _data_source(file: str | Path, import_spec: Mapping | None) -> DataSource:
    """A comparison file as a config entry: canonical as it is, raw through the importer."""
    from ..data import is_canonical
    from ..data.importer import parse_import_spec

    path = Path(file).resolve()
    if not path.is_file():
        raise ConfigError(f"--data: {file} does not exist")
    if is_canonical(path):
        if import_spec:
            raise ConfigError(f"--import-spec: {file} is a canonical dataset, which is read as it is")
        return DataSource(path=path)
    raw = dict(import_spec or {})
    return DataSource(path=path, import_spec=parse_import_spec(raw, "--import-spec"), import_raw=raw)


class _FittedStates:
    """The training initial states of a finished run (result.json), shaped like an EstimationResult for
    :func:`evaluate`: each training experiment is re-simulated from its fitted initial state."""

    def __init__(self, folder: Path, loaded: LoadedData) -> None:
        import json
        from types import SimpleNamespace

        doc = json.loads((Path(folder) / "result.json").read_text(encoding="utf-8"))
        states = doc.get("initial_states") or {}
        self.experiments = [SimpleNamespace(name=e.name, x0=states[e.name], free_run=None, parameters={})
                            for e in loaded.experiments.get("train", []) if e.name in states]


def run_labels(runs: Sequence[FittedRun]) -> list[str]:
    """One label per run: its config name; runs sharing a name are told apart by their run folder."""
    names = [r.config.name for r in runs]
    out = []
    for r, n in zip(runs, names):
        out.append(f"{n} ({r.folder.name})" if names.count(n) > 1 and r.folder.name != n else n)
    return _unique_labels(out)


def _unique_labels(names: list[str]) -> list[str]:
    out = []
    for n in names:
        k, label = 1, n
        while label in out:
            k += 1
            label = f"{n} ({k})"
        out.append(label)
    return out
