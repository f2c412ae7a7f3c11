"""Canonical dataset files: exact round trip, deterministic bytes, and strict validation (always DataError)."""

import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trms_id.data import FORMAT, Dataset, read_dataset, si_unit_names, validate_dataset, write_dataset
from trms_id.errors import DataError


def _dataset(n=201, seed=0, name="run_1"):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    return Dataset(
        name, t,
        {"u_v": rng.standard_normal(n), "alpha_v": np.cumsum(rng.standard_normal(n)) * 1e-3,
         "tiny": rng.standard_normal(n) * 1e-300, "neg_zero": -0.0 * np.ones(n)},
        {"u_v": "V", "alpha_v": "rad", "tiny": "N·m", "neg_zero": "rad/s"},
        {"model": "trms.newton", "seed": np.int64(4), "true_parameters": {"k_v": np.float64(1.5e-5), "b": 0.1},
         "bounds": [0.0, float("inf")], "shape": (2, 3), "flag": True, "note": None},
    )


def _bits(a):
    return np.asarray(a, dtype=float).tobytes()


def test_round_trip_is_exact_to_the_bit(tmp_path):
    ds = _dataset()
    path = write_dataset(ds, tmp_path)
    assert path == tmp_path / "run_1.csv" and path.with_suffix(".yaml").is_file()
    back = read_dataset(path)
    assert back.name == "run_1" and back.names == ds.names
    assert _bits(back.t) == _bits(ds.t)
    for n in ds.names:
        assert _bits(back[n]) == _bits(ds[n]), n  # includes -0.0 and 1e-300 values
    assert back.units == ds.units
    assert back.meta == {"model": "trms.newton", "seed": 4, "true_parameters": {"k_v": 1.5e-5, "b": 0.1},
                         "bounds": [0.0, float("inf")], "shape": [2, 3], "flag": True, "note": None,
                         "file": str(path)}
    assert read_dataset(path.with_suffix(".yaml")).meta == back.meta  # either file may be named


def test_bytes_are_deterministic_and_stable_under_rewrite(tmp_path):
    a = write_dataset(_dataset(), tmp_path / "a")
    b = write_dataset(_dataset(), tmp_path / "b")
    c = write_dataset(read_dataset(a), tmp_path / "c")  # read → write reproduces the files
    for p in (a, a.with_suffix(".yaml")):
        assert p.read_bytes() == (tmp_path / "b" / p.name).read_bytes() == (tmp_path / "c" / p.name).read_bytes()
    assert b.read_text().splitlines()[0] == "t,u_v,alpha_v,tiny,neg_zero"
    side = yaml.safe_load(a.with_suffix(".yaml").read_text(encoding="utf-8"))
    assert side["format"] == FORMAT and side["sample_time"] == 0.01 and side["rows"] == 201
    assert side["units"] == {"t": "s", "u_v": "V", "alpha_v": "rad", "tiny": "N·m", "neg_zero": "rad/s"}


def test_write_refuses_invalid_data_and_writes_nothing(tmp_path):
    ds = _dataset()
    bad = ds.with_signals({"u_v": np.where(np.arange(ds.n) == 7, np.nan, ds["u_v"])})
    with pytest.raises(DataError, match=r"column 'u_v', row 8: value nan is not finite"):
        write_dataset(bad, tmp_path)
    assert not list(tmp_path.iterdir())
    with pytest.raises(DataError, match="not a valid file stem"):
        write_dataset(Dataset("../evil", ds.t, {}, {}), tmp_path)
    with pytest.raises(DataError, match=r"meta\.obj: cannot store a object"):
        write_dataset(Dataset("x", ds.t, {}, {}, {"obj": object()}), tmp_path)


def _write_files(folder: Path, csv_text: str, sidecar: dict | str, name: str = "d") -> Path:
    p = folder / f"{name}.csv"
    p.write_text(csv_text, encoding="utf-8")
    text = sidecar if isinstance(sidecar, str) else yaml.safe_dump(sidecar, sort_keys=False, allow_unicode=True)
    p.with_suffix(".yaml").write_text(text, encoding="utf-8")
    return p


