"""Reading a canonical dataset: the pyarrow reader against the hand-written one it replaced, same run.

    python benchmarks/reading.py                 # 10^6 rows (≈ 90 MB), writes benchmarks/reading.json/.md
    python benchmarks/reading.py --rows 100000   # a quicker look

Each reader runs in a fresh subprocess so its peak resident memory (VmHWM) is its own; the figure
reported is the peak during the read minus the peak before it (after the imports). The old reader is kept
here only (``_old_read_csv``, the text-splitting loop of trms_id before pyarrow) as the baseline.
Timings on a shared machine are noisy: compare the ratio, not the seconds.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NONFINITE = {f"{s}{w}" for s in ("", "+", "-") for w in ("nan", "inf", "infinity")}


def _old_read_csv(path: Path):
    """The reader trms_id had before pyarrow: decode, split lines and fields, regex-check every token."""
    text = path.read_bytes().decode("utf-8")
    lines = text.split("\n")
    if lines[-1] == "":
        lines.pop()
    header = lines[0].split(",")
    columns = [[] for _ in header]
    for line in lines[1:]:
        fields = line.split(",")
        if len(fields) != len(header):
            raise ValueError("field count")
        for col, tok in zip(columns, fields):
            if _NUMBER.fullmatch(tok) or tok.lower() in _NONFINITE:
                col.append(float(tok))
            else:
                raise ValueError(tok)
    return header, [np.array(c) for c in columns]


_CHILD = r"""
import json, sys, time
from pathlib import Path
def hwm():  # peak resident set of this process image, kB (ru_maxrss would carry the parent's over exec)
    return next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM"))
sys.path.insert(0, {bench!r})
import numpy, pyarrow, pyarrow.csv, pyarrow.parquet, trms_id.data, reading  # as the baseline interpreter
before = hwm()
t0 = time.perf_counter()
if {which!r} == "old":
    header, cols = reading._old_read_csv(Path({path!r}))
    arrays = sum(c.nbytes for c in cols)
else:
    ds = trms_id.data.read_dataset({path!r})
    arrays = ds.t.nbytes + sum(v.nbytes for v in ds.signals.values())
dt = time.perf_counter() - t0
peak = hwm()
print(json.dumps({{"seconds": dt, "peak_mb": peak / 1024, "extra_mb": (peak - before) / 1024,
                  "arrays_mb": arrays / 2**20}}))
"""


TARGET_SECONDS = 1.0       # issue 14: 10⁶ rows read in < 1 s on this machine
TARGET_MEMORY_RATIO = 1.5  # issue 14: "memory ≈ the arrays" — peak extra memory at most 1.5× the arrays


def _child(which: str, path: Path) -> dict:
    """One read in a fresh interpreter; ``extra_mb`` is its peak resident memory above that before the read."""
    code = _CHILD.format(bench=str(HERE), which=which, path=str(path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=HERE)
    return json.loads(out.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3, help="reads per reader; the fastest is reported")
    ap.add_argument("--out", default=str(HERE / "reading"), help="output stem (.json, .md)")
    args = ap.parse_args(argv)
    from trms_id.data import Dataset, read_dataset, write_dataset

    rng = np.random.default_rng(0)
    n = args.rows
    t = np.arange(n) * 1e-3
    ds = Dataset("big", t, {"u_v": rng.standard_normal(n), "alpha_v": np.cumsum(rng.standard_normal(n)) * 1e-3,
                            "omega_v": rng.standard_normal(n) * 1e-7, "tau": rng.uniform(size=n)},
                 {"u_v": "V", "alpha_v": "rad", "omega_v": "rad/s", "tau": "N·m"})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = write_dataset(ds, tmp)
        write_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        pq = write_dataset(ds, Path(tmp) / "pq", format="parquet")
        write_pq_s = time.perf_counter() - t0
        back = read_dataset(path)
        exact = all(np.array_equal(back[k], ds[k]) for k in ds.names) and np.array_equal(back.t, ds.t)
        _, old_cols = _old_read_csv(path)
        agree = all(np.array_equal(a, b) for a, b in zip(old_cols, [back.t] + [back[k] for k in back.names]))
        size_mb = path.stat().st_size / 2**20
        runs = {}
        for which, p in (("old", path), ("new", path), ("parquet", pq)):
            recs = [_child("old" if which == "old" else "new", p) for _ in range(args.repeats)]
            best = min(recs, key=lambda r: r["seconds"])
            runs[which] = {"seconds": best["seconds"], "extra_mb": min(r["extra_mb"] for r in recs),
                           "arrays_mb": best["arrays_mb"]}
    for r in runs.values():
        r["extra_over_arrays"] = r["extra_mb"] / r["arrays_mb"]
        r["pass_time"] = r["seconds"] < TARGET_SECONDS
        r["pass_memory"] = r["extra_over_arrays"] <= TARGET_MEMORY_RATIO
    doc = {"rows": n, "columns": 1 + len(ds.names), "csv_mb": size_mb, "exact_round_trip": exact,
           "targets": {"seconds": TARGET_SECONDS, "extra_over_arrays": TARGET_MEMORY_RATIO},
           "old_and_new_agree": agree, "write_csv_s": write_s, "write_parquet_s": write_pq_s, "readers": runs,
           "speedup": runs["old"]["seconds"] / runs["new"]["seconds"],
           "command": f"python benchmarks/reading.py --rows {n} --repeats {args.repeats}"}
    lines = [f"# Reading a canonical dataset: {n:,} rows × {doc['columns']} columns ({size_mb:.0f} MB CSV)", "",
             f"Command: `{doc['command']}` (fastest of {args.repeats}; memory = peak RSS during the read "
             "above the peak before it).", "",
             f"Targets (issue 14): a read of {n:,} rows in < {TARGET_SECONDS:g} s, peak extra memory ≤ "
             f"{TARGET_MEMORY_RATIO:g}× the arrays it returns (the extra includes the libraries' first-use "
             "pages and allocator state, not only buffers).", "",
             "| reader | time (s) | extra memory (MB) | arrays (MB) | extra / arrays | time target | memory target |",
             "|---|---|---|---|---|---|---|"]
    for which, label in (("old", "hand-written (before)"), ("new", "pyarrow CSV, streamed (now)"),
                         ("parquet", "Parquet, by column and row group (now)")):
        r = runs[which]
        lines.append(f"| {label} | {r['seconds']:.3f} | {r['extra_mb']:.0f} | {r['arrays_mb']:.0f} | "
                     f"{r['extra_over_arrays']:.2f} | {'pass' if r['pass_time'] else 'FAIL'} | "
                     f"{'pass' if r['pass_memory'] else 'FAIL'} |")
    lines += ["", f"CSV speed-up: {doc['speedup']:.1f}×; bit-exact round trip: {exact}; old and new readers give "
                  f"identical arrays: {agree}. Writing: CSV {write_s:.2f} s, Parquet {write_pq_s:.2f} s."]
    text = "\n".join(lines) + "\n"
    Path(args.out + ".json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    Path(args.out + ".md").write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
