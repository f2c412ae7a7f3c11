"""Closing the loop on user models nobody here named (issue 13 items 4 and 8).

Each test writes data with the project's own simulator from a declared truth and seed — a user model with one
effect it lacks — runs ``discover`` from the plain model with the tool's defaults, and compares what is found
and its fitted value with that truth:

* a DC motor whose shaft speed has no position state (Coulomb friction on a speed: before speeds without a
  position were velocities the library had no friction candidate and named a dead-zone of the voltage);
* a pendulum behind a 50 ms transport delay and a heated block behind a 25 s heater lag, neither on the
  candidates' time grid (before the refit fitted the delay and the lag themselves it blended two grid
  signals: a lag won over the true delay, and the lag read 25.9 s with an interval that excluded 25 s);
* the heated block behind a 100 s delay or a 150 s lag, beyond the grid's longest point (before stop 25 the
  scored blend weight above 1 read as the wrong sign, the effect was never refitted, and the verdict was
  ``unexplained``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trms_id.data.synthetic import make_synthetic
from trms_id.discovery import DiscoveryOptions, ModelSpec, discover
from trms_id.estimation import EstimationOptions, Experiment
from trms_id.models.registry import load_system_file

MODELS = Path(__file__).resolve().parent / "models"


def _splits(spec: ModelSpec, truth: dict, inputs, outputs, sigma, *, duration: float, dt: float, x0=None):
    """Two training records and one validation record, seeds 1–3, inputs[k] the input specs of record k."""
    model = spec.build()
    splits, seed = {"train": [], "validation": []}, 1
    for split, n in (("train", 2), ("validation", 1)):
        for _ in range(n):
            ds = make_synthetic(model, inputs=inputs(seed), true_params=truth, duration=duration, dt=dt, x0=x0,
                                noise={o: {"sigma": sigma[o]} for o in outputs}, seed=seed, name=f"{split}{seed}")
            splits[split].append(Experiment(ds.name, ds.t, ds.columns(list(model.input_names)),
                                            ds.columns(list(outputs)), tuple(outputs), {}, "all"))
            seed += 1
    return splits


def _discover(system, splits, sigma):
    spec = ModelSpec(system)
    return discover(spec, spec.build().parameters, splits, EstimationOptions(shooting_interval=10, noise_sigma=sigma),
                    DiscoveryOptions(workers=1))


MOTOR_SIGMA = {"speed": 0.3, "current": 0.01}


def _motor_with_coulomb(motor, true: dict):
    """Training and validation records of ``motor`` with Coulomb friction on its shaft speed w (T_c = fc_w·J)."""
    truth = ModelSpec(motor, effects=({"kind": "friction.coulomb", "role": "velocity", "state": "w",
                                       "viscous": False, "width": 0.5, "upper": 1000.0},))
    return _splits(truth, true, lambda k: {"V": [
        {"type": "square", "amplitude": 4.0, "frequency": 0.4},
        {"type": "multisine", "amplitude": 3.0, "band": [0.1, 5.0], "period": 5.0, "seed": k}]},
        ("speed", "current"), MOTOR_SIGMA, duration=5.0, dt=0.004)


def test_discover_finds_coulomb_friction_on_a_speed_only_motor():
    motor = load_system_file(MODELS / "dc_motor.py")
    true = {"R": 2.0, "L": 0.08, "K": 0.05, "J": 1.5e-4, "bv": 2e-4, "fc_w": 80.0}  # T_c = fc_w·J = 0.012 N·m
    res = _discover(motor, _motor_with_coulomb(motor, true), MOTOR_SIGMA)
    assert res.verdict == "found" and res.found[0] == "coulomb@w", (res.verdict, res.found)
    fitted = res.final_result.parameters.value_dict()
    assert fitted["fc_w"] * fitted["J"] == pytest.approx(0.012, rel=0.05)  # T_c = (T_c/J)·J
    assert fitted["bv"] == pytest.approx(true["bv"], rel=0.2)  # no longer absorbing the friction


def _heated_block(kind: str, time: float):
    """An OFF_GRID case: the heated block behind a heater delay or lag of ``time`` seconds, PRBS duty at 2 s."""
    option, param = {"delay": ("delay", "tau_d_duty"), "lag": ("time_constant", "T_lag_duty")}[kind]
    return ("heated_block.py", {"kind": f"input.{kind}", option: time, "exact": True, "role": "input", "input": "duty"},
            {"a": 0.12, "tau": 240.0, "T_amb": 21.0, param: time},
            lambda k: {"duty": [{"type": "prbs", "amplitude": 0.5, "offset": 0.5, "frequency": 0.01, "order": 7,
                                 "seed": k}]},
            {"temp": 0.05}, {"duration": 1500.0, "dt": 2.0, "x0": {"T": 21.0}}, (f"{kind}@duty", param))


OFF_GRID = {
    # a pendulum behind a 50 ms transport delay (grid points 10, 30, 100 ms …)
    "delay": ("pendulum.py", {"kind": "input.delay", "delay": 0.05, "exact": True, "role": "input", "input": "u"},
              {"g": 5.0, "w0": 4.5, "d": 0.35, "tau_d_u": 0.05},
              lambda k: {"u": [{"type": "multisine", "amplitude": 2.0, "band": [0.05, 3.0], "period": 10.0,
                                "seed": k}]},
              {"angle": 0.002}, {"duration": 10.0, "dt": 0.01}, ("delay@u", "tau_d_u")),
    # a heated block behind a 25 s heater lag (grid points 20 s, 60 s)
    "lag": _heated_block("lag", 25.0),
    # ... behind a 100 s transport delay or a 150 s heater lag, beyond the grid's longest point (60 s): scored
    # there, the blend weight wants more than the whole grid point, which is no wrong sign (the refit fits the time)
    "long_delay": _heated_block("delay", 100.0),
    "long_lag": _heated_block("lag", 150.0),
}


@pytest.mark.parametrize("case", sorted(OFF_GRID))
def test_discover_fits_an_off_grid_delay_or_lag_itself(case):
    """The refit fits the time itself: its value and 95 % interval are the delay's (the lag's) and hold the truth,
    and the validation error reaches the noise floor (Σ MSE/σ² ≈ 1), which a blend of two grid signals does not."""
    file, effect, true, inputs, sigma, grid, (name, param) = OFF_GRID[case]
    system = load_system_file(MODELS / file)
    splits = _splits(ModelSpec(system, effects=(effect,)), true, inputs, tuple(sigma), sigma, **grid)
    res = _discover(system, splits, sigma)
    assert res.verdict == "found" and res.found[0] == name, (res.verdict, res.found)
    est = {e.name: e for e in res.final_result.estimates}[param]
    assert est.value == pytest.approx(true[param], rel=0.03)
    lo, hi = est.interval95
    assert lo <= true[param] <= hi
    assert res.after.score("validation", sigma) < 1.3


CONFOUNDED_BLOCK = '''
from trms_id.models.base import System


class Block(System):
    name = "user.block_cpr"
    description = "heated block written with capacity, resistance and power: only P/C and R·C are determined"

    def equations(self, b, options):
        T = b.state("T", "degC", "block temperature", initial=20.0)
        duty = b.input("duty", "-", "heater duty")
        C = b.parameter("C", 200.0, 1.0, 1e5, unit="J/K")
        R = b.parameter("R", 1.0, 0.01, 100.0, unit="K/W")
        P = b.parameter("P", 40.0, 1.0, 1000.0, unit="W")
        Ta = b.parameter("T_amb", 20.0, -20.0, 50.0, unit="degC")
        b.derivative("T", (P * duty - (T - Ta) / R) / C)
        b.output("temp", T, "degC", "thermocouple")


SYSTEM = Block()
'''


def test_the_discovery_report_says_which_nominal_parameters_the_data_do_not_determine(tmp_path):
    """A user model with one parameter too many (C, R, P where only P/C and R·C show in the outputs): the verdict
    is unaffected, and the report and discovery.json say that the parameter table must not be read, as `fit` does."""
    import json

    from trms_id.reporting.discovery_report import write_discovery

    path = tmp_path / "block.py"
    path.write_text(CONFOUNDED_BLOCK)
    system = load_system_file(path)
    sigma = {"temp": 0.05}
    splits = _splits(ModelSpec(system), {"C": 250.0, "R": 1.2, "P": 50.0, "T_amb": 21.0},
                     lambda k: {"duty": [{"type": "prbs", "amplitude": 0.5, "offset": 0.5, "frequency": 0.01,
                                          "order": 7, "seed": k}]}, ("temp",), sigma, duration=1000.0, dt=2.0,
                     x0={"T": 21.0})
    res = _discover(system, splits, sigma)
    assert res.verdict in ("nothing_missing", "unexplained"), res.verdict  # nothing was left out
    write_discovery(tmp_path / "run", res, plots=False)
    doc = json.loads((tmp_path / "run" / "discovery.json").read_text())
    (msg,) = doc["nominal_parameters"]["not_determined"]["before"]
    assert "C, R and P are confounded" in msg
    assert "**Not determined by the data (before and after):** C, R and P are confounded" in \
        (tmp_path / "run" / "report.md").read_text()


@pytest.mark.parametrize("substeps", [1, 2])
def test_the_delay_candidate_is_never_shorter_than_rk4_can_integrate(substeps):
    """The Padé delay's poles (−3 ± i√3)/τ need τ ≥ 1.22 RK4 steps. With one step per sample (the default
    integrator) the library's shortest delay was one sample, its simulation diverged, and the delay refit of a
    user DC motor at 250 Hz ended `Invalid_Number_Detected` on every record. Now the shortest delay of the grid
    (and the refit's start) is 1.25 steps when a sample is fewer, and the augmented model integrates; at one
    sample and one step per sample it does not."""
    import numpy as np

    from trms_id.data.inputs import generate
    from trms_id.effects import library_for, signal_scales
    from trms_id.integrators import IntegratorOptions
    from trms_id.simulation import simulate

    motor = load_system_file(MODELS / "dc_motor.py")
    model = ModelSpec(motor).build()
    dt = 0.004
    t = np.arange(0.0, 2.0, dt)
    u = generate({"type": "square", "amplitude": 4.0, "frequency": 2.0}, t, "V")
    integ = IntegratorOptions(method="rk4", substeps=substeps)
    scales = signal_scales(model, t, u=u[:, None], integrator=integ)
    eff = library_for(model, ModelSpec(motor), scales=scales)["delay@V"]
    shortest = eff.grid["delay"][0]
    assert shortest == (pytest.approx(1.25 * dt) if substeps == 1 else pytest.approx(dt))  # one sample when stable
    assert eff.refine["delay"] == shortest

    def final_speed(delay: float) -> float:
        aug = ModelSpec(motor, effects=(eff.spec({"delay": delay}),)).build()
        sim = simulate(aug, t, u[:, None], aug.parameters.value_dict() | {"tau_d_V": delay}, integrator=integ)
        return float(sim["w"][-1])

    assert abs(final_speed(shortest)) < 200.0  # rad/s; the motor's no-load speed is V/K = 80 rad/s
    if substeps == 1:
        assert not abs(final_speed(dt)) < 1e6  # one sample, what the grid used to start from: diverged


TWO_LAGS = '''
from trms_id.models.base import System


class TwoLags(System):
    name = "user.two_lags{suffix}"
    description = "two first-order lags{what}"

    def equations(self, b, options):
        x1 = b.state("x1", "m", "first level")
        x2 = b.state("x2", "m", "second level")
        u1 = b.input("u1", "m", "first command")
        u2 = b.input("u2", "m", "second command")
        t1 = b.parameter("tau1", 1.0, 0.05, 20.0, unit="s")
        t2 = b.parameter("tau2", 2.0, 0.05, 20.0, unit="s")
        b.derivative("x1", (u1 - x1) / t1)
        b.derivative("x2", (u2 - x2) / t2{coupling})
        b.output("y1", x1, "m", "first sensor")
        b.output("y2", x2, "m", "second sensor")


SYSTEM = TwoLags()
'''


def test_a_failed_nominal_says_where_it_cannot_follow_the_data(tmp_path):
    """The nominal fit that does not converge is never blamed on an effect, but the report says where the stopped
    fit cannot follow the data: the record and output that carry the cost, and a residual that follows an input the
    model does not connect to that output (here the truth drives x2 by u1 as well; the user model does not). The
    nominal is made to fail by an iteration cap of 2."""
    import json

    import numpy as np

    from trms_id.reporting.discovery_report import write_discovery

    truth_file, plain_file = tmp_path / "truth.py", tmp_path / "plain.py"
    truth_file.write_text(TWO_LAGS.format(suffix="_truth", what=", the second also driven by u1",
                                          coupling=" + 0.8 * u1 / t2"))
    plain_file.write_text(TWO_LAGS.format(suffix="", what="", coupling=""))
    truth, plain = ModelSpec(load_system_file(truth_file)), load_system_file(plain_file)
    sigma = {"y1": 0.01, "y2": 0.01}

    def inputs(k):  # records alternate: u1 steps with u2 at rest, then u2 steps with u1 at rest
        steps = {"type": "square", "amplitude": 1.0, "frequency": 0.05}
        rest = {"type": "constant", "value": 0.0}
        return {"u1": [steps], "u2": [rest]} if k % 2 else {"u1": [rest], "u2": [steps]}

    splits = _splits(truth, {"tau1": 1.5, "tau2": 3.0}, inputs, ("y1", "y2"), sigma, duration=60.0, dt=0.1)
    spec = ModelSpec(plain)
    res = discover(spec, spec.build().parameters, splits,
                   EstimationOptions(shooting_interval=10, noise_sigma=sigma, max_iter=2), DiscoveryOptions(workers=1))
    assert res.verdict == "nominal_failed" and not res.found, res.verdict
    d = res.diagnosis
    assert d is not None
    assert abs(sum(m.cost_share for m in d.misfits) - 1.0) < 1e-9
    top = d.misfits[0]
    assert (top.experiment, top.output) == ("train1", "y2")  # u1 steps: the measured x2 moves, the model's does not
    first = d.inputs_followed[0]  # the input the model has no path from comes first
    assert (first.experiment, first.output, first.input, first.connected) == ("train1", "y2", "u1", False)
    assert first.p_adjusted < 1e-6 and first.max_abs_r > 0.5
    assert all(f.connected == (f.input != "u1" or f.output != "y2") for f in d.inputs_followed)
    # and never an input that is at rest in that record
    assert all(not (f.experiment == "train1" and f.input == "u2") for f in d.inputs_followed)
    write_discovery(tmp_path / "run", res, plots=False)
    report = (tmp_path / "run" / "report.md").read_text()
    assert "## Why the nominal fit fails" in report
    assert "residual of train1 follows input u1" in report and "no path from u1 to y2" in report
    doc = json.loads((tmp_path / "run" / "discovery.json").read_text())
    assert doc["nominal_diagnosis"]["inputs_followed"][0]["input"] == "u1"
    assert np.isfinite(doc["nominal_diagnosis"]["misfits"][0]["cost_share"])


def test_input_paths_follow_states_and_algebraic_equations(tmp_path):
    """Which inputs can move which outputs, from the equations' sparsity: through states (the two lags: u1 reaches
    only y1) and through an algebraic variable (the DAE motor: V reaches the current through 0 = V − R·i − K·w)."""
    from trms_id.discovery.diagnosis import input_paths

    lags = tmp_path / "lags.py"
    lags.write_text(TWO_LAGS.format(suffix="", what="", coupling=""))
    assert input_paths(ModelSpec(load_system_file(lags)).build()) == {"y1": {"u1"}, "y2": {"u2"}}
    coupled = tmp_path / "coupled.py"
    coupled.write_text(TWO_LAGS.format(suffix="_c", what="", coupling=" + 0.8 * x1 / t2"))
    assert input_paths(ModelSpec(load_system_file(coupled)).build()) == {"y1": {"u1"}, "y2": {"u1", "u2"}}
    motor = ModelSpec(load_system_file(MODELS / "motor_dae.py")).build()
    assert motor.algebraic_names == ("i",)
    assert input_paths(motor) == {"speed": {"V"}, "current": {"V"}}


def test_discover_finds_coulomb_friction_on_a_dae_user_model():
    """A user model written as a DAE (the motor's current algebraic): the speed is a velocity by its unit, the
    friction candidates apply, and discover finds the Coulomb friction of the truth with every parameter back."""
    motor = load_system_file(MODELS / "motor_dae.py")
    true = {"R": 2.0, "K": 0.05, "J": 1.5e-4, "bv": 2e-4, "fc_w": 80.0}
    res = _discover(motor, _motor_with_coulomb(motor, true), MOTOR_SIGMA)
    assert res.verdict == "found" and res.found[0] == "coulomb@w", (res.verdict, res.found)
    fitted = res.final_result.parameters.value_dict()
    for name in ("R", "K", "J", "bv"):
        assert fitted[name] == pytest.approx(true[name], rel=0.05), name
    assert fitted["fc_w"] * fitted["J"] == pytest.approx(0.012, rel=0.05)
    assert res.after.score("validation", MOTOR_SIGMA) < 2.5  # Σ over two outputs of MSE/σ²: the noise floor is 2


def test_a_nominal_that_follows_the_integrators_discretisation_is_not_blamed_on_an_effect():
    """A first-order lag whose time constant puts RK4 at λ·h = −2.7 (one step per sample), fitted to records of
    that same coarse run: the nominal "converges", but its free run fits far worse at half the step — an artifact
    of the integrator, so discover ends ``nominal_failed`` and says to raise the substeps instead of ranking
    effects against it (a two-mass drive's nominal sat there and a Coulomb friction was named on the wrong mass,
    stop 26). With the step refinement off (``step_refinements = 0``) that is where it stops."""
    from trms_id.integrators import IntegratorOptions

    system = load_system_file(MODELS / "first_order.py")
    coarse = IntegratorOptions(method="rk4", substeps=1)
    truth = {"K": 2.0, "T": 0.1 / 2.7, "b": 0.0}
    model = ModelSpec(system).build()
    splits = {"train": [], "validation": []}
    for split, seed in (("train", 1), ("train", 2), ("validation", 3)):
        ds = make_synthetic(model, inputs={"u": [{"type": "prbs", "amplitude": 1.0, "frequency": 2.0, "order": 7,
                                                  "seed": seed}]},
                            true_params=truth, duration=8.0, dt=0.1, integrator=coarse,
                            noise={"y": {"sigma": 0.002}}, seed=seed, name=f"{split}{seed}")
        splits[split].append(Experiment(ds.name, ds.t, ds.columns(["u"]), ds.columns(["y"]), ("y",), {"x": 0.0}, ()))
    params = model.parameters.with_values({"K": 1.5, "T": truth["T"]}).updated("T", vary=False)
    res = discover(ModelSpec(system), params, splits,
                   EstimationOptions(integrator=coarse, noise_sigma={"y": 0.002}),
                   DiscoveryOptions(workers=1, step_refinements=0))
    assert res.verdict == "nominal_failed", (res.verdict, res.found)
    assert "depends on the integration step" in res.detail and "substeps" in res.detail
    # the mode at RK4's limit is named: the only state, at the fixed T = 0.037 s against the 0.1 s step
    assert "mostly in state x, has a time constant of 0.037 s against the RK4 step 0.1 s" in res.detail
    assert not res.iterations  # nothing was ranked or refitted against the artifact


def test_a_nominal_that_follows_the_integrator_is_sought_again_at_a_finer_step_and_the_loop_runs_there(tmp_path):
    """A fast sensor lag (T = 40 ms, bounded to [30, 50] ms by its data sheet) behind an actuator lag the model
    lacks (1 s), sampled at 100 ms, fitted with RK4 at one step per sample: the nominal mimics the slow lag with
    the integrator — T goes to where λ·h sits next to RK4's stability limit (R(λh) ≈ e^(−h/1 s)), which the true
    ODE cannot do — and "converges". ``trms-id discover`` halves the step, finds a nominal that is the model's,
    runs the whole loop at that step, names the missing lag with the truth's values, and its augmented config
    carries the step it needed."""
    import yaml

    from trms_id.cli.discover import run_discover
    from trms_id.data.dataset import write_dataset
    from trms_id.integrators import IntegratorOptions

    system = load_system_file(MODELS / "first_order.py")
    lag = {"kind": "input.lag", "time_constant": 1.0, "exact": True, "role": "input", "input": "u"}
    truth = {"K": 2.0, "T": 0.04, "b": 0.0, "T_lag_u": 1.0}
    true_model = ModelSpec(system, effects=(lag,)).build()
    files = {"train": [], "validation": []}
    for split, seed in (("train", 1), ("train", 2), ("validation", 3)):
        ds = make_synthetic(true_model, inputs={"u": [{"type": "prbs", "amplitude": 1.0, "frequency": 1.0,
                                                       "order": 7, "seed": seed}]},
                            true_params=truth, duration=20.0, dt=0.1,
                            integrator=IntegratorOptions(method="rk4", substeps=16),
                            noise={"y": {"sigma": 0.005}}, seed=seed, name=f"{split}{seed}")
        files[split].append(str(write_dataset(ds, tmp_path / ds.name)))
    cfg = tmp_path / "lagged.yaml"
    cfg.write_text(yaml.safe_dump({
        "name": "lagged", "model": {"file": str(MODELS / "first_order.py")},
        "parameters": {"T": {"value": 0.04, "lower": 0.03, "upper": 0.05}},
        "data": {"outputs": ["y"], **files},
        "estimation": {"integrator": {"method": "rk4", "substeps": 1}, "noise_sigma": {"y": 0.005}}}))
    folder, res = run_discover(cfg, tmp_path / "run", options=DiscoveryOptions(workers=1))
    coarse = [r for r in res.nominal_routes if "substeps" not in r.route]
    assert coarse and all("step-dependent" in r.status for r in coarse)  # every route at the configured step
    assert not any("multistart" in r.route for r in coarse)  # the finer step is the remedy, not more starts
    assert res.substeps == 2 and "followed the integrator" in res.step_note
    assert res.verdict == "found" and res.found == ("lag@u",), (res.verdict, res.found, res.detail)
    fitted = {e.name: e for e in res.final_result.estimates}
    for name in ("T_lag_u", "T", "K"):
        assert fitted[name].value == pytest.approx(truth[name], rel=0.02), name
    lo, hi = fitted["T_lag_u"].interval95  # (K's 0.08 % interval is within RK4's bias at two substeps)
    assert lo <= truth["T_lag_u"] <= hi
    assert res.after.score("validation", {"y": 0.005}) < 1.3  # the noise floor (one output: 1)
    d = json.loads((folder / "discovery.json").read_text())
    assert d["integrator_substeps"] == 2 and "uses 2" in (folder / "report.md").read_text()
    augmented = yaml.safe_load((folder / "augmented.yaml").read_text())
    assert augmented["estimation"]["integrator"]["substeps"] == 2

def test_the_fastest_mode_is_named_with_its_time_constant_and_state():
    """stiffest_mode linearises the user's equations along a trajectory: for a DC motor (linear, so one
    Jacobian) it returns 1/max|λ| of [[−R/L, −K/L], [K/J, −b/J]] and the state that carries the mode."""
    import numpy as np

    from trms_id.integrators import stiffest_mode

    model = ModelSpec(load_system_file(MODELS / "dc_motor.py")).build()
    p = model.parameters.value_dict()
    A = np.array([[-p["R"] / p["L"], -p["K"] / p["L"]], [p["K"] / p["J"], -p["bv"] / p["J"]]])
    lam, vec = np.linalg.eig(A)
    fastest = int(np.argmax(np.abs(lam)))
    x = np.column_stack([np.linspace(0.0, 2.0, 50), np.linspace(0.0, 100.0, 50)])
    mode = stiffest_mode(model, x, np.full((50, 1), 6.0), model.parameters.values, step=0.004)
    assert mode.time_constant == pytest.approx(1.0 / abs(lam[fastest]), rel=1e-9)
    assert mode.state == model.state_names[int(np.argmax(np.abs(vec[:, fastest])))]
    assert mode.lam_h == pytest.approx(0.004 * abs(lam[fastest]), rel=1e-9)
    assert stiffest_mode(model, x * np.nan, np.zeros((50, 1)), model.parameters.values, step=0.004) is None


def test_the_parameter_that_sets_the_fastest_mode_is_named_with_the_side_of_its_bound():
    """For dx/dt = (K·u − x)/T, λ = −1/T: d ln|λ|/d ln T = −1 exactly, K and the offset b do not move it. The
    mode names T and says a lower bound keeps it off RK4's limit; with T fixed nothing is named."""
    import numpy as np

    from trms_id.integrators import stiffest_mode

    model = ModelSpec(load_system_file(MODELS / "first_order.py")).build()
    names = model.parameters.names
    x = np.linspace(0.0, 1.0, 30).reshape(-1, 1)
    p = model.parameters.with_values({"T": 0.04}).values
    mode = stiffest_mode(model, x, np.ones((30, 1)), p, step=0.1, free=range(len(names)))
    assert mode.parameter == "T" and mode.elasticity == pytest.approx(-1.0, abs=1e-6)
    assert "lower bound on T" in mode.remedy() and "lower bound on T" in mode.sentence()
    fixed_t = [i for i, n in enumerate(names) if n != "T"]
    mode = stiffest_mode(model, x, np.ones((30, 1)), p, step=0.1, free=fixed_t)
    assert mode.parameter is None and "parameters that set it" in mode.remedy()


