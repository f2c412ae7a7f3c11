"""Regression on identified parameters: the golden check passes on the reference fits and can fail."""

import json
from pathlib import Path

import pytest
import yaml

from trms_id.cli import main
from trms_id.data import read_dataset, write_dataset
from trms_id.regression import GOLDEN_FORMAT, compare_to_golden, golden_from_result

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
QUICKSTART = ROOT / "configs" / "quickstart.yaml"
PITCH_ONLY = {"k_fvp", "b_v"}  # parameters acting on the pitch axis only
YAW_ONLY = {"fc_h", "b_h", "k_cable"}  # parameters acting on the yaw axis only


def _refit(tmp_path: Path, config: dict, name: str) -> dict:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config))
    assert main(["fit", str(path), "--quiet", "--out", str(tmp_path / name)]) == 0
    return json.loads((tmp_path / name / "result.json").read_text())


def _quickstart(tmp_path: Path) -> dict:
    cfg = yaml.safe_load(QUICKSTART.read_text())
    for split in ("train", "validation", "test"):
        cfg["data"][split] = [str((QUICKSTART.parent / f).resolve()) for f in cfg["data"][split]]
    cfg["report"]["plots"] = False
    return cfg


GOLDEN_FILES = sorted(GOLDEN.glob("*.json"))


def _missing_measured(config: Path) -> list[str]:
    """Manifest datasets a config needs that are not in the data directory."""
    from trms_id.config import load_config
    from trms_id.data.measured import dataset_status

    cfg = load_config(config)
    names = [s.measured for split in cfg.data.splits().values() for s in split if s.measured]
    if not names:
        return []
    status = dataset_status()
    return [n for n in names if status.get(n) != "present"]


def test_golden_files_cover_the_reference_configs():
    assert {p.stem for p in GOLDEN_FILES} >= {"quickstart", "table4_newton", "table4_lagrange", "table4_chalupa",
                                               "table4_tf", "emps", "heli2dof", "mpu6050"}


