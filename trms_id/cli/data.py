"""``trms-id import``: a raw recording in, canonical datasets and a starter fit config out."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def _print(*args) -> None:
    print(*args, file=sys.stdout)


def add_import_parser(sub) -> None:
    """The ``import`` sub-command's arguments (each flag is a key of the import spec; flags win over --spec)."""
    p = sub.add_parser("import", help="convert a raw recording (CSV of any layout, MAT v4/v5/v7.3) into a canonical "
                                      "dataset and a starter fit config")
    p.add_argument("files", nargs="+", help="raw recordings (one spec for all)")
    p.add_argument("--out", required=True, help="folder for <name>.csv/.yaml, <name>.import.yaml and the starter "
                                                "config")
    p.add_argument("--name", help="dataset name (one file only; default the file stem)")
    p.add_argument("--spec", help="import spec YAML (see README 'Importing recordings'); flags override its keys")
    g = p.add_argument_group("layout (detected when not given)")
    g.add_argument("--delimiter", help="field delimiter: , ; | tab space")
    g.add_argument("--decimal", help="decimal mark: . or ,")
    g.add_argument("--encoding", help="text encoding (default: UTF-8, else Latin-1)")
    g.add_argument("--header-row", type=int, help="line holding the column names (0: no header)")
    g.add_argument("--units-row", type=int, help="line holding the units")
    g.add_argument("--data-row", type=int, help="first data line")
    g.add_argument("--comment", help="comment character")
    g.add_argument("--variable", help="MAT: the signals × samples matrix that --signal NAME=ROW refers to")
    t = p.add_argument_group("time")
    t.add_argument("--time", metavar="COLUMN", help="time column (MAT: variable, or a row number of --variable)")
    t.add_argument("--time-unit", help="unit of the time column (s, ms, us, ...)")
    t.add_argument("--sample-time", type=float, help="no time column: samples are this many s apart")
    t.add_argument("--start-at-zero", action="store_true", help="shift time to start at 0")
    s = p.add_argument_group("signals")
    s.add_argument("--signal", action="append", default=[], metavar="NAME=SOURCE[:UNIT]",
                   help="import only these: SOURCE is a column name (MAT: a variable, or a row number of "
                        "--variable), UNIT the recorded unit; repeat the flag")
    s.add_argument("--rename", action="append", default=[], metavar="OLD=NEW", help="rename a column")
    s.add_argument("--unit", action="append", default=[], metavar="NAME=UNIT", help="recorded unit of a column")
    s.add_argument("--hold", action="append", default=[], metavar="NAME",
                   help="signals resampled by zero-order hold (inputs; default with --model: its inputs)")
    r = p.add_argument_group("resampling (non-uniform time)")
    r.add_argument("--resample", type=float, metavar="DT", help="grid step in s")
    r.add_argument("--max-gap", type=float, metavar="S", help="a step longer than this is a gap (default 3 grid steps)")
    r.add_argument("--gaps", choices=["refuse", "split"], help="a gap is an error (default) or splits the record")
    o = p.add_argument_group("output")
    o.add_argument("--format", choices=["csv", "parquet"], default="csv", help="data file format (default csv)")
    o.add_argument("--model", help="map columns to this model's inputs/outputs in the starter config "
                                   "(registry name or model file .py)")
    o.add_argument("--raw-config", action="store_true",
                   help="write no dataset: the starter config reads the raw files with the import spec")
    o.add_argument("--dry-run", action="store_true", help="report what would be imported; write nothing")


def _pairs(values, flag: str) -> dict[str, str]:
    from ..errors import ConfigError

    out = {}
    for v in values:
        if "=" not in v:
            raise ConfigError(f"{flag} {v!r}: expected NAME=VALUE")
        k, _, val = v.partition("=")
        if not k or not val:
            raise ConfigError(f"{flag} {v!r}: expected NAME=VALUE")
        out[k.strip()] = val.strip()
    return out


def spec_from_args(args) -> dict:
    """The import spec (as a YAML mapping) that the flags, over ``--spec``, describe."""
    from ..config import read_yaml
    from ..errors import ConfigError

    mat = bool(args.files) and Path(args.files[0]).suffix.lower() == ".mat"
    pos = "row" if mat else "column"  # a number is a row of a MAT matrix, or a column position in a text file
    spec = {}
    if args.spec:
        spec = read_yaml(args.spec) or {}
        if not isinstance(spec, dict):
            raise ConfigError(f"--spec {args.spec}: expected a mapping (the import spec)")
        spec = dict(spec)
    for key in ("delimiter", "decimal", "encoding", "header_row", "units_row", "data_row", "comment", "variable"):
        if getattr(args, key) is not None:
            spec[key] = getattr(args, key)
    time = dict(spec.get("time") or {})
    if args.time is not None:
        time.pop("sample_time", None)
        time.update({pos: int(args.time)} if args.time.isdigit() else {"column": args.time})
    if args.time_unit:
        time["unit"] = args.time_unit
    if args.sample_time is not None:
        time = {k: v for k, v in time.items() if k not in ("column", "variable", "row")}
        time["sample_time"] = args.sample_time
    if args.start_at_zero:
        time["start_at_zero"] = True
    if time:
        spec["time"] = time
    if args.signal:
        sigs = dict(spec.get("signals") or {})
        for name, src in _pairs(args.signal, "--signal").items():
            source, _, unit = src.partition(":")
            entry: dict = {pos: int(source)} if source.isdigit() else {"column": source}
            if unit:
                entry["unit"] = unit
            sigs[name] = entry
        spec["signals"] = sigs
    if args.rename:
        spec["rename"] = {**(spec.get("rename") or {}), **_pairs(args.rename, "--rename")}
    if args.unit:
        spec["units"] = {**(spec.get("units") or {}), **_pairs(args.unit, "--unit")}
    hold = [h.strip() for v in args.hold for h in v.split(",") if h.strip()]
    if hold:
        spec["hold"] = hold
    if args.resample is not None or args.max_gap is not None or args.gaps is not None:
        if args.resample is None and not spec.get("resample"):
            raise ConfigError("--max-gap/--gaps: give the grid step with --resample")
        res = spec.get("resample")
        res = dict(res) if isinstance(res, dict) else ({"dt": res} if res is not None else {})
        if args.resample is not None:
            res["dt"] = args.resample
        if args.max_gap is not None:
            res["max_gap"] = args.max_gap
        if args.gaps is not None:
            res["gaps"] = args.gaps
        spec["resample"] = res
    return spec


