"""What each command shows on the terminal; the work itself is done by ``pipeline`` and the library."""

from __future__ import annotations

import json
import math
import sys

from ..models.registry import build_model, system_names


def _print(*args) -> None:
    print(*args, file=sys.stdout)


def _bound(v: float) -> str:
    return f"{v:g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def _pairs(items, flag: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            from ..errors import ConfigError

            raise ConfigError(f"{flag} {item!r}: expected {'SLOT=KIND' if flag == '--term' else 'KEY=VALUE'}")
        out[key.strip()] = value.strip()
    return out


def _term_choices(system, raw: dict[str, str]) -> dict:
    """``--term SLOT=KIND`` → a terms mapping; an unknown slot or kind names the allowed values."""
    from ..errors import ConfigError, ModelError
    from ..models.terms import make_term

    terms = {}
    for slot, kind in raw.items():
        if slot not in system.slots:
            raise ConfigError(f"--term {slot}={kind}: model {system.name} has no slot {slot!r} "
                              f"(slots: {', '.join(system.slots) or 'none'})")
        spec = "off" if kind == "off" else kind
        try:
            make_term(system.slots[slot].family, spec, f"--term {slot}")
        except ModelError as exc:
            raise ConfigError(str(exc)) from None
        terms[slot] = spec
    return terms


def _options(raw: dict[str, str]) -> dict:
    import yaml

    return {k: yaml.safe_load(v) for k, v in raw.items()}


def cmd_models(args) -> int:
    from ..models.registry import get_system, load_model_source
    from ..models.roles import roles

    terms_raw = _pairs(getattr(args, "term", []) or [], "--term")
    options = _options(_pairs(getattr(args, "option", []) or [], "--option"))
    if (terms_raw or options) and not args.name:
        from ..errors import ConfigError

        raise ConfigError("--term/--option need a model: trms-id models NAME --term SLOT=KIND")
    systems = [load_model_source(args.name)] if args.name else [get_system(n) for n in system_names()]
    described = []
    for system in systems:
        terms = _term_choices(system, terms_raw)
        model = build_model(system, terms=terms, options=options)
        d = model.describe()
        d["slots"] = {name: {"family": s.family, "default": s.default, "description": s.description}
                      for name, s in system.slots.items()}
        d["roles"] = roles(model).to_dict()
        if terms:
            default = set(build_model(system, options=options).parameters.names)
            d["brought_by_terms"] = [p.name for p in model.parameters if p.name not in default]
        if getattr(args, "effects", False):
            from ..effects import library_for
            from ..models.registry import ModelSpec

            lib = library_for(model, ModelSpec(system, terms, (), options))
            d["effects"] = [{"name": e.name, "title": e.title, "where": e.where, "acts_on": e.acts_on,
                             "shapes": len(e.shapes()), "decoy": e.decoy, "entry": e.spec(e.shapes()[0])}
                            for e in lib]
        described.append((d, roles(model)))
    if args.json:
        _print(json.dumps([d for d, _ in described], indent=2, ensure_ascii=False))
        return 0
    for d, r in described:
        _print(f"{d['name']}: {d['description']}")
        for group in ("states", "algebraics", "inputs", "outputs"):
            sig = ", ".join(f"{s['name']} [{s['unit']}]" for s in d[group]) or "none"
            _print(f"  {group:<11} {sig}")
        if d["terms"]:
            _print("  terms       " + ", ".join(f"{k}={v}" for k, v in d["terms"].items()))
        for line in r.summary().splitlines():
            _print(f"  {line}")
        if "brought_by_terms" in d:
            _print("  brought by  " + (", ".join(d["brought_by_terms"]) or "no new parameters")
                   + f"  ({', '.join(f'{k}={v}' for k, v in terms_raw.items())})")
        if "effects" in d:
            _print(f"  effects     {len(d['effects'])} candidates (name — where, grid points)")
            for e in d["effects"]:
                _print(f"    {e['name']:<22} {e['where']:<18} {e['shapes']:>2}  {e['title']}"
                       + ("  [decoy]" if e["decoy"] else ""))
        _print("  parameters")
        for p in d["parameters"]:
            flag = "" if p["vary"] else " (fixed)"
            lo, hi = _bound(float(p["lower"])), _bound(float(p["upper"]))
            src = f"  — {p['source']}" if p["source"] else ""
            _print(f"    {p['name']:<12} {p['value']:<12.6g} {p['unit']:<12} [{lo}, {hi}]{flag}  "
                   f"{p['description']}{src}")
        _print("")
    return 0


class _Progress:
    """Live IPOPT progress on stderr: one line per iteration, throttled to a few lines a second."""

    def __init__(self, min_interval: float = 0.2) -> None:
        import time

        self._time = time.monotonic
        self._last = -1e9
        self._min = min_interval
        self._header = False

    def __call__(self, info) -> None:
        now = self._time()
        if now - self._last < self._min and info.iteration > 0:
            return
        self._last = now
        if not self._header:
            print(f"{'iter':>5} {'cost':>14} {'inf_pr':>10} {'inf_du':>10}", file=sys.stderr)
            self._header = True
        print(f"{info.iteration:>5d} {info.objective:>14.6e} {info.inf_pr:>10.2e} {info.inf_du:>10.2e}",
              file=sys.stderr, flush=True)


