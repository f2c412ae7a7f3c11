"""``trms-id discover``: what it prints; the work is in ``analysis.discovery``."""

from __future__ import annotations

import sys
from pathlib import Path


def _print(*args) -> None:
    print(*args, file=sys.stdout)


def run_discover(config, out: Path | None = None, *, options=None, initial_additions=()):
    """Config → nominal model, data splits → :func:`~trms_id.analysis.discovery.discover` → run folder.

    ``initial_additions``: effects found by an earlier run (names or (name, shape) pairs), re-tested after
    each new acceptance (discovery.md §1.8). Returns ``(folder, DiscoveryResult)``.
    """
    from ..analysis.discovery import DiscoveryOptions, ModelSpec, discover
    from ..config import load_config
    from ..models.registry import load_system_file
    from ..pipeline import apply_parameter_config, estimation_options, load_data, model_from_config, resolved_config
    from ..reporting.discovery_report import write_discovery
    from ..reporting.run_folder import create_run_folder, write_status, write_yaml

    cfg = load_config(config)
    model = model_from_config(cfg.model)
    params = apply_parameter_config(model.parameters, cfg.parameters, model.name)
    loaded = load_data(cfg, model)
    est = estimation_options(cfg)
    system = load_system_file(cfg.model.file) if cfg.model.file is not None else cfg.model.name
    spec = ModelSpec(system, dict(cfg.model.terms or {}), tuple(dict(a) for a in (cfg.model.add or ())),
                     dict(cfg.model.options or {}))
    folder = create_run_folder(out or (cfg.report.folder and Path(str(cfg.report.folder) + "-discover"))
                               or Path.cwd() / "runs" / f"{cfg.name}-discover")
    write_yaml(folder / "config.resolved.yaml", resolved_config(cfg, model, params))
    write_status(folder, "running")
    try:
        res = discover(spec, params, loaded.experiments, est, options or DiscoveryOptions(),
                       initial_additions=initial_additions)
    except Exception as exc:
        write_status(folder, "error", f"{type(exc).__name__}: {exc}")
        raise
    augmented = resolved_config(cfg, res.final_model, res.final_result.parameters)
    augmented["name"] = f"{cfg.name}-augmented"
    augmented["model"]["add"] = [dict(a) for a in res.final_spec.add]
    augmented["description"] = (f"{cfg.name} with the effects accepted by trms-id discover: "
                                f"{', '.join(res.found) or 'none'}")
    write_discovery(folder, res, augmented_config=augmented, title=f"Discovery — {cfg.name}",
                    plots=bool(getattr(cfg.report, "plots", True)))
    write_status(folder, "converged", f"verdict {res.verdict}")
    return folder, res


def cmd_discover(args) -> int:
    from ..analysis.discovery import DiscoveryOptions

    opts = DiscoveryOptions(max_additions=args.max_additions, top_k=args.top_k,
                            library=tuple(args.library) if args.library else None)
    folder, res = run_discover(args.config, Path(args.out) if args.out else None, options=opts,
                               initial_additions=tuple(args.previous or ()))
    _print(f"verdict: {res.verdict}" + (f" ({', '.join(res.found)})" if res.found else "")
           + (f" ({', '.join(res.ambiguous)}; separate with: {res.separating})" if res.ambiguous else ""))
    for d in res.dropped:
        _print(f"  dropped {d.name} (earlier addition no longer significant: {'; '.join(d.reasons)})")
    for split in ("train", "validation", "test"):
        b, a = res.before.mse(split), res.after.mse(split)
        if b:
            _print(f"  {split:<10} MSE before " + ", ".join(f"{o}={v:.4g}" for o, v in b.items())
                   + "   after " + ", ".join(f"{o}={v:.4g}" for o, v in a.items()))
    if res.iterations and res.iterations[0].candidates:
        _print("  top candidates: " + ", ".join(
            f"{c.effect.name} (score={c.score:.4g})" if c.ranked_by == "output score"
            else f"{c.effect.name} (force R²={c.partial_r2:.3f})" for c in res.iterations[0].candidates[:5]))
    _print(f"run folder: {folder}")
    return 0 if res.final_result.success else 1
