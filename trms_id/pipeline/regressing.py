"""Refit reference configs and compare with their golden files (``trms-id regress``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence


from ..config import load_config
from ..errors import ConfigError
from .fitting import run_fit


@dataclass
class RegressOutcome:
    name: str
    report: object | None  # RegressionReport when compared
    diff: str = ""  # golden-file diff when updated
    golden_path: Path | None = None


def run_regress(configs: Sequence[str | Path], golden_dir: Path, work_dir: Path, update: bool = False,
                progress: Callable | None = None) -> list[RegressOutcome]:
    """Refit each config and compare with (or, with ``update``, rewrite) its golden file.

    With no configs, every golden file in ``golden_dir`` is checked with the config it records.
    """
    import json
    import os

    from ..regression import compare_to_golden, golden_from_result, write_golden

    golden_dir = Path(golden_dir)
    if not configs:
        files = sorted(golden_dir.glob("*.json"))
        if not files:
            raise ConfigError(f"regress: no golden files in {golden_dir}; name configs to create them with --update")
        configs = []
        for f in files:
            try:
                configs.append((golden_dir / json.loads(f.read_text(encoding="utf-8"))["config"]).resolve())
            except (KeyError, json.JSONDecodeError) as exc:
                raise ConfigError(f"{f}: not a golden file ({exc})") from None
    # Every config and golden file is checked before the first (long) refit.
    loaded_configs = [(cfg_path, load_config(cfg_path)) for cfg_path in configs]
    if not update:
        for cfg_path, cfg in loaded_configs:
            if not (golden_dir / f"{cfg.name}.json").is_file():
                raise ConfigError(f"regress: no golden file {golden_dir / (cfg.name + '.json')} for {cfg_path}; "
                                  "create it with --update")
    outcomes = []
    for cfg_path, cfg in loaded_configs:
        golden_path = golden_dir / f"{cfg.name}.json"
        fit = run_fit(cfg, out=Path(work_dir) / cfg.name, progress=progress)
        doc = json.loads((fit.folder / "result.json").read_text(encoding="utf-8"))
        rel = Path(os.path.relpath(Path(cfg_path).resolve(), golden_dir.resolve())).as_posix()
        if update:
            old_tol = None
            if golden_path.is_file():
                old_tol = json.loads(golden_path.read_text(encoding="utf-8")).get("tolerance")
            diff = write_golden(golden_path, golden_from_result(cfg.name, rel, doc, old_tol))
            outcomes.append(RegressOutcome(cfg.name, None, diff, golden_path))
            continue
        golden = json.loads(golden_path.read_text(encoding="utf-8"))
        outcomes.append(RegressOutcome(cfg.name, compare_to_golden(golden, doc), "", golden_path))
    return outcomes
