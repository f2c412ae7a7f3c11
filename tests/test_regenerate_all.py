"""experiments/regenerate_all.py: the drift comparison, the registry, and the CI subset against what is committed."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def regen():
    spec = importlib.util.spec_from_file_location("regenerate_all", ROOT / "experiments" / "regenerate_all.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["regenerate_all"] = mod  # dataclasses look their module up while the module runs
    spec.loader.exec_module(mod)
    return mod


def test_drift_flags_a_moved_number_and_ignores_timings(regen):
    old = {"fits": {"emps": {"Fc": 20.41, "wall_time_s": 3.0, "status": "converged", "mse": [1e-5, 2e-5]}}}
    same = json.loads(json.dumps(old))
    same["fits"]["emps"]["wall_time_s"] = 99.0  # a timing: never compared
    same["fits"]["emps"]["Fc"] = 20.41 * (1 + 1e-7)  # within the tolerance
    assert regen.json_drift(same, old, rtol=1e-4) == []
    moved = json.loads(json.dumps(old))
    moved["fits"]["emps"]["Fc"] = 21.0
    moved["fits"]["emps"]["mse"][1] = 3e-5
    moved["fits"]["emps"]["status"] = "unreliable"
    diffs = regen.json_drift(moved, old, rtol=1e-4)
    assert len(diffs) == 3
    assert any(d.startswith("fits.emps.Fc: 21") for d in diffs)
    assert any(d.startswith("fits.emps.mse[1]") for d in diffs)
    assert any("unreliable" in d and "converged" in d for d in diffs)


def test_drift_flags_missing_and_new_keys_lengths_and_nan(regen):
    old = {"a": 1.0, "b": [1, 2], "c": float("nan")}
    assert regen.json_drift({"a": 1.0, "b": [1, 2], "c": float("nan")}, old) == []
    diffs = regen.json_drift({"b": [1, 2, 3], "c": 0.0, "d": True}, old)
    assert {d.split(":")[0] for d in diffs} == {"a", "b", "c", "d"}
    assert regen.json_drift({"x": True}, {"x": 1}) != []  # a boolean is not the number 1


def test_subtree_keys_may_contain_dots(regen):
    doc = {"coverage": {"ar1_0.9": {"hac": 0.94}}}
    assert regen._subtree_of(doc, "coverage.ar1_0.9.hac") == 0.94
    with pytest.raises(KeyError):
        regen._subtree_of(doc, "coverage.ar1_0.95")


def test_every_committed_result_file_belongs_to_a_registered_generator(regen):
    """A JSON result committed under experiments/results or benchmarks that no entry writes would escape --check."""
    import subprocess

    tracked = subprocess.run(["git", "ls-files", "experiments/results", "benchmarks", "experiments"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
    prefixes = []
    for r in regen.RESULTS:
        for out in r.outputs:
            prefixes.append(out.split("<")[0].split("*")[0])
    orphans = [f for f in tracked if f.endswith(".json") and not any(f.startswith(p) for p in prefixes)]
    assert orphans == [], f"committed results with no generator in experiments/regenerate_all.py: {orphans}"


def test_every_generator_command_exists(regen):
    for r in regen.RESULTS:
        for argv in r.full:
            if argv[0] != "-m":
                assert (ROOT / argv[0]).is_file(), f"{r.name}: {argv[0]} does not exist"


@pytest.mark.slow
def test_quick_subset_matches_what_is_committed(regen, capsys):
    """The CI subset of the drift checks: the committed results are what the code produces today."""
    code = regen.main(["--check", "--quick"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "with drift" in out and "0 with drift" in out
