"""Synthetic data: simulation plumbing against analytic solutions, noise statistics, provenance, the script."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from trms_id.data import read_dataset, write_dataset
from trms_id.errors import ConfigError
from trms_id.data.inputs import time_grid
from trms_id.integrators import IntegratorOptions
from trms_id.models.base import ModelBuilder, System
from trms_id.models.registry import build_model, load_system_file, system_names
from trms_id.data.noise import SignalNoise, corrupt, parse_noise
from trms_id.simulation import simulate
from trms_id.data.synthetic import make_synthetic

ROOT = Path(__file__).resolve().parents[1]
EMPS_FILE = ROOT / "configs" / "models" / "emps.py"
SCRIPT = ROOT / "datasets" / "make_synthetic.py"


class FirstOrder(System):
    """dx/dt = −a·x + b·u_v, y = x: a step of height U gives x = (b·U/a)(1 − e^{−a t})."""

    name = "test.first_order"
    description = "first-order lag for synthetic-data tests"

    def equations(self, b: ModelBuilder, options) -> None:
        x = b.state("x", "rad", "lag state", initial=0.0)
        u = b.input("u_v", "V", "main voltage")
        a = b.parameter("a", 2.0, 0.1, 10.0, unit="1/s", description="pole", source="test")
        g = b.parameter("g", 0.5, 0.0, 5.0, unit="rad/(V·s)", description="input gain", source="test")
        b.derivative("x", -a * x + g * u)
        b.output("alpha_v", x, "rad", "measured angle")


@pytest.fixture(scope="module")
def lag():
    return build_model(FirstOrder())


def test_step_response_matches_the_analytic_solution(lag):
    ds = make_synthetic(lag, inputs={"u_v": {"type": "step", "amplitude": 2.0}}, true_params={"a": 3.0, "g": 1.2},
                        duration=2.0, dt=0.01, integrator=IntegratorOptions("rk4", substeps=4))
    expect = 1.2 * 2.0 / 3.0 * (1.0 - np.exp(-3.0 * ds.t))
    np.testing.assert_allclose(ds["alpha_v"], expect, atol=1e-9)
    np.testing.assert_array_equal(ds["u_v"], 2.0)
    assert ds.units == {"u_v": "V", "alpha_v": "rad"}
    assert ds.meta["true_parameters"] == {"a": 3.0, "g": 1.2} and ds.meta["x0"] == {"x": 0.0}


def test_experiment_drops_inputs_the_model_lacks_only_when_zero(lag):
    ds = make_synthetic(lag, "pitch_square", duration=2.0, dt=0.01)
    assert ds.names == ("u_v", "alpha_v") and ds.meta["inputs"]["dropped_zero_inputs"] == ["u_h"]
    assert ds.meta["inputs"]["experiment"]["source"] == "Rahideh Fig. 14"
    with pytest.raises(ConfigError, match=r"experiment yaw_sine\.u_h: model test\.first_order has no input 'u_h'"):
        make_synthetic(lag, "yaw_sine", duration=1.0, dt=0.01)


def test_emps_agrees_with_direct_simulation_and_records_truth(tmp_path):
    model = build_model(load_system_file(EMPS_FILE))
    rng = np.random.default_rng(5)
    u = rng.uniform(-1, 1, 501)
    truth = {"M": 80.0, "Fv": 150.0}
    ds = make_synthetic(model, inputs={"u": u}, true_params=truth, x0={"q": 0.1}, dt=0.002, name="emps_rand")
    sim = simulate(model, np.arange(501) * 0.002, {"u": u}, truth, {"q": 0.1})
    np.testing.assert_array_equal(ds["q"], sim["q"])
    np.testing.assert_array_equal(ds["u"], u)
    assert ds.meta["true_parameters"]["M"] == 80.0 and ds.meta["true_parameters"]["gtau"] == 35.15
    assert ds.meta["x0"] == {"q": 0.1, "v": 0.0} and ds.meta["model"] == "user.emps"
    assert ds.meta["inputs"] == {"specs": {"u": "array"}}
    back = read_dataset(write_dataset(ds, tmp_path))
    assert back.meta["true_parameters"] == ds.meta["true_parameters"]
    assert back.meta["structure"]["terms"]["friction"]["kind"] == "coulomb"


def test_decimation_keeps_every_kth_sample(lag):
    spec = {"u_v": {"type": "sine", "frequency": 1.0}}
    full = make_synthetic(lag, inputs=spec, duration=1.0, dt=0.001)
    dec = make_synthetic(lag, inputs=spec, duration=1.0, dt=0.001, decimate=10)
    np.testing.assert_array_equal(dec.t, full.t[::10])
    np.testing.assert_array_equal(dec["alpha_v"], full["alpha_v"][::10])
    assert dec.meta["decimate"] == 10 and dec.meta["simulation_dt"] == 0.001


def test_white_noise_statistics_and_determinism(lag):
    kw = dict(inputs={"u_v": {"type": "sine", "frequency": 0.5}}, duration=20.0, dt=0.001)
    clean = make_synthetic(lag, **kw)
    a = make_synthetic(lag, **kw, noise={"alpha_v": {"sigma": 0.01}}, seed=42)
    b = make_synthetic(lag, **kw, noise={"alpha_v": {"sigma": 0.01}}, seed=42)
    c = make_synthetic(lag, **kw, noise={"alpha_v": {"sigma": 0.01}}, seed=43)
    e = a["alpha_v"] - clean["alpha_v"]
    n = e.size
    assert abs(np.std(e) - 0.01) < 4 * 0.01 / math.sqrt(2 * n)  # 4σ of the std estimator
    assert abs(np.mean(e)) < 4 * 0.01 / math.sqrt(n)
    assert abs(np.corrcoef(e[1:], e[:-1])[0, 1]) < 4 / math.sqrt(n)  # white
    np.testing.assert_array_equal(a["alpha_v"], b["alpha_v"])
    assert not np.array_equal(a["alpha_v"], c["alpha_v"])
    np.testing.assert_array_equal(a["u_v"], clean["u_v"])  # inputs are stored exactly
    assert a.meta["noise"] == {"seed": 42, "signals": {"alpha_v": {"sigma": 0.01}}} and a.meta["seed"] == 42


def test_noise_of_a_signal_does_not_depend_on_the_others():
    x = {"p": np.zeros(1000), "q": np.zeros(1000)}
    one = corrupt(x, {"p": {"sigma": 1.0}}, seed=1, dt=0.01)
    two = corrupt(x, {"q": {"sigma": 2.0}, "p": {"sigma": 1.0}}, seed=1, dt=0.01)
    np.testing.assert_array_equal(one["p"], two["p"])
    np.testing.assert_array_equal(one["q"], 0.0)
    both = corrupt(x, {"p": {"sigma": 1.0, "ar1_sigma": 0.5, "ar1_phi": 0.9}}, seed=1, dt=0.01)
    colour = corrupt(x, {"p": {"ar1_sigma": 0.5, "ar1_phi": 0.9}}, seed=1, dt=0.01)
    np.testing.assert_allclose(both["p"], one["p"] + colour["p"], atol=1e-12)  # components add, same streams


def test_ar1_noise_has_the_stationary_variance_and_lag_one_correlation():
    n = 200_000
    out = corrupt({"y": np.zeros(n)}, {"y": {"ar1_sigma": 0.2, "ar1_phi": 0.8}}, seed=7, dt=0.01)["y"]
    phi_hat = np.dot(out[1:], out[:-1]) / np.dot(out[:-1], out[:-1])
    # Var(phi_hat) ≈ (1 − φ²)/n; the variance estimate of an AR(1) has inflation (1+φ²)/(1−φ²)
    assert abs(phi_hat - 0.8) < 4 * math.sqrt((1 - 0.64) / n)
    assert abs(np.var(out) / 0.04 - 1.0) < 4 * math.sqrt(2 * (1 + 0.64) / (1 - 0.64) / n)
    # stationary from the first sample: across many seeds, var(c[0]) = σ²
    first = np.array([corrupt({"y": np.zeros(2)}, {"y": {"ar1_sigma": 0.2, "ar1_phi": 0.8}}, s, 0.01)["y"][0]
                      for s in range(2000)])
    assert abs(np.var(first) / 0.04 - 1.0) < 4 * math.sqrt(2 / 2000)
    assert SignalNoise(ar1_sigma=1.0, ar1_tau=0.5).phi(0.01) == pytest.approx(math.exp(-0.02))


def test_encoder_quantisation():
    rng = np.random.default_rng(0)
    y = rng.uniform(-3, 3, 5000)
    q = corrupt({"a": y}, {"a": {"counts_per_rev": 4096}}, seed=0, dt=0.001)["a"]
    step = 2 * math.pi / 4096
    counts = q / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.max(np.abs(q - y)) <= step / 2 + 1e-15
    assert np.max(np.abs(q - y)) > 0.45 * step  # it really rounds
    assert parse_noise({"a": {"counts_per_rev": 4096}})["a"].step == pytest.approx(step)


@pytest.mark.parametrize("noise, match", [
    ({"alpha_v": {"sigmaa": 0.1}}, r"noise\.alpha_v\.sigmaa: unknown noise key"),
    ({"alpha_v": {"sigma": -1.0}}, r"noise\.alpha_v\.sigma: must be a finite non-negative"),
    ({"alpha_v": {"ar1_sigma": 0.1}}, r"noise\.alpha_v\.ar1_sigma: coloured noise needs ar1_phi or ar1_tau"),
    ({"alpha_v": {"ar1_sigma": 0.1, "ar1_phi": 1.0}}, r"ar1_phi: must lie in \[0, 1\)"),
    ({"alpha_v": {"counts_per_rev": 4096, "quant_step": 0.1}}, r"either counts_per_rev or quant_step"),
    ({"alpha_v": {"counts_per_rev": 10.5}}, r"counts_per_rev: expected a positive integer"),
    ({"alpha_h": {"sigma": 0.1}}, r"noise\.alpha_h: model test\.first_order has no input or output 'alpha_h'"),
])
def test_bad_noise_settings_name_the_key(lag, noise, match):
    with pytest.raises(ConfigError, match=match):
        make_synthetic(lag, inputs={"u_v": 0.0}, duration=0.1, dt=0.01, noise=noise)


def test_argument_errors(lag):
    with pytest.raises(ConfigError, match="exactly one of experiment"):
        make_synthetic(lag, "pitch_sine", inputs={"u_v": 1.0}, duration=1.0)
    with pytest.raises(ConfigError, match="duration: required"):
        make_synthetic(lag, inputs={"u_v": {"type": "step"}})
    with pytest.raises(ConfigError, match=r"no signal for model input 'u_v'"):
        make_synthetic(lag, inputs={}, duration=1.0)
    with pytest.raises(ConfigError, match="different lengths"):
        make_synthetic(build_model(load_system_file(EMPS_FILE)), inputs={"u": np.zeros(3), "v": np.zeros(4)})
    with pytest.raises(ConfigError, match="decimate"):
        make_synthetic(lag, inputs={"u_v": 1.0}, duration=1.0, dt=0.01, decimate=0)


def _script():
    spec = importlib.util.spec_from_file_location("make_synthetic_script", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_script_regenerates_bit_for_bit_and_check_detects_changes(tmp_path, capsys):
    script = _script()
    out = tmp_path / "syn"
    assert script.main(["--demo-emps", "--out", str(out)]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == ["emps_prbs.csv", "emps_prbs.yaml", "emps_sine.csv", "emps_sine.yaml"]
    assert read_dataset(out / "emps_prbs.csv").meta["noise"]["seed"] == 11
    assert script.main(["--demo-emps", "--out", str(out), "--check"]) == 0
    csv = out / "emps_sine.csv"
    raw = csv.read_bytes()
    csv.write_bytes(raw[:-2] + (b"8" if raw[-2:-1] != b"8" else b"7") + raw[-1:])  # one digit changed
    assert script.main(["--demo-emps", "--out", str(out), "--check"]) == 1
    assert "differs" in capsys.readouterr().err
    csv.write_bytes(raw)
    (out / "stale.csv").write_text("t\n")
    assert script.main(["--demo-emps", "--out", str(out), "--check"]) == 1
    assert "stale" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif("trms.newton" not in system_names() or not (ROOT / "datasets" / "synthetic").is_dir(),
                    reason="needs the TRMS models and the committed datasets/synthetic/")
def test_committed_synthetic_datasets_are_reproducible():
    assert _script().main(["--check"]) == 0
    for p in sorted((ROOT / "datasets" / "synthetic").glob("*.csv")):
        ds = read_dataset(p)
        assert ds.meta["script"] == "datasets/make_synthetic.py" and ds.dt == pytest.approx(0.02)
    total = sum(p.stat().st_size for p in (ROOT / "datasets" / "synthetic").iterdir())
    assert total < 2_000_000


def test_time_grid_used_by_synthetic_is_the_inputs_grid(lag):
    ds = make_synthetic(lag, inputs={"u_v": {"type": "square", "frequency": 1.0}}, duration=2.0, dt=0.02)
    np.testing.assert_array_equal(ds.t, time_grid(2.0, 0.02))