GOOD_CSV = "t,u,y\n0.0,1.0,2.0\n0.1,1.5,2.5\n0.2,2.0,3.0\n0.30000000000000004,2.5,3.5\n"


def _side(rows=4, **changes):
    doc = {"format": FORMAT, "sample_time": 0.1, "rows": rows, "units": {"t": "s", "u": "V", "y": "rad"},
           "meta": {}}
    doc.update(changes)
    return doc


def test_good_hand_written_file_reads(tmp_path):
    ds = read_dataset(_write_files(tmp_path, GOOD_CSV, _side()), required=["u", "y"])
    np.testing.assert_array_equal(ds["y"], [2.0, 2.5, 3.0, 3.5])
    assert ds.units == {"u": "V", "y": "rad"} and ds.dt == pytest.approx(0.1)


@pytest.mark.parametrize("csv_text, side, match", [
    (GOOD_CSV.replace("1.5,2.5", "1.5,nan"), _side(), r"d\.csv: column 'y', row 2 \(line 3\): value nan is not finite"),
    (GOOD_CSV.replace("2.0,3.0", "inf,3.0"), _side(), r"d\.csv: column 'u', row 3 \(line 4\): value inf"),
    (GOOD_CSV.replace("2.0,3.0", "-Infinity,3.0"), _side(), r"column 'u', row 3 .*not finite"),
    (GOOD_CSV.replace("1.5,2.5", "1e999,2.5"), _side(), r"column 'u', row 2 .*not finite"),
    (GOOD_CSV.replace("0.2,", "0.1,"), _side(), r"column 't', row 3 \(line 4\): time 0\.1 s does not increase"),
    (GOOD_CSV.replace("0.2,", "0.25,"), _side(), r"column 't', row 3 \(line 4\): time step 0\.15 s differs"),
    (GOOD_CSV, _side(sample_time=0.2), r"column 't', row 2 .*differs from the sample time 0\.2 s"),
    (GOOD_CSV.replace("1.5,2.5", "1.5,abc"), _side(), r"column 'y', row 2 \(line 3\): 'abc' is not a number"),
    (GOOD_CSV.replace("1.5,2.5", "1_5,2.5"), _side(), r"column 'u', row 2 .*'1_5' is not a number"),
    (GOOD_CSV.replace("1.5,2.5", "1.5,2.5,9"), _side(), r"row 2 \(line 3\) has 4 field\(s\), the header has 3"),
    (GOOD_CSV.replace("1.5,2.5\n", "1.5,2.5\n\n"), _side(5), r"row 3 \(line 4\) has 1 field"),
    (GOOD_CSV.replace("t,u,y", "time,u,y"), _side(), r"line 1: the first column must be 't'"),
    (GOOD_CSV.replace("t,u,y", "t,u,u"), _side(), r"line 1: column 'u' appears twice"),
    (GOOD_CSV.replace("t,u,y", "t,u,y z"), _side(), r"column name 'y z' is not an identifier"),
    ("", _side(), r"d\.csv: file is empty"),
    ("t,u,y\n", _side(), r"header but no data rows"),
    ("t,u,y\n0.0,1.0,2.0\n", _side(1), r"rows must be an integer >= 2"),
    (GOOD_CSV, _side(rows=5), r"has 4 data rows but the sidecar d\.yaml says rows: 5"),
    (GOOD_CSV, _side(units={"t": "s", "u": "V", "y": "furlong"}), r"d\.yaml: column 'y': unknown unit 'furlong'"),
    (GOOD_CSV, _side(units={"t": "s", "u": "V", "y": "deg"}), r"column 'y': unknown unit 'deg'"),
    (GOOD_CSV, _side(units={"t": "ms", "u": "V", "y": "rad"}), r"column 't'"),
    (GOOD_CSV, _side(units={"t": "s", "u": "V"}), r"d\.yaml: column 'y' has no unit"),
    (GOOD_CSV, _side(units={"t": "s", "u": "V", "y": "rad", "z": "m"}), r"unit given for column 'z'"),
    (GOOD_CSV, _side(units=["V"]), r"units must map column names"),
    (GOOD_CSV, _side(colour="blue"), r"d\.yaml: unknown sidecar key 'colour'"),
    (GOOD_CSV, _side(format="csv-2"), r"format must be 'trms-id-dataset-1'"),
    (GOOD_CSV, _side(sample_time=-0.1), r"sample_time must be a positive number"),
    (GOOD_CSV, _side(meta=[1, 2]), r"meta must be a mapping"),
    (GOOD_CSV, "format: [unclosed\n", r"d\.yaml: malformed YAML"),
    (GOOD_CSV, "format: x\n  bad indent: 1\n", r"d\.yaml: malformed YAML"),
    (GOOD_CSV, "- just\n- a list\n", r"must be a YAML mapping"),
    (GOOD_CSV, "!!python/object:os.system {}\n", r"malformed YAML"),
])
def test_every_defect_is_a_data_error_naming_file_and_column(tmp_path, csv_text, side, match):
    path = _write_files(tmp_path, csv_text, side)
    with pytest.raises(DataError, match=match):
        read_dataset(path)


