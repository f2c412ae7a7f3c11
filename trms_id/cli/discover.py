"""``trms-id discover``: what it prints; the work is in :mod:`trms_id.discovery`.

Exit code of ``discover``: the verdict's (:mod:`trms_id.discovery.verdicts`): 0 for a completed analysis
(found, ambiguous, nothing_missing, unexplained, no_candidates), 1 when the nominal fit or every refit failed
(nominal_failed, failed), 2 for bad configuration or data (nothing run).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path


def _print(*args) -> None:
    print(*args, file=sys.stdout)


def previous_additions(items) -> tuple:
    """``--previous`` items as :func:`~trms_id.discovery.discover`'s ``initial_additions``.

    Each item is an effect name (``T1h``: the term's own default shape), a name with its shape (``delay@u:delay=0.06``,
    ``T1h:width=0.01``; values are numbers or text), or an earlier discover run: its folder or its
    ``discovery.json``, whose accepted effects come with the shapes they were accepted at. A name alone would
    lose that shape — a Coulomb width or a delay's grid point the data chose, another effect in their eyes.
    """
    import json

    import yaml

    from ..errors import ConfigError

    out: list = []
    for item in map(str, items):
        path = Path(item)
        if path.is_dir() or path.suffix == ".json" or "/" in item or "\\" in item:
            doc = path / "discovery.json" if path.is_dir() else path
            try:
                d = json.loads(doc.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise ConfigError(f"--previous {item}: not an earlier discover run (no readable discovery.json: "
                                  f"{exc})") from None
            accepted = d.get("accepted") if isinstance(d, dict) else None
            if not isinstance(accepted, list) or not all(isinstance(a, dict) and isinstance(a.get("name"), str)
                                                         for a in accepted):
                raise ConfigError(f"--previous {item}: {doc} has no 'accepted' list of named effects (is it a "
                                  "discover run?)")
            for a in accepted:
                shape = dict(a.get("shape") or {})
                out.append((a["name"], shape) if shape else a["name"])
            continue
        name, sep, rest = item.partition(":")
        if not sep:
            out.append(name)
            continue
        shape = {}
        for pair in filter(None, rest.split(",")):
            key, eq, raw = pair.partition("=")
            if not eq or not key:
                raise ConfigError(f"--previous {item}: expected NAME:KEY=VALUE[,KEY=VALUE], got {pair!r}")
            try:  # a number (1e-3 included, which YAML 1.1 reads as text), else as YAML: true/false or text
                shape[key] = float(raw)
            except ValueError:
                try:
                    shape[key] = yaml.safe_load(raw)
                except yaml.YAMLError:
                    shape[key] = raw
        out.append((name, shape))
    return tuple(out)


def run_discover(config, out: Path | None = None, *, options=None, overrides=None, initial_additions=()):
    """Config → nominal model, data splits → :func:`~trms_id.discovery.discover` → run folder.

    ``initial_additions``: effects found by an earlier run (names or (name, shape) pairs), re-tested after
    each new acceptance (discovery.md §1.8). Returns ``(folder, DiscoveryResult)``. The run folder always ends
    with a final status: ``converged`` (the loop completed; the verdict is in the message), ``failed`` (the
    nominal fit or every refit failed) or ``error`` (an unexpected exception, re-raised after it is written).
    """
    from ..config import load_config
    from ..discovery import DiscoveryOptions, ModelSpec
    from ..discovery.loop import prepare_discovery, run_discovery
    from ..models.registry import load_system_file
    from ..pipeline import (apply_parameter_config, check_data_support, estimation_options, load_data,
                            model_from_config, resolved_config)
    from ..reporting.discovery_report import write_discovery
    from ..reporting.run_folder import create_run_folder, run_status, write_yaml

    cfg = load_config(config)
    if options is None:
        # the config's discovery section, then the command line's options (``overrides``) over it
        options = DiscoveryOptions.from_mapping({**cfg.discovery, **dict(overrides or {})}, "discovery")
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    loaded = load_data(cfg, model)
    check_data_support(cfg, model, params, loaded)
    est = estimation_options(cfg)
    system = load_system_file(cfg.model.file) if cfg.model.file is not None else cfg.model.name
    spec = ModelSpec(system, dict(cfg.model.terms or {}), tuple(dict(a) for a in (cfg.model.add or ())),
                     dict(cfg.model.options or {}), tuple(dict(e) for e in (cfg.model.effects or ())),
                     str(cfg.model.file) if cfg.model.file is not None else None)
    # every check discover makes before fitting (validation data, effect names, candidates) comes before the
    # run folder: a request that cannot run writes nothing
    prepared = prepare_discovery(spec, params, loaded.experiments, est, options,
                                 initial_additions=initial_additions, candidates=tuple(cfg.model.candidates or ()))
    folder = create_run_folder(out or (cfg.report.folder and Path(str(cfg.report.folder) + "-discover"))
                               or Path.cwd() / "runs" / f"{cfg.name}-discover")
    write_yaml(folder / "config.resolved.yaml", resolved_config(cfg, model, params))
    from ..discovery.verdicts import plain

    # every way out leaves a final status: interrupted (Ctrl-C, SIGTERM), error, or the verdict's
    with run_status(folder) as status:
        res = run_discovery(prepared)
        augmented = resolved_config(cfg, res.final_model, res.final_result.parameters) \
            if res.final_result is not None else resolved_config(cfg, model, params)
        augmented["name"] = f"{cfg.name}-augmented"
        if res.substeps is not None and res.substeps != est.integrator.substeps:
            # the step the run needed (its nominal followed a coarser one): a fit of this config must use it too
            augmented["estimation"]["integrator"]["substeps"] = res.substeps
        augmented["model"]["add"] = [dict(a) for a in res.final_spec.add]
        if res.final_spec.effects:
            augmented["model"]["effects"] = [dict(e) for e in res.final_spec.effects]
        augmented["description"] = (f"{cfg.name} with the effects accepted by trms-id discover: "
                                    f"{', '.join(res.found) or 'none'}")
        write_discovery(folder, res, augmented_config=augmented, title=f"Discovery — {cfg.name}",
                        plots=bool(getattr(cfg.report, "plots", True)))
        for msg in final_fit_problems(res):
            status.warn(msg)
        status.finish("converged" if res.exit_code == 0 else "failed",
                      f"verdict {res.verdict}: {plain(res.headline)}")
    return folder, res


def final_fit_problems(res) -> list[str]:
    """What the final model's fit must not be trusted for (its diagnostics' problems: undetermined parameter
    combinations, an output no better than its mean, ...): a verdict of discover does not make them go away,
    so they go into status.json's warnings and the terminal (they were in report.md only)."""
    diag = getattr(res.final_result, "diagnostics", None) if res.final_result is not None else None
    return [f"final model's fit: {m}" for m in (diag.problems if diag is not None else ())]


