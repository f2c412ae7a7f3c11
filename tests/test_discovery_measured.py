"""The committed discovery results on the measured recordings still match the code (issue 13 item 8).

``experiments/results/discovery_measured/summary.json`` holds one summary per case (verdict, named effects, key
parameters, MSE before/after), written by ``python benchmarks/discovery/regenerate.py``. Without the recordings,
the consistency checks of the committed files still run; the rerun of the reduced-window EMPS case
(``configs/discover_emps_plain_ci.yaml``) is skipped with the reason. The rerun compares verdict, named effects,
key parameters (relative 2 %) and MSEs (relative 5 %) — not timings.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from benchmarks.discovery import measured

ROOT = Path(__file__).resolve().parent.parent
SUMMARY = measured.load_summaries()


def test_every_measured_case_has_a_committed_summary_and_run_folder():
    assert SUMMARY, "experiments/results/discovery_measured/summary.json is missing: run regenerate.py"
    committed = [c for c in measured.ALL_CASES if c.name not in measured.PENDING]
    assert set(measured.PENDING) <= {c.name for c in measured.CASES}
    assert set(SUMMARY["cases"]) == {c.name for c in committed}
    for case in committed:
        s = SUMMARY["cases"][case.name]
        folder = measured.RESULTS / case.name
        disc = json.loads((folder / "discovery.json").read_text())
        assert disc["verdict"] == s["verdict"] and list(disc["found"]) == s["found"], case.name
        assert (ROOT / case.config).is_file()
        assert s["config"] == case.config


def test_summary_markdown_is_the_rendering_of_summary_json():
    md = (measured.RESULTS / "summary.md").read_text()
    assert md == measured.summary_markdown(SUMMARY), "summary.md is stale: rerun regenerate.py --only measured ci"


def test_the_write_up_states_each_committed_verdict():
    text = (ROOT / "experiments" / "discovery_measured.md").read_text()
    for name, s in SUMMARY["cases"].items():
        assert f"`{s['config']}`" in text, name
        assert f"verdict `{s['verdict']}`" in text, (name, s["verdict"])
        for eff in s["found"]:
            assert f"`{eff}`" in text, (name, eff)
    for name in measured.PENDING:  # a case without a committed result says so, and why
        case = measured.case_by_name(name)
        assert f"`{case.config}`" in text and "pending" in text.split(f"`{case.config}`", 1)[1][:400], name


def test_drift_comparison_flags_what_matters_and_ignores_timings():
    old = SUMMARY["cases"][measured.CI_CASE.name]
    new = copy.deepcopy(old)
    new["speed"]["discover_wall_time_s"] = 1e9
    assert measured.compare(new, old) == []
    name = next(iter(old["key_parameters"]))
    new["key_parameters"][name]["after"] *= 1.05
    new["verdict"] = "unexplained" if old["verdict"] != "unexplained" else "found"
    diffs = measured.compare(new, old)
    assert any(d.startswith("verdict") for d in diffs) and any(f"parameter {name} after" in d for d in diffs)


@pytest.mark.slow
@pytest.mark.realdata
def test_reduced_emps_case_reproduces_its_committed_result(tmp_path):
    missing = measured.missing_data(measured.CI_CASE)
    if missing:
        pytest.skip(f"EMPS recording absent ({', '.join(missing)}): set TRMS_ID_DATA to the data directory")
    summary = measured.run_case(measured.CI_CASE, tmp_path / measured.CI_CASE.name)
    diffs = measured.compare(summary, SUMMARY["cases"][measured.CI_CASE.name])
    assert not diffs, "committed result no longer matches the code (regenerate.py --only ci):\n" + "\n".join(diffs)