def test_step_refinement_stops_when_the_fit_moves_its_fastest_mode_to_each_new_limit(monkeypatch):
    """_refine_step's control flow on scripted nominal fits: a nominal whose converged fit puts state ``w`` at
    RK4's limit (|λ|·h = 2.7) at every step chases the step with its time constant; after the first refinement
    shows that (τ halved with the step) the second is not tried, and the note names the parameter and the bound
    that would keep it off the limit. A mode that does not follow (same τ at the finer step) is refined again."""
    from types import SimpleNamespace

    from trms_id.discovery import loop
    from trms_id.integrators import IntegratorOptions, StiffMode

    def outcome(h, tau):
        diag = SimpleNamespace(stiff_modes={"train1": StiffMode("w", tau, h, "T_w", -1.0)})
        return SimpleNamespace(ok=True, usable=False, step_dependent="follows the step",
                               result=SimpleNamespace(success=True, cost=1.0, diagnostics=diag))

    def run(tau_of_step):
        calls = []

        def fake_fit(spec, params, splits, est, *args, **kwargs):
            calls.append(est.integrator.substeps)
            h = 0.04 / est.integrator.substeps
            oc = outcome(h, tau_of_step(h))
            return oc, [("configured start", oc)], 1.0, None

        monkeypatch.setattr(loop, "fit_nominal", fake_fit)
        est = EstimationOptions(integrator=IntegratorOptions(method="rk4", substeps=3))
        first = outcome(0.04 / 3, tau_of_step(0.04 / 3))
        pairs = [("configured start", first)]
        res = loop._refine_step(None, None, None, est, None, DiscoveryOptions(step_refinements=2), None, [], first,
                                pairs)
        return calls, res[-1], pairs

    calls, note, pairs = run(lambda h: h / 2.7)  # the fit's time constant follows the step
    assert calls == [6]
    assert "followed the step" in note and "lower bound on T_w" in note and "refinement stops here" in note
    assert [label for label, _ in pairs] == ["configured start", "configured start at 6 substeps"]
    calls, note, _ = run(lambda h: 0.005)  # a fixed fast mode: a finer step may settle it, so both are tried
    assert calls == [6, 12] and "6 and 12 RK4 substeps" in note


