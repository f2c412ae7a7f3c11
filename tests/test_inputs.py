"""Input generators and the seeds' named experiments (Rahideh Table 3, Figs 11–14; Chalupa Figs 5–6)."""

import math

import numpy as np
import pytest
from scipy.signal import chirp as scipy_chirp

from trms_id.errors import ConfigError
from trms_id.data.inputs import (experiment_inputs, generate, get_experiment, list_experiments, parse_spec, prbs_bits,
                            time_grid)

DT = 0.001


def test_time_grid_is_exact_multiples_of_dt():
    t = time_grid(2.0, 0.01)
    assert t.size == 201 and t[0] == 0.0 and t[-1] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_array_equal(t, np.arange(201) * 0.01)
    with pytest.raises(ConfigError, match="duration"):
        time_grid(-1.0)
    with pytest.raises(ConfigError, match="dt"):
        time_grid(1.0, 0.0)


def test_sine_amplitude_mean_period_and_start():
    t = time_grid(10.0, DT)
    x = generate({"type": "sine", "amplitude": 2.0, "offset": 0.5, "frequency": 0.5}, t)
    np.testing.assert_allclose(x, 0.5 + 2.0 * np.sin(math.pi * t), atol=1e-12)
    full = x[:-1]  # exactly 5 periods on a uniform grid
    assert np.mean(full) == pytest.approx(0.5, abs=1e-12)
    assert x.max() == pytest.approx(2.5, abs=1e-9) and x.min() == pytest.approx(-1.5, abs=1e-9)
    shift = 2000  # one period (2 s) in samples
    np.testing.assert_allclose(x[shift:], x[:-shift], atol=1e-12)
    y = generate({"type": "sine", "frequency": 1.0, "start": 1.0, "phase": math.pi / 2, "offset": -1.0}, t)
    assert np.all(y[t < 1.0 - 1e-9] == -1.0)
    np.testing.assert_allclose(y[t >= 1.0 - 1e-9], -1.0 + np.cos(2 * math.pi * (t[t >= 1.0 - 1e-9] - 1.0)),
                               atol=1e-12)


def test_square_levels_edges_and_duty():
    t = time_grid(10.0, DT)
    x = generate({"type": "square", "amplitude": 1.5, "offset": 0.2, "frequency": 0.5}, t)
    assert set(np.round(x, 12)) == {round(0.2 + 1.5, 12), round(0.2 - 1.5, 12)}
    # period 2 s: +A on [0, 1), -A on [1, 2); the edge sample belongs to the new level
    k1 = 1000
    assert x[k1 - 1] == pytest.approx(1.7) and x[k1] == pytest.approx(-1.3)
    assert x[2 * k1 - 1] == pytest.approx(-1.3) and x[2 * k1] == pytest.approx(1.7)
    assert np.mean(x[:-1]) == pytest.approx(0.2, abs=1e-12)
    edges = np.flatnonzero(np.diff(x)) + 1
    np.testing.assert_array_equal(edges, np.arange(1, 11) * k1)  # t = 10 s is the last sample
    y = generate({"type": "square", "frequency": 1.0, "duty": 0.25}, t)
    assert np.mean(y[:-1] > 0) == pytest.approx(0.25, abs=1e-12)