@pytest.mark.parametrize("golden", GOLDEN_FILES, ids=lambda p: p.stem)
def test_golden_reference_fit_still_passes(golden, tmp_path, capsys):
    """Wired into CI: a change that shifts identified parameters fails here."""
    config = (GOLDEN / json.loads(golden.read_text())["config"]).resolve()
    missing = _missing_measured(config)
    if missing:
        pytest.skip(f"measured data not in the data directory: {', '.join(missing)}")
    code = main(["regress", str(config), "--golden", str(GOLDEN), "--work", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "=> PASS" in out and "REGRESSED" not in out


def test_perturbed_model_term_regresses_exactly_the_pitch_parameters(tmp_path):
    # A different (fixed) pitch Coulomb friction is a change of the model: the pitch friction and thrust
    # estimates must move beyond their tolerance, the yaw-only parameters must not.
    golden = json.loads((GOLDEN / "quickstart.json").read_text())
    cfg = _quickstart(tmp_path)
    cfg["parameters"]["fc_v"] = {"value": 0.003, "vary": False}
    report = compare_to_golden(golden, _refit(tmp_path, cfg, "fc_v"))
    assert not report.passed and PITCH_ONLY <= set(report.failed_parameters), report.table()
    # where the change shows: the pitch parameters move by many standard errors, the yaw-only ones by less than
    # one (with the tight same-platform tolerance every parameter "regresses"; the size of the move localises it)
    moved = {c.name: c.moved_sigma for c in report.parameters}
    assert all(moved[p] > 4 for p in PITCH_ONLY) and all(moved[p] < 1 for p in YAW_ONLY), report.table()
    assert "REGRESSED" in report.table() and "σ" in report.table()


def test_perturbed_data_regresses_the_yaw_parameters(tmp_path):
    # A 6 % yaw-sensor gain error in every dataset: the cable stiffness (and other yaw terms) move, pitch-only
    # parameters stay.
    golden = json.loads((GOLDEN / "quickstart.json").read_text())
    cfg = _quickstart(tmp_path)
    for split in ("train", "validation", "test"):
        new = []
        for f in cfg["data"][split]:
            ds = read_dataset(f)
            new.append(str(write_dataset(ds.with_signals({"alpha_h": 1.06 * ds["alpha_h"]}), tmp_path / "data")))
        cfg["data"][split] = new
    report = compare_to_golden(golden, _refit(tmp_path, cfg, "gain"))
    moved = {c.name: c.moved_sigma for c in report.parameters}
    assert not report.passed and moved["k_cable"] > 4, report.table()
    assert all(moved[p] < 1 for p in PITCH_ONLY), report.table()


HERE = None  # compare_to_golden's default: this platform


def _doc(value: float = 1.0, mse: float = 1.0, success: bool = True) -> dict:
    return {"success": success, "model": "m", "mse": {"train": {"y": mse}},
            "parameters": [{"name": "a", "value": value, "stderr": 0.01, "free": True, "unit": "-"}]}


def test_same_platform_tolerance_catches_a_half_sigma_shift():
    """A deterministic refit repeats the golden fit to the last digits: 0.5σ (and 0.01σ) is a regression."""
    golden = golden_from_result("g", "c.yaml", _doc())
    assert golden["format"] == "trms-id-golden-2" and set(golden["platform"]) >= {"system", "machine", "casadi"}
    assert compare_to_golden(golden, _doc()).passed  # 0.00σ
    assert compare_to_golden(golden, _doc(1.0 + 1e-7)).passed  # the last digits of a converged solve
    for shift in (0.5, 0.01):  # σ = 0.01
        report = compare_to_golden(golden, _doc(1.0 + shift * 0.01))
        assert report.failed_parameters == ("a",), report.table()
        assert "same-platform tolerance" in report.table() and "REGRESSED" in report.table()
    assert not compare_to_golden(golden, _doc(mse=1.0 + 1e-4)).passed  # an MSE 0.01 % larger
    # the old rule (4σ + 1e-4·|value|) let a 3σ bug pass; it no longer does, on either platform basis
    three_sigma = _doc(1.03)
    assert not compare_to_golden(golden, three_sigma).passed
    assert not compare_to_golden(golden, three_sigma, platform={"system": "elsewhere"}).passed


def test_cross_platform_tolerance_is_looser_and_says_why():
    golden = golden_from_result("g", "c.yaml", _doc())
    other = {**golden["platform"], "casadi": "0.0.0"}
    ok = compare_to_golden(golden, _doc(1.0 + 0.2 * 0.01), platform=other)
    assert ok.passed and "cross-platform tolerance (casadi" in ok.table()
    assert compare_to_golden(golden, _doc(1.0 + 0.3 * 0.01), platform=other).failed_parameters == ("a",)
    assert not compare_to_golden(golden, _doc(1.0 + 0.2 * 0.01)).passed  # same platform: 0.2σ is too much
    assert compare_to_golden(golden, _doc(mse=1.01), platform=other).passed
    assert not compare_to_golden(golden, _doc(mse=1.03), platform=other).passed
    # a golden file without a platform (or in the old format) is compared with the cross-platform tolerance
    legacy = {**golden, "format": "trms-id-golden-1", "tolerance": {"n_sigma": 4.0, "rel_floor": 1e-4}}
    legacy.pop("platform")
    report = compare_to_golden(legacy, _doc(1.0 + 3 * 0.01))
    assert not report.passed and "records no platform" in report.basis  # its stored 4σ is not honoured


def test_tolerance_overrides_and_structural_problems():
    golden = golden_from_result("g", "c.yaml", _doc(), {"same_platform": {"n_sigma": 3.0, "rel": 0.0}})
    assert compare_to_golden(golden, _doc(1.029)).passed
    assert compare_to_golden(golden, _doc(1.031)).failed_parameters == ("a",)
    assert golden_from_result("g", "c.yaml", _doc(), {"n_sigma": 4.0})["tolerance"]["same_platform"]["n_sigma"] == 1e-3
    assert not compare_to_golden(golden, _doc(success=False)).passed
    missing = compare_to_golden(golden, {**_doc(), "parameters": []})
    assert any("missing" in p for p in missing.problems)
    assert compare_to_golden(golden, _doc()).to_dict()["passed"] is True


def test_update_shows_a_diff_and_missing_golden_is_an_error(tmp_path, capsys):
    cfg = _quickstart(tmp_path)
    path = tmp_path / "quickstart.yaml"
    path.write_text(yaml.safe_dump(cfg))
    gdir = tmp_path / "golden"
    assert main(["regress", str(path), "--golden", str(gdir), "--quiet"]) == 2
    assert "create it with --update" in capsys.readouterr().err
    assert main(["regress", str(path), "--golden", str(gdir), "--update", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "updated" in out and f'+  "format": "{GOLDEN_FORMAT}"' in out
    assert main(["regress", "--golden", str(gdir), "--quiet"]) == 0