def test_a_parameter_that_chases_the_step_is_held_where_its_mode_is_one_step_and_the_run_uses_that_nominal(
        monkeypatch):
    """After refinement stops (the fit moved T_w's mode to each step's limit: τ = h/2.7), discover fits the nominal
    once more at the configured step with T_w ≥ p·(h₀/τ) — the value at which the mode's time constant is the
    configured step h₀ (e = −1: p_b = p·h₀/τ) —, and uses it when usable: the note names the bound, the route is
    recorded, the bounded parameter set is the one fitted. With ``resolve_fast_modes`` off, or when the bounded
    fit is not usable either, the run has no nominal (nominal_failed) and the note says why."""
    from types import SimpleNamespace

    from trms_id.discovery import loop
    from trms_id.integrators import IntegratorOptions, StiffMode
    from trms_id.params import Parameter, ParameterSet

    P0 = ParameterSet.of([Parameter("T_w", 0.05, 1e-4, 10.0), Parameter("K", 1.0, 0.0, 10.0)])
    h0 = 0.04 / 3

    def outcome(h, T, usable=False):
        diag = SimpleNamespace(stiff_modes={"train1": StiffMode("w", T, h, "T_w", -1.0)})
        return SimpleNamespace(ok=True, usable=usable, step_dependent=None if usable else "follows the step",
                               result=SimpleNamespace(success=True, cost=1.0, diagnostics=diag, status="ok",
                                                      parameters=P0.with_values({"T_w": T})))

    declared = []

    def run(bounded_usable, **opts):
        fitted = []

        def fake_fit(spec, params, splits, est, *args, **kwargs):
            fitted.append((est.integrator.substeps, params))
            declared.append(kwargs.get("declared"))
            h = 0.04 / est.integrator.substeps
            if params is not None and params["T_w"].lower > 1e-4:  # the bounded fit
                return outcome(h, params["T_w"].lower, usable=bounded_usable), [("configured start", None)], 2.0, None
            oc = outcome(h, h / 2.7)
            return oc, [("configured start", oc)], 1.0, None

        monkeypatch.setattr(loop, "fit_nominal", fake_fit)
        est = EstimationOptions(integrator=IntegratorOptions(method="rk4", substeps=3))
        first = outcome(h0, h0 / 2.7)
        pairs = [("configured start", first)]
        res = loop._refine_step(None, P0, None, est, None, DiscoveryOptions(step_refinements=2, **opts), None, [],
                                first, pairs)
        return fitted, res, pairs

    fitted, (est, oc, _, t, note), pairs = run(True)
    assert [n for n, _ in fitted] == [6, 3]  # one refinement, then the configured step with the bound
    bounded = fitted[-1][1]["T_w"]
    assert bounded.lower == pytest.approx(h0) and bounded.value == pytest.approx(0.05)  # p·h₀/τ with τ = p
    assert oc is not None and oc.usable and t == 2.0 and est.integrator.substeps == 3
    assert f"held T_w ≥ {h0:.3g}" in note and "the whole run uses it" in note
    assert pairs[-1][0] == f"configured start with T_w ≥ {h0:.3g}"
    assert declared[-1] is P0  # the bounded fit knows the declared bounds: its own bound is not evidence
    _, (_, oc, *_, note), _ = run(False)
    assert oc is None and "that nominal is not usable either (follows the step)" in note
    fitted, (_, oc, *_, note), _ = run(True, resolve_fast_modes=False)
    assert oc is None and [n for n, _ in fitted] == [6] and "held" not in note