def cmd_import(args) -> int:
    import dataclasses

    import yaml

    from ..data import write_dataset
    from ..data.importer import import_recording, parse_import_spec
    from ..data.starter import map_signals, starter_config
    from ..errors import ConfigError

    if args.name and len(args.files) > 1:
        raise ConfigError("--name: one name for several files; leave it out (each dataset is named after its file)")
    raw_spec = spec_from_args(args)
    spec = parse_import_spec(raw_spec, f"--spec {args.spec}" if args.spec else "import")
    model_name, inputs, outputs = None, (), ()
    if args.model:
        from ..config import ModelConfig
        from ..pipeline import model_from_config

        if args.model.endswith(".py"):
            file = Path(args.model).resolve()
            if not file.is_file():
                raise ConfigError(f"--model: {file} does not exist")
            model = model_from_config(ModelConfig(file=file))
        else:
            model = model_from_config(ModelConfig(name=args.model))
        model_name = str(file) if args.model.endswith(".py") else args.model
        inputs = tuple((s.name, s.unit) for s in model.inputs)
        outputs = tuple((s.name, s.unit) for s in model.outputs)
    out = Path(args.out)
    written, columns, notes, held_all = [], {}, [], set()
    for f in args.files:
        hold = None
        if spec.hold == () and inputs:
            hold = [n for n, _ in inputs]  # the model's inputs, under their own names
        res = import_recording(f, spec, name=args.name, hold=hold)
        if hold is not None:
            # the starter config maps the model's inputs to columns by name or, failing that, by unit: the
            # columns it maps to the inputs are the ones held (a 'Voltage [V]' column driving input 'volts'
            # was interpolated between samples before, biasing a held input)
            mapped = map_signals({r.name: r.unit for r in res.signals}, inputs, outputs).columns
            held = sorted({mapped.get(n, n) for n, _ in inputs})
            if held != sorted(hold):
                hold = held
                res = import_recording(f, spec, name=args.name, hold=hold)
            held_all.update(h for h in hold if any(r.name == h for r in res.signals))
        _print(f"{f}: {res.layout.get('delimiter') and 'delimiter ' + repr(res.layout['delimiter']) + ', ' or ''}"
               f"{res.time.summary()}")
        for r in res.signals:
            conv = "" if r.recorded_unit in (None, r.unit) else f" ({r.recorded_unit} × {r.factor:.6g})"
            how = f", {r.method}" if r.method else ""
            _print(f"  {r.name:<16} <- {r.source:<24} [{r.unit}]{conv}{how}")
        for n in res.notes:
            _print(f"  note: {n}")
            notes.append(n)
        for ds in res.datasets:
            columns.update(ds.units)
            if args.dry_run:
                _print(f"  would write {ds.name} ({ds.n} rows, {ds.t[0]:.6g}–{ds.t[-1]:.6g} s)")
                continue
            if args.raw_config:
                continue
            path = write_dataset(ds, out, format=args.format)
            written.append(path.name)
            _print(f"  wrote {path} (+ {path.with_suffix('.yaml').name}), {ds.n} rows")
    if args.dry_run:
        return 0
    out.mkdir(parents=True, exist_ok=True)
    stem = args.name or Path(args.files[0]).stem
    spec_path = out / f"{stem}.import.yaml"
    used = dataclasses.replace(spec, hold=tuple(sorted(held_all))) if held_all else spec  # the holds applied
    spec_path.write_text("# import spec used by trms-id import (give it to --spec, or as a data entry's import:)\n"
                         + yaml.safe_dump(used.to_dict(), sort_keys=False, allow_unicode=True), encoding="utf-8")
    if args.raw_config:
        files = [os.path.relpath(Path(f).resolve(), out.resolve()) for f in args.files]
        text = starter_config(stem, files, columns, model=model_name, inputs=inputs, outputs=outputs,
                              import_spec=spec.to_dict(), notes=notes)
    else:
        text = starter_config(stem, written, columns, model=model_name, inputs=inputs, outputs=outputs, notes=notes)
    cfg_path = out / f"{stem}.fit.yaml"
    cfg_path.write_text(text, encoding="utf-8")
    _print(f"import spec: {spec_path}")
    _print(f"starter config: {cfg_path}")
    return 0