@pytest.mark.parametrize("dt", [0.001, 0.003, 0.01, 0.02])
def test_square_and_prbs_edges_land_on_samples_despite_rounding(dt):
    # Half-periods of m samples: t·f then lands within rounding of a half-integer, where a naive
    # floor() puts hundreds of these edges one sample late (checked while writing this test).
    k = np.arange(3000)
    t = k * dt
    for m in range(1, 80):
        f = 1.0 / (2 * m * dt)
        x = generate({"type": "square", "frequency": f}, t)
        np.testing.assert_array_equal(x, np.where((k // m) % 2 == 0, 1.0, -1.0), err_msg=f"m={m}")
        y = generate({"type": "prbs", "frequency": 2 * f, "order": 3}, t)
        assert np.all(np.flatnonzero(np.diff(y)) % m == m - 1), f"m={m}"


def test_step_before_at_and_after_start():
    t = time_grid(2.0, 0.1)
    x = generate({"type": "step", "amplitude": 2.0, "offset": -0.5, "start": 0.3, "stop": 1.5}, t)
    expect = np.where((t >= 0.3 - 1e-9) & (t < 1.5 - 1e-9), 1.5, -0.5)
    np.testing.assert_array_equal(x, expect)
    assert x[3] == 1.5 and x[2] == -0.5 and x[15] == -0.5 and x[14] == 1.5


@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_agrees_with_scipy_and_holds_final_frequency(method):
    t = time_grid(12.0, DT)
    x = generate({"type": "chirp", "f0": 0.2, "f1": 3.0, "sweep_time": 10.0, "method": method}, t)
    ref = scipy_chirp(t, f0=0.2, t1=10.0, f1=3.0, method=method, phi=-90)  # phi=-90°: a sine
    sweep = t <= 10.0
    np.testing.assert_allclose(x[sweep], ref[sweep], atol=1e-9)
    # after the sweep: a 3 Hz sine, zero crossings every 1/6 s
    tail = t > 10.2
    zc = t[tail][1:][np.diff(np.signbit(x[tail])) != 0]
    np.testing.assert_allclose(np.diff(zc), 1 / 6, atol=2 * DT)


def test_multisine_spectrum_period_peak_and_seed():
    P = 4.0
    spec = {"type": "multisine", "amplitude": 0.8, "band": [0.5, 3.0], "period": P, "seed": 7}
    t = time_grid(2 * P, DT)
    x = generate(spec, t)
    n = int(round(P / DT))
    np.testing.assert_allclose(x[n:2 * n], x[:n], atol=1e-12)  # periodic with P
    X = np.abs(np.fft.rfft(x[:n])) / n
    lines = np.arange(2, 13)  # k/P in [0.5, 3] Hz → k = 2..12
    np.testing.assert_allclose(X[lines], X[lines][0], rtol=1e-9)  # equal amplitudes
    others = np.delete(np.arange(X.size), lines)
    assert np.max(X[others]) < 1e-10 * X[lines][0]
    assert 0.95 * 0.8 <= np.max(np.abs(x)) <= 1.01 * 0.8
    assert np.mean(x[:n]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(generate(spec, t), x)  # same seed → same signal
    assert not np.allclose(generate({**spec, "seed": 8}, t), x)
    np.testing.assert_array_equal(generate(spec, t[:1234]), x[:1234])  # scaling independent of the grid
    sch = generate({**spec, "phases": "schroeder"}, t)
    assert np.max(np.abs(sch)) == pytest.approx(0.8, rel=0.01)


@pytest.mark.parametrize("order", range(2, 17))
def test_prbs_is_a_maximal_length_sequence(order):
    N = (1 << order) - 1
    s = 2.0 * prbs_bits(order, N, seed=order) - 1.0
    # circular autocorrelation of an m-sequence: N at lag 0, -1 at every other lag
    r = np.real(np.fft.ifft(np.abs(np.fft.fft(s)) ** 2))
    assert r[0] == pytest.approx(N)
    np.testing.assert_allclose(r[1:], -1.0, atol=1e-6)
    assert np.sum(s > 0) == (N + 1) // 2


@pytest.mark.slow
@pytest.mark.parametrize("order", range(17, 21))
def test_prbs_long_registers_are_maximal(order):
    N = (1 << order) - 1
    s = 2.0 * prbs_bits(order, N, seed=1) - 1.0
    r = np.real(np.fft.ifft(np.abs(np.fft.fft(s)) ** 2))
    np.testing.assert_allclose(r[1:], -1.0, atol=1e-4)


def test_prbs_signal_levels_bit_length_period_and_seed():
    t = time_grid(3.0, DT)
    spec = {"type": "prbs", "amplitude": 0.5, "offset": 1.0, "frequency": 50.0, "order": 5, "seed": 3}
    x = generate(spec, t)
    assert set(x) == {0.5, 1.5}
    edges = np.flatnonzero(np.diff(x)) + 1
    assert np.all(edges % 20 == 0)  # changes only at bit boundaries (1/50 s = 20 samples)
    period = 31 * 20
    np.testing.assert_array_equal(x[period:], x[:-period])
    np.testing.assert_array_equal(generate(spec, t), x)
    other = generate({**spec, "seed": 4}, t)
    assert not np.array_equal(other, x)
    bits = (x[::20][:31] > 1.0).astype(int)
    bits_other = (other[::20][:31] > 1.0).astype(int)
    assert any(np.array_equal(np.roll(bits, k), bits_other) for k in range(31))  # a shift of the same sequence


def test_sum_of_specs_and_constant():
    t = time_grid(1.0, 0.01)
    x = generate([{"type": "constant", "value": 1.0}, {"type": "sine", "frequency": 1.0, "amplitude": 0.1}, 0.5], t)
    np.testing.assert_allclose(x, 1.5 + 0.1 * np.sin(2 * math.pi * t), atol=1e-12)


@pytest.mark.parametrize("spec, match", [
    ({"type": "sine", "frequency": 1.0, "amplitud": 1.0}, r"input\.amplitud: unknown key for a sine input"),
    ({"type": "sawtooth"}, r"input\.type: unknown input type 'sawtooth'"),
    ({"frequency": 1.0}, r"input: missing key 'type'"),
    ({"type": "sine"}, r"input\.frequency: required"),
    ({"type": "sine", "frequency": -1.0}, r"input\.frequency: must be positive"),
    ({"type": "sine", "frequency": "1"}, r"input\.frequency: expected a number"),
    ({"type": "square", "frequency": 1.0, "duty": 1.0}, r"input\.duty"),
    ({"type": "step", "start": 2.0, "stop": 1.0}, r"input\.stop: must be after start"),
    ({"type": "chirp", "f0": 1.0, "f1": 2.0, "sweep_time": 1.0, "method": "cubic"}, r"input\.method"),
    ({"type": "multisine", "band": [0.01, 0.02], "period": 10.0}, r"input\.band: no harmonic"),
    ({"type": "multisine", "band": 3.0}, r"input\.band: expected \[f_lo, f_hi\]"),
    ({"type": "prbs", "frequency": 10.0, "order": 40}, r"input\.order"),
    ({"type": "prbs", "frequency": 10.0, "seed": -1}, r"input\.seed"),
    ({"type": "prbs", "frequency": 10.0, "seed": 1.5}, r"input\.seed"),
])
def test_bad_specs_raise_config_error_naming_the_key(spec, match):
    with pytest.raises(ConfigError, match=match):
        generate(spec, time_grid(1.0))


def test_error_path_prefix_is_used():
    with pytest.raises(ConfigError, match=r"experiment\.u_v\.typo"):
        parse_spec({"type": "step", "typo": 1}, "experiment.u_v")


# Rahideh Table 3, retyped independently from models.md §3e: (main type, f, amp, tail type, f, amp)
TABLE3 = {
    1: ("sine", 0.5, 1.0, "sine", 0.5, 0.5),
    2: ("sine", 1.0, 2.5, "sine", 1.0, 2.5),
    3: ("square", 0.2, 1.0, "square", 0.5, 1.5),
    4: ("sine", 0.5, 1.5, "square", 0.5, 1.5),
    5: ("square", 0.2, 1.0, "sine", 0.5, 2.0),
}


def _reference(kind, f, a, t):
    if kind == "sine":
        return a * np.sin(2 * math.pi * f * t)
    # square: +a on the first half of each period
    frac = np.mod(t * f + 1e-9, 1.0)
    return np.where(frac < 0.5, a, -a)


@pytest.mark.parametrize("mode", sorted(TABLE3))
def test_rahideh_modes_match_table_3(mode):
    mt, mf, ma, tt, tf, ta = TABLE3[mode]
    name = f"rahideh_mode_{mode}"
    exp = get_experiment(name)
    assert f"Table 3, mode {mode}" in exp.source and exp.model == "trms.newton"
    t, u = experiment_inputs(name, duration=10.0, dt=0.01)
    assert set(u) == {"u_v", "u_h"} and t.size == 1001
    np.testing.assert_allclose(u["u_v"], _reference(mt, mf, ma, t), atol=1e-12)
    np.testing.assert_allclose(u["u_h"], _reference(tt, tf, ta, t), atol=1e-12)


@pytest.mark.parametrize("name, driven, kind, f, a, model", [
    ("yaw_sine", "u_h", "sine", 0.2, 1.0, "trms.horizontal"),
    ("yaw_square", "u_h", "square", 0.1, 0.3, "trms.horizontal"),
    ("pitch_sine", "u_v", "sine", 0.02, 1.0, "trms.vertical"),
    ("pitch_square", "u_v", "square", 0.1, 1.0, "trms.vertical"),
])
def test_one_dof_experiments(name, driven, kind, f, a, model):
    exp = get_experiment(name)
    assert exp.model == model and exp.source.startswith("Rahideh Fig.")
    t, u = experiment_inputs(name, dt=0.01)
    assert t[-1] == pytest.approx(exp.duration)
    np.testing.assert_allclose(u[driven], _reference(kind, f, a, t), atol=1e-12)
    other = "u_v" if driven == "u_h" else "u_h"
    assert np.all(u[other] == 0.0)


def test_chalupa_steps():
    t, u = experiment_inputs("chalupa_main_step", dt=0.01)
    assert np.all(u["u_h"] == 0.0) and u["u_v"][0] == 0.0 and u["u_v"][-1] == 1.0
    t, u = experiment_inputs("chalupa_tail_step", dt=0.01)
    assert np.all(u["u_v"] == 0.0) and u["u_h"][0] == 0.0 and u["u_h"][-1] == 2.0
    assert get_experiment("chalupa_tail_step").source == "Chalupa Fig. 6"


def test_experiment_registry():
    names = list_experiments()
    assert names[:5] == [f"rahideh_mode_{k}" for k in range(1, 6)]
    assert {"yaw_sine", "yaw_square", "pitch_sine", "pitch_square", "chalupa_main_step",
            "chalupa_tail_step"} <= set(names)
    get_experiment("rahideh_mode_3").inputs["u_v"]["amplitude"] = 99.0  # a copy: the registry is untouched
    assert get_experiment("rahideh_mode_3").inputs["u_v"]["amplitude"] == 1.0
    with pytest.raises(ConfigError, match=r"unknown experiment 'mode_9' \(known: rahideh_mode_1"):
        experiment_inputs("mode_9")