def cmd_fit(args) -> int:
    from pathlib import Path

    from ..pipeline import run_fit
    from ..reporting.fit_report import console_lines, split_mse
    from ..reporting.tables import MseTable

    outcome = run_fit(args.config, out=Path(args.out) if args.out else None,
                      progress=None if args.quiet else _Progress())
    labels = {o.name: (o.description or o.name) for o in outcome.model.outputs}
    columns = {split: split_mse(outcome.evaluation, split) for split in ("train", "validation", "test")
               if outcome.evaluation.get(split)}
    # held-out MSE also without records whose free run diverged (their MSE would swamp the mean)
    columns.update({f"{split} (without diverged)": split_mse(outcome.evaluation, split, include_diverged=False)
                    for split in ("validation", "test")
                    if any(r.get("diverged") for r in outcome.evaluation.get(split, {}).values())})
    table = MseTable.from_mapping(columns, labels, title="free-run MSE per split")
    for line in console_lines(outcome):
        _print(line)
    _print(table.to_markdown())
    _print(f"run folder: {outcome.folder} (status: {outcome.status})")
    return FIT_EXIT_CODES.get(outcome.status, 1)


FIT_EXIT_CODES = {"converged": 0, "unreliable": 1, "failed": 1}
"""Exit code of a fit that ran to its end, by final status (errors and interrupts are handled by main)."""


def cmd_compare(args) -> int:
    from pathlib import Path

    from ..pipeline import compare_runs, load_run
    from ..reporting.run_folder import create_run_folder, write_json
    from ..reporting.tables import MseTable

    spec = None
    if getattr(args, "import_spec", None):
        from ..config import read_yaml
        from ..errors import ConfigError

        spec = read_yaml(Path(args.import_spec))
        if not isinstance(spec, dict):
            raise ConfigError(f"--import-spec: {args.import_spec} must hold a mapping (the keys of 'import:')")
    table, details = compare_runs(args.runs, args.data, args.labels, import_spec=spec)
    first = load_run(args.runs[0]).model
    labels = {o.name: (o.description or o.name) for o in first.outputs}
    mse = MseTable.from_mapping(table, labels, title="free-run mean square error on the comparison data")
    folder = create_run_folder(Path(args.out) if args.out else Path.cwd() / "runs" / "compare",
                               "--out" if args.out else "the default folder ./runs/compare")
    (folder / "comparison.md").write_text(mse.to_markdown(), encoding="utf-8")
    (folder / "comparison.csv").write_text(mse.to_csv(), encoding="utf-8")
    (folder / "comparison.tex").write_text(mse.to_latex(), encoding="utf-8")
    write_json(folder / "comparison.json", {"table": mse.to_dict(), "per_experiment": details,
                                            "runs": [str(r) for r in args.runs]})
    _print(mse.to_markdown())
    _print(f"comparison written to {folder}")
    return 0


def cmd_simulate(args) -> int:
    from ..pipeline import run_simulate

    path = run_simulate(args.config, args.out)
    _print(f"dataset written: {path} (+ {path.with_suffix('.yaml').name})")
    return 0


def cmd_datasets(args) -> int:
    from ..errors import ConfigError
    from ..data.measured import data_dir, dataset_status, fetch, load_manifest

    manifest = load_manifest()
    if args.action == "fetch":
        if not args.name:
            raise ConfigError("datasets fetch: name a dataset (trms-id datasets lists them)")
        folder = fetch(args.name, manifest=manifest)
        _print(f"{args.name}: verified files in {folder}")
        return 0
    status = dataset_status(manifest=manifest)
    _print(f"data directory: {data_dir(manifest)} (set TRMS_ID_DATA to change)")
    width = max(len(n) for n in manifest.names)
    for name in manifest.names:
        entry = manifest.entry(name)
        desc = str(entry.get("description", "")).strip().splitlines()[0] if entry.get("description") else ""
        licence = str(entry.get("licence", entry.get("license", ""))).split(";")[0].split(":")[0]
        _print(f"  {name:<{width}}  {status[name]:<17} {licence[:28]:<28}  {desc[:60]}")
    return 0


EXIT_REGRESSED = 1


def cmd_regress(args) -> int:
    import tempfile
    from pathlib import Path

    from ..pipeline import run_regress

    with tempfile.TemporaryDirectory(prefix="trms-id-regress-") as tmp:
        work = Path(args.work) if args.work else Path(tmp)
        outcomes = run_regress(args.configs, Path(args.golden), work, update=args.update,
                               progress=None if args.quiet else _Progress())
    failed = 0
    for o in outcomes:
        if o.report is None:
            _print(f"{o.name}: golden file {o.golden_path} " + ("updated:" if o.diff else "unchanged"))
            if o.diff:
                _print(o.diff)
            continue
        _print(o.report.table())
        _print("")
        failed += not o.report.passed
    if failed:
        _print(f"{failed} of {len(outcomes)} reference fit(s) regressed")
    return EXIT_REGRESSED if failed else 0