def test_a_bound_discover_held_is_reported_apart_and_is_no_evidence_of_a_missing_effect():
    """_at_bounds marks a parameter at a bound that differs from the declared one (discover held it: a fast mode
    at one integration step) as ``held``; _evidence_at_bounds — the multistart and refit-widening trigger —
    drops it, and keeps a parameter at its declared bound. Without the declared set nothing is marked."""
    from types import SimpleNamespace

    from trms_id.discovery import loop
    from trms_id.params import Parameter, ParameterSet

    declared = ParameterSet.of([Parameter("T_t", 0.05, 1e-4, 10.0), Parameter("k", 1.0, 0.0, 2.0)])

    def est(name, value, lower, upper):
        return SimpleNamespace(name=name, value=value, lower=lower, upper=upper, at_bound=True, unit="s")

    result = SimpleNamespace(estimates=[est("T_t", 0.0133, 0.0133, 10.0), est("k", 2.0, 0.0, 2.0)])
    marked = loop._at_bounds(result, declared)
    assert [(b["name"], b.get("held", False)) for b in marked] == [("T_t", True), ("k", False)]
    assert [b["name"] for b in loop._evidence_at_bounds(result, declared)] == ["k"]
    assert [b.get("held", False) for b in loop._at_bounds(result)] == [False, False]


def test_the_best_nominal_route_is_the_usable_one_then_the_lowest_finite_cost():
    """loop._better orders nominal routes: usable beats unusable whatever the costs; between two unusable fits
    (a stopped fit and its continuation) the lower finite cost wins, so the multistart and the diagnosis start
    from the best point reached; a route without a result never replaces one with a finite cost."""
    import math
    from types import SimpleNamespace

    from trms_id.discovery.loop import _better

    def oc(cost, usable=False, ok=True):
        return SimpleNamespace(ok=ok, usable=usable, result=SimpleNamespace(cost=cost) if ok else None)

    stopped, continued, failed = oc(1.332e7), oc(1.311e7), oc(math.nan, ok=False)
    assert _better(stopped, continued) and not _better(continued, stopped)
    assert not _better(stopped, failed) and _better(failed, stopped)
    assert not _better(stopped, oc(math.inf))
    usable = oc(2e7, usable=True)
    assert _better(continued, usable) and not _better(usable, continued)
    assert _better(usable, oc(1e7, usable=True)) and not _better(usable, oc(3e7, usable=True))
    assert _better(None, stopped) and not _better(None, failed)