def _large_csv(tmp_path, rows=40_000):
    """A canonical file of several streaming blocks (``CSV_BLOCK_BYTES``), its text and its dataset."""
    from trms_id.data.dataset import CSV_BLOCK_BYTES

    ds = _dataset(n=rows, seed=3)
    path = write_dataset(ds, tmp_path)
    text = path.read_text()
    assert len(text) > 4 * CSV_BLOCK_BYTES  # the defects below sit past the first block
    return path, text, ds


@pytest.mark.parametrize("edit, match", [
    (lambda lines, k: lines.__setitem__(k, lines[k].replace(",", ", ", 1)), r"row {k} .*is not a number"),
    (lambda lines, k: lines.__setitem__(k, lines[k].replace(",", ",\t", 1)), r"row {k} .*is not a number"),
    (lambda lines, k: lines.__setitem__(k, '"' + lines[k] + '"'), r"row {k} .*is not a number"),
    (lambda lines, k: lines.__setitem__(k, lines[k] + "\r" + lines[k + 1]), r"row {k} .*has 9 field"),
    (lambda lines, k: lines.insert(k, ""), r"row {k} \(line {line}\) has 1 field"),
    (lambda lines, k: lines.__setitem__(k, lines[k].replace(",", ",abc", 1)), r"row {k} .*'abc.*' is not a number"),
])
def test_defects_past_the_first_streaming_block_are_found(tmp_path, edit, match):
    """The streamed fast path must refuse what the strict reader refuses, wherever in the file it is."""
    path, text, _ = _large_csv(tmp_path)
    lines = text.split("\n")
    k = 30_000  # a data row (line k + 1), far past the first block
    edit(lines, k)
    path.write_text("\n".join(lines))
    with pytest.raises(DataError, match=match.format(k=k, line=k + 1)):
        read_dataset(path)


def test_large_file_reads_exactly_with_crlf_and_counts_surplus_rows(tmp_path):
    path, text, ds = _large_csv(tmp_path)
    path.write_bytes(text.replace("\n", "\r\n").encode())  # CRLF throughout: block edges split some pairs
    back = read_dataset(path)
    assert _bits(back.t) == _bits(ds.t) and all(_bits(back[k]) == _bits(ds[k]) for k in ds.names)
    # more rows than the sidecar says: the message gives the real count, not the capacity read so far
    extra = "".join(f"{(ds.n + i) * 0.01!r},0,0,0,0\n" for i in range(3))
    path.write_text(text + extra)
    with pytest.raises(DataError, match=rf"has {ds.n + 3} data rows but the sidecar .* says rows: {ds.n}"):
        read_dataset(path)