def _show_progress(enabled: bool) -> None:
    """The loop's progress lines (``trms_id.discovery.progress``) on stderr while discover runs (unless
    ``--quiet``), with the time since the start: a helicopter run takes minutes, and its steps show where the
    time goes."""
    import logging
    import sys
    import time

    t0 = time.perf_counter()

    class _Stderr(logging.Handler):
        def emit(self, record):  # sys.stderr at the time of the line (a test or a pipe may have replaced it)
            print(f"  [{time.perf_counter() - t0:6.1f} s] {record.getMessage()}", file=sys.stderr, flush=True)

    logger = logging.getLogger("trms_id.discovery.progress")
    for h in [h for h in logger.handlers if getattr(h, "_trms_progress", False)]:
        logger.removeHandler(h)
    logger.propagate = False
    logger.setLevel(logging.INFO if enabled else logging.WARNING)
    if enabled:
        handler = _Stderr()
        handler._trms_progress = True  # type: ignore[attr-defined]
        logger.addHandler(handler)


def cmd_discover(args) -> int:
    from ..discovery.verdicts import plain
    from ..errors import TrmsIdError

    # the options given on the command line override the config's discovery section
    given = {"max_additions": args.max_additions, "top_k": args.top_k, "workers": getattr(args, "workers", None),
             "library": tuple(args.library) if args.library else None}
    overrides = {k: v for k, v in given.items() if v is not None}
    _show_progress(not args.quiet)
    try:
        folder, res = run_discover(args.config, Path(args.out) if args.out else None, overrides=overrides,
                                   initial_additions=previous_additions(args.previous or ()))
    except TrmsIdError as exc:
        # a bad value given as a flag is named as the flag, not as the config key it overrides
        text = str(exc)
        flag = next((k for k in overrides if text.startswith(f"discovery.{k}:")), None)
        if flag is None:
            raise
        raise type(exc)(f"--{flag.replace('_', '-')}" + text[len(f"discovery.{flag}"):]) from None
    _print(f"verdict: {res.verdict} — {plain(res.headline)}")
    for s in res.steps:
        if s.status != "ok":
            _print(f"  step {s.step} {s.status}: {s.reason}")
    if res.step_note and res.verdict != "nominal_failed":
        _print(f"  integration step: {res.step_note}")
    for note in res.improvements:
        _print(f"  the nominal improved: {note}")
    for note in res.rule_failures:
        _print(f"  rule failure: {note}")
    for d in res.dropped:
        _print(f"  dropped {d.name} (earlier addition no longer significant: {'; '.join(d.reasons)})")
    for split in ("train", "validation", "test"):
        b = res.before.mse(split) if res.before is not None else {}
        a = res.after.mse(split) if res.after is not None else {}
        if b:
            _print(f"  {split:<10} MSE before " + ", ".join(f"{o}={v:.4g}" for o, v in b.items())
                   + "   after " + ", ".join(f"{o}={v:.4g}" for o, v in a.items()))
    for msg in final_fit_problems(res):
        _print(f"  warning: {msg}")
    if res.at_bounds:
        _print("  nominal parameters at bounds: " + ", ".join(f"{b['name']} ({b['bound']})" for b in res.at_bounds))
    if res.first_ranking:
        # no force R² either because the residual-force step failed (every candidate) or because the effect
        # acts in an equation no force is extracted for
        no_force = ("none (no residual force: its step failed)"
                    if res.first_ranked_iteration is not None and res.first_ranked_iteration.force is None
                    else "none: acts in no extracted equation")
        _print("  top candidates: " + ", ".join(
            f"{c.effect.name} (score={c.score:.4g}, force R²="
            f"{f'{c.partial_r2:.3f}' if math.isfinite(c.partial_r2) else no_force})"
            for c in res.first_ranking[:5]))
    _print(f"  wall time {res.wall_time:.1f} s = {res.speed_ratio:.2f} × the nominal fit")
    _print(f"run folder: {folder}")
    return res.exit_code
