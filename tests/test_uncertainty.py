"""Covariance methods (Gauss–Newton, sandwich, HAC, block bootstrap): scores, coverage on coloured noise, config."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from trms_id.cli import main
from trms_id.config import load_config
from trms_id.data import write_dataset
from trms_id.data.synthetic import make_synthetic
from trms_id.errors import ConfigError, EstimationError
from trms_id.estimation import EstimationOptions, EstimationProblem, Experiment, UncertaintyOptions
from trms_id.estimation.bootstrap import circular_block_indices
from trms_id.estimation.scores import check_scores, sample_scores
from trms_id.estimation.uncertainty import ar1_bandwidth, long_run_covariance
from trms_id.models.registry import build_model, load_system_file

MODELS = Path(__file__).resolve().parent / "models"
TRUTH = {"K": 2.0, "T": 0.5, "b": 0.1}
START = {"K": 1.5, "T": 0.8, "b": 0.0}
INPUT = {"u": {"type": "prbs", "frequency": 2.0, "order": 9, "amplitude": 1.0, "seed": 1}}


@pytest.fixture(scope="module")
def lag_model():
    return build_model(load_system_file(MODELS / "first_order.py"))


def _experiment(model, seed, phi, duration=25.0):
    """A PRBS-driven record of the first-order lag; AR(1) noise (pole phi) on the output, or white for phi = 0."""
    noise = {"y": {"sigma": 0.02}} if phi == 0 else {"y": {"ar1_sigma": 0.05, "ar1_phi": phi, "sigma": 0.005}}
    ds = make_synthetic(model, inputs=INPUT, true_params=TRUTH, noise=noise, seed=seed, duration=duration, dt=0.05)
    return Experiment(name=f"lag{seed}", t=ds.t, u=ds.columns(("u",)), y=ds.columns(("y",)), outputs=("y",),
                      x0={"x": 0.0}, x0_free="none")


def _fit(model, exp, **unc):
    opts = EstimationOptions(uncertainty=UncertaintyOptions(**unc))
    return EstimationProblem(model, exp, model.parameters.with_values(START), opts).solve()


def test_scores_sum_to_the_gradient_and_white_noise_sandwich_matches_gauss_newton(lag_model):
    exp = _experiment(lag_model, 0, 0.0)
    p = EstimationProblem(lag_model, exp, lag_model.parameters.with_values(START))
    res = p.solve()
    assert res.success
    ss = p._ss_analysis
    w = np.array([e.value for e in res.estimates]) / p._typical
    scores = sample_scores(ss, w)
    assert scores[0].shape == (exp.n, 3)
    assert check_scores(ss, w, scores) < 1e-6  # Σ_t s_t is the single-shooting gradient Jᵀr
    # Away from the optimum the gradient is large: the check compares real numbers, not two zeros.
    w_off = w * 1.2
    assert check_scores(ss, w_off, sample_scores(ss, w_off)) < 1e-6
    sw = _fit(lag_model, exp, method="sandwich")
    for e in sw.estimates:
        assert e.stderr == pytest.approx(e.stderr_gauss_newton, rel=0.2), e.name
    assert sw.uncertainty_method == "sandwich"


def test_hac_covers_truth_on_ar1_noise_where_gauss_newton_does_not(lag_model):
    """16 seeds × 3 parameters, AR(1) pole 0.9: nominal 95 % intervals (the calibration script runs 200 seeds)."""
    hac, gn = [], []
    for seed in range(16):
        res = _fit(lag_model, _experiment(lag_model, seed, 0.9), method="hac")
        assert res.success and res.uncertainty_method == "hac"
        for e in res.estimates:
            hac.append(abs(e.value - TRUTH[e.name]) <= 1.96 * e.stderr)
            gn.append(abs(e.value - TRUTH[e.name]) <= 1.96 * e.stderr_gauss_newton)
    assert np.mean(hac) >= 0.8, np.mean(hac)
    assert np.mean(gn) <= 0.65, np.mean(gn)


def test_hac_is_close_to_gauss_newton_on_white_noise(lag_model):
    ratios = []
    for seed in range(4):
        res = _fit(lag_model, _experiment(lag_model, seed, 0.0), method="hac")
        ratios += [e.stderr / e.stderr_gauss_newton for e in res.estimates]
    assert 0.8 < min(ratios) and max(ratios) < 1.25, ratios


def test_hac_standard_errors_under_cvodes_equal_those_under_rk4(lag_model):
    """The HAC score sweep differentiates the interval functions; under CVODES they are an MX graph, which
    cannot be differentiated with respect to a slice of the sweep's state (every HAC analysis failed there, and
    the fit read ``unreliable``). Same fit, same data: CVODES's HAC errors match RK4's (both integrate the lag
    accurately at this step)."""
    from trms_id.integrators import IntegratorOptions

    exp = _experiment(lag_model, 0, 0.9)
    out = {}
    for method, sub in (("rk4", 4), ("cvodes", 1)):
        opts = EstimationOptions(uncertainty=UncertaintyOptions(method="hac"),
                                 integrator=IntegratorOptions(method=method, substeps=sub))
        res = EstimationProblem(lag_model, exp, lag_model.parameters.with_values(START), opts).solve()
        assert res.success and res.uncertainty_method == "hac", (method, res.message)
        assert "uncertainty analysis failed" not in res.message
        out[method] = {e.name: (e.value, e.stderr) for e in res.estimates}
    for name, (v, se) in out["rk4"].items():
        v2, se2 = out["cvodes"][name]
        assert v2 == pytest.approx(v, rel=1e-3) and se2 == pytest.approx(se, rel=0.02), name


def test_long_run_covariance_of_an_ar1_series_matches_theory():
    """Long-run variance of AR(1) x_t = φx_{t−1} + e_t is σ²/(1−φ)² per sample (sum scale: × T)."""
    rng = np.random.default_rng(3)
    phi, T = 0.8, 20000
    e = rng.normal(size=T)
    x = np.zeros(T)
    for t in range(1, T):
        x[t] = phi * x[t - 1] + e[t]
    for prewhiten in (True, False):
        S, info = long_run_covariance(x[:, None], prewhiten=prewhiten)
        assert S[0, 0] / T == pytest.approx(1.0 / (1 - phi) ** 2, rel=0.15), info
    # Andrews' plug-in grows with the persistence and with T^(1/3)
    assert ar1_bandwidth(x) > ar1_bandwidth(e) + 5
    assert ar1_bandwidth(rng.normal(size=8000)) < 3


def test_circular_blocks_wrap_and_keep_runs():
    rng = np.random.default_rng(0)
    idx = circular_block_indices(10, 4, rng)
    assert idx.size == 10 and idx.min() >= 0 and idx.max() <= 9
    d = np.diff(idx)
    # within a block consecutive samples follow each other (mod 10)
    assert np.all((d[:3] == 1) | (d[:3] == -9))


@pytest.mark.slow
def test_block_bootstrap_widens_intervals_on_coloured_noise_and_is_seeded(lag_model):
    exp = _experiment(lag_model, 5, 0.9, duration=20.0)
    res = _fit(lag_model, exp, method="block_bootstrap", resamples=16, seed=4)
    d = res.uncertainty_details
    assert res.uncertainty_method == "block_bootstrap"
    assert d["converged"] >= 14 and d["resamples"] == 16 and d["block_length"][0] > 5
    for e in res.estimates:
        assert e.stderr > 1.8 * e.stderr_gauss_newton, (e.name, e.stderr, e.stderr_gauss_newton)
    again = _fit(lag_model, exp, method="block_bootstrap", resamples=16, seed=4)
    assert [e.stderr for e in again.estimates] == [e.stderr for e in res.estimates]


def test_uncertainty_options_refuse_unknown_and_foreign_keys():
    with pytest.raises(EstimationError, match="options.uncertainty.method"):
        UncertaintyOptions(method="jackknife")
    with pytest.raises(EstimationError, match=r"estimation.uncertainty.resamples: not an option of method 'hac'"):
        UncertaintyOptions.from_mapping({"method": "hac", "resamples": 10})
    with pytest.raises(EstimationError, match="resamples"):
        UncertaintyOptions(method="block_bootstrap", resamples=1)
    assert UncertaintyOptions.from_mapping({"method": "hac", "bandwidth": "auto"}).bandwidth is None


def _write_config(tmp_path, lag_model, uncertainty):
    ds = make_synthetic(lag_model, inputs=INPUT, true_params=TRUTH, noise={"y": {"sigma": 0.02}}, seed=1,
                        duration=10.0, dt=0.05, name="lag")
    path = write_dataset(ds, tmp_path)
    cfg = {"name": "lag", "model": {"file": str(MODELS / "first_order.py")},
           "parameters": {k: {"value": v} for k, v in START.items()},
           "data": {"train": [str(path)]},
           "estimation": {"initial_states": {"default": "fixed"}, "uncertainty": uncertainty},
           "report": {"folder": str(tmp_path / "run"), "plots": False}}
    p = tmp_path / "fit.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.mark.parametrize("spec, where", [({"method": "hac", "lags": 3}, "estimation.uncertainty.lags"),
                                         ({"method": "bayes"}, "estimation.uncertainty.method"),
                                         ({"method": "block_bootstrap", "resamples": 1},
                                          "estimation.uncertainty.resamples"),
                                         ({"method": "sandwich", "prewhiten": True},
                                          "estimation.uncertainty.prewhiten")])
def test_config_uncertainty_errors_name_the_key(tmp_path, lag_model, capsys, spec, where):
    cfg = _write_config(tmp_path, lag_model, spec)
    with pytest.raises(ConfigError, match=where):
        load_config(cfg)
    assert main(["fit", str(cfg), "--quiet"]) == 2
    assert where in capsys.readouterr().err


def test_report_names_the_method_and_whiteness_advice(tmp_path, lag_model):
    """Gauss–Newton on coloured residuals: the report says which method and advises hac."""
    ds = make_synthetic(lag_model, inputs=INPUT, true_params=TRUTH,
                        noise={"y": {"ar1_sigma": 0.05, "ar1_phi": 0.95, "sigma": 0.005}}, seed=2,
                        duration=20.0, dt=0.05, name="lag_coloured")
    data = write_dataset(ds, tmp_path)
    cfg = _write_config(tmp_path, lag_model, "gauss_newton")
    raw = yaml.safe_load(cfg.read_text())
    raw["data"]["train"] = [str(data)]
    cfg.write_text(yaml.safe_dump(raw))
    assert main(["fit", str(cfg), "--quiet"]) == 0  # coloured residuals are a warning, not a failure
    report = (tmp_path / "run" / "report.md").read_text()
    assert "Standard errors: Gauss–Newton" in report
    assert "training residuals are not white" in report and "estimation.uncertainty.method: hac" in report
    # with hac the report names it and does not advise switching
    raw["estimation"]["uncertainty"] = {"method": "hac"}
    raw["report"]["folder"] = str(tmp_path / "run_hac")
    cfg.write_text(yaml.safe_dump(raw))
    assert main(["fit", str(cfg), "--quiet"]) == 0
    report = (tmp_path / "run_hac" / "report.md").read_text()
    assert "Standard errors: HAC (Newey–West" in report
    assert "the hac standard errors account for serial correlation" in report
    resolved = yaml.safe_load((tmp_path / "run_hac" / "config.resolved.yaml").read_text())
    assert resolved["estimation"]["uncertainty"] == {"method": "hac", "bandwidth": "auto", "prewhiten": True}
    # the resolved config runs again as it is
    assert main(["fit", str(tmp_path / "run_hac" / "config.resolved.yaml"), "--quiet", "--out",
                 str(tmp_path / "again")]) == 0