@pytest.mark.parametrize("reads, flagged", [
    ([b"1,2\r", b"\n3,4\n"], False),        # a CRLF split between two blocks is allowed
    ([b"1,2\r", b"3,4\n"], True),            # a lone CR at a block's end
    ([b"1,2\r\n3,4\r5,6\n"], True),         # a lone CR inside a block
    ([b"1,2\n", b" 3,4\n"], True),           # a blank in a later block
])
def test_strict_block_scan_sees_across_block_edges(reads, flagged):
    import io

    from trms_id.data.dataset import _StrictBlocks

    data = b"".join(reads)
    stream = _StrictBlocks(io.BytesIO(data))
    got = b"".join(stream.read(len(r)) for r in reads)
    assert got == data and stream.flagged is flagged


def test_a_null_in_a_later_parquet_row_group_names_its_column_and_row(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from trms_id.data.dataset import PARQUET_ROW_GROUP

    ds = _dataset(n=2 * PARQUET_ROW_GROUP + 5, seed=6)
    path = write_dataset(ds, tmp_path, format="parquet")
    k = PARQUET_ROW_GROUP + 3
    table = pq.read_table(path)
    col = [None if i == k else v for i, v in enumerate(ds["alpha_v"].tolist())]
    table = table.set_column(table.column_names.index("alpha_v"), "alpha_v", pa.array(col, pa.float64()))
    pq.write_table(table, path, row_group_size=PARQUET_ROW_GROUP)
    with pytest.raises(DataError, match=rf"column 'alpha_v', row {k + 1}: value is missing \(null\)"):
        read_dataset(path)


def test_parquet_streams_row_groups_and_reads_exactly(tmp_path):
    import pyarrow.parquet as pq

    from trms_id.data.dataset import PARQUET_ROW_GROUP

    ds = _dataset(n=3 * PARQUET_ROW_GROUP + 17, seed=5)
    path = write_dataset(ds, tmp_path, format="parquet")
    assert pq.ParquetFile(path).metadata.num_row_groups == 4
    back = read_dataset(path)
    assert _bits(back.t) == _bits(ds.t) and all(_bits(back[k]) == _bits(ds[k]) for k in ds.names)


def test_missing_files_and_required_columns(tmp_path):
    with pytest.raises(DataError, match=r"nope\.csv: dataset file does not exist"):
        read_dataset(tmp_path / "nope.csv")
    (tmp_path / "only.csv").write_text(GOOD_CSV)
    with pytest.raises(DataError, match=r"only\.yaml: dataset sidecar does not exist"):
        read_dataset(tmp_path / "only.csv")
    with pytest.raises(DataError, match=r"suffix '\.txt'"):
        read_dataset(tmp_path / "only.txt")
    path = _write_files(tmp_path, GOOD_CSV, _side())
    with pytest.raises(DataError, match=r"d\.csv: missing required column 'alpha_h' \(columns: u, y\)"):
        read_dataset(path, required=["u", "alpha_h"])
    (tmp_path / "bin.csv").write_bytes(b"t,u\n\xff\xfe\n")
    (tmp_path / "bin.yaml").write_text(yaml.safe_dump(_side(2, units={"t": "s", "u": "V"})))
    with pytest.raises(DataError, match=r"bin\.csv: not UTF-8"):
        read_dataset(tmp_path / "bin.csv")


def test_validate_dataset_in_memory_names_source_and_column():
    ds = _dataset(n=50)
    assert validate_dataset(ds, required=["u_v"]) is ds
    t = ds.t.copy()
    t[10] += 0.004
    with pytest.raises(DataError, match=r"loader X: column 't', row 11: time step"):
        validate_dataset(Dataset("d", t, {}, {}), source="loader X")
    with pytest.raises(DataError, match=r"dataset d: column 'a' has no unit"):
        validate_dataset(Dataset("d", ds.t, {"a": ds.t}, {}))
    with pytest.raises(DataError, match=r"dataset d: column 'a': unknown unit 'parsec'"):
        validate_dataset(Dataset("d", ds.t, {"a": ds.t}, {"a": "parsec"}))
    with pytest.raises(DataError, match="needs at least 2"):
        validate_dataset(Dataset("d", [0.0], {}, {}))
    t2 = ds.t.copy()
    t2[5] = np.nan
    with pytest.raises(DataError, match=r"column 't', row 6: value nan is not finite"):
        validate_dataset(Dataset("d", t2, {}, {}))
    assert {"s", "rad", "rad/s", "V", "N·m", "m"} <= si_unit_names() and "deg" not in si_unit_names()


def test_jittered_time_passes_with_looser_tolerance():
    rng = np.random.default_rng(3)
    t = np.arange(100) * 0.01 + rng.uniform(-1e-5, 1e-5, 100)
    ds = Dataset("j", t, {}, {})
    with pytest.raises(DataError, match="uniform"):
        validate_dataset(ds)
    assert validate_dataset(ds, rtol=1e-2) is ds


# --- property tests: nothing but DataError, whatever the bytes ---------------------------------
_VALID = {}


def _valid_bytes():
    if not _VALID:
        with tempfile.TemporaryDirectory() as d:
            p = write_dataset(_dataset(n=12), d)
            _VALID["csv"], _VALID["yaml"] = p.read_bytes(), p.with_suffix(".yaml").read_bytes()
    return _VALID["csv"], _VALID["yaml"]


def _read_bytes(csv_bytes: bytes, yaml_bytes: bytes):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "g.csv"
        p.write_bytes(csv_bytes)
        p.with_suffix(".yaml").write_bytes(yaml_bytes)
        try:
            ds = read_dataset(p)
        except DataError as exc:
            assert str(p.parent) in str(exc)  # every message names the file
            return None
    # whatever was accepted is a valid dataset
    validate_dataset(ds)
    return ds


_ALPHABET = st.sampled_from(list("0123456789.,-+eE\n\r tnaifNI:_x") + ["\x00", "é", ","])
_FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_FAST
@given(st.text(alphabet=_ALPHABET, max_size=300) | st.text(max_size=200))
def test_garbage_csv_text_only_raises_data_error(text):
    _, side = _valid_bytes()
    _read_bytes(text.encode("utf-8", "surrogatepass"), side)


@_FAST
@given(st.binary(max_size=300) | st.text(max_size=300).map(lambda s: s.encode("utf-8", "surrogatepass")))
def test_garbage_sidecar_only_raises_data_error(data):
    csv, _ = _valid_bytes()
    _read_bytes(csv, data)


@_FAST
@given(st.data())
def test_corrupted_frames_only_raise_data_error(data):
    csv, side = _valid_bytes()
    target = data.draw(st.sampled_from(["csv", "yaml", "both"]))
    out = {"csv": bytearray(csv), "yaml": bytearray(side)}
    for key in (("csv", "yaml") if target == "both" else (target,)):
        buf = out[key]
        for _ in range(data.draw(st.integers(1, 4))):
            op = data.draw(st.sampled_from(["flip", "delete", "insert", "truncate", "duplicate_line"]))
            if not buf:
                break
            i = data.draw(st.integers(0, len(buf) - 1))
            if op == "flip":
                buf[i] = data.draw(st.sampled_from(list(b"0123456789.,-e\nnaif :x\xff")))
            elif op == "delete":
                del buf[i]
            elif op == "insert":
                buf[i:i] = data.draw(st.sampled_from([b",", b"\n", b"nan", b"inf", b"-", b"1e400", b": ", b"\t"]))
            elif op == "truncate":
                del buf[i:]
            else:
                lines = bytes(buf).split(b"\n")
                j = data.draw(st.integers(0, len(lines) - 1))
                lines.insert(j, lines[j])
                buf[:] = b"\n".join(lines)
    _read_bytes(bytes(out["csv"]), bytes(out["yaml"]))


def test_uncorrupted_frame_reads():
    csv, side = _valid_bytes()
    ds = _read_bytes(csv, side)
    assert ds is not None and ds.n == 12
