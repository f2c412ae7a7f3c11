"""Hard-problem benchmark (issue 12): do fits converge from where a user starts, and how fast?

Usage::

    python benchmarks/hard.py                     # full run (hours on the shared 2-core machine): hard.json, hard.md
    python benchmarks/hard.py --quick             # CI subset (< 1 min): benchmarks/quick/hard.json, compared in tests
    python benchmarks/hard.py --problems trms2,gyro --methods trms_id,casadi_peer --starts 5 --out /tmp/hard
    python benchmarks/hard.py --quick --update-reference   # rewrite benchmarks/hard_quick_reference.json

Problems: every measured-data config in ``configs/`` from its default start (one start), and synthetic
2-DOF TRMS (``trms.newton``), 1-DOF (``trms.vertical``, ``trms.horizontal``) and gyro (``gyro.linear``)
problems from seeded random starts drawn log-uniformly inside a benchmark box (see ``box`` and
benchmarks/README.md). Methods: trms-id with its default strategy, trms-id single shooting, the CasADi
single-shooting peer and the SciPy baseline of ``baselines.py`` (generic form), and casiopeia (reported as
not runnable, with the reason). Every method's answer is scored by one evaluator — the free-run cost
½Σw(ŷ−y)² of trms-id's simulation with the problem's integrator and output weights — and a start
*succeeds* when that cost is within 1e-6 relative of the best cost any method reached on the problem.

Each (problem, method) pair runs in a fresh subprocess (all its starts in sequence, each start a fresh
fit: init + graph build + solve are timed, the post-fit analysis is not). See benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.util
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (str(HERE), str(ROOT)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

import numpy as np  # noqa: E402

METHODS = ("trms_id", "trms_id_ss", "casadi_peer", "scipy", "casiopeia")
METHOD_LABELS = {"trms_id": "trms-id default", "trms_id_ss": "trms-id single shooting",
                 "casadi_peer": "CasADi single shooting", "scipy": "SciPy baseline", "casiopeia": "casiopeia"}
#: trms-id single shooting runs without the shooting fallback (it is the single-shooting column)
SUCCESS_RTOL = 1e-6  # a start succeeds when its cost is within this of the best cost found (relative)
TARGET_RATE = 0.95   # trms-id default: share of starts that must succeed, on every problem
TARGET_TIME = 3.0    # trms-id default: median time to success over the well-started fit's time
N_STARTS = 20
SCIPY_STARTS = 3     # the SciPy baseline costs minutes per start: the first few starts only
SCIPY_TIME_LIMIT = 300.0  # s per start: the SciPy fit stops there and returns its best point so far
PEER_TIME_LIMIT = 900.0  # s per start: IPOPT's max_wall_time for the CasADi peer
WORKER_TIMEOUT = 7200.0   # s per (problem, method) subprocess

# Reference quick run, compared by tests/test_benchmarks.py (success counts exactly, best costs to COST_RTOL).
QUICK_REFERENCE = HERE / "hard_quick_reference.json"
QUICK_COST_RTOL = 1e-5

#: why casiopeia is not run (checked again at run time by importing it)
CASIOPEIA_REASON = (
    "pip install casiopeia fails: its last release (0.2.1, 2017) requires casadi==3.1.0, which has no build for "
    "Python 3.11 (the registry offers casadi 3.6.0-3.8.2), and 0.2.0 does not build with current setuptools "
    "('use_2to3 is invalid'); its installer also refuses any CasADi other than 3.1, and its source is Python 2 "
    "(implicit relative imports: `import casiopeia` raises ModuleNotFoundError: No module named 'system')")

# --- measured-data configs (default start) -------------------------------------------------------------
CONFIGS = ("aero_pitch", "aero_pitch_thrustmap", "discover_heli2dof_pitch", "emps", "emps_segments", "heli2dof",
           "heli2dof_nocentrifugal", "heli2dof_viscous", "mpu6050", "mpu6050_pitch_slow", "mpu6050_roll_fast",
           "mpu6050_yaw_fast")

# --- synthetic problems ----------------------------------------------------------------------------------
# Data: the project's make_synthetic from the model defaults (the truth), white noise, 4 RK4 steps per sample
# (the fits use 1, or 4 for the gyro), so that no method fits its own discretisation.
SYNTHETIC = {
    "trms2": {"model": "trms.newton", "experiments": ["rahideh_mode_4", "rahideh_mode_3"], "duration": 10.0,
              "dt": 0.02, "free": ["b_v", "b_h", "fc_h", "k_cable", "k_fvp", "k_fhp"],
              "sigma": {"alpha_v": 5e-4, "alpha_h": 5e-4}, "fit_substeps": 1,
              "description": "trms.newton 2-DOF, Rahideh modes 4 and 3, 2 × 10 s at 50 Hz"},
    "trms_vertical": {"model": "trms.vertical", "experiments": ["pitch_square"], "duration": 20.0, "dt": 0.02,
                      "free": ["k_fvp", "k_fvn", "b_v", "fc_v"], "sigma": {"alpha_v": 5e-4}, "fit_substeps": 1,
                      "description": "trms.vertical 1-DOF rotor arm, pitch square 0.1 Hz, 20 s at 50 Hz"},
    "trms_horizontal": {"model": "trms.horizontal", "experiments": ["yaw_sine"], "duration": 20.0, "dt": 0.02,
                        "free": ["k_fhp", "k_fhn", "b_h", "fc_h", "k_cable"], "sigma": {"alpha_h": 5e-4},
                        "fit_substeps": 1,
                        "description": "trms.horizontal 1-DOF yaw, yaw sine 0.2 Hz, 20 s at 50 Hz"},
    "gyro": {"model": "gyro.linear", "options": {"drive": "ideal", "time_scale": 1e-5},
             "inputs": {"rate_x": 0.0, "rate_y": 1.0}, "periods": 100, "samples_per_period": 20,
             "free": ["omega_xn", "omega_zn", "Q_x", "J_zz"], "sigma": {"theta_x": 1e-6, "theta_z": 1e-5},
             "fit_substeps": 4, "data_substeps": 16,
             "description": "gyro.linear (ideal drive), 100 drive periods (10 ms) at 20 samples per period"},
}
QUICK_SYNTHETIC = {
    "trms_vertical_quick": {**SYNTHETIC["trms_vertical"], "duration": 6.0, "dt": 0.04,
                            "description": "trms.vertical 1-DOF, pitch square, 6 s at 25 Hz (quick)"},
}
QUICK_STARTS = 4
QUICK_METHODS = ("trms_id", "trms_id_ss", "casadi_peer")

#: the "well-started" fit whose time the target compares with: truth × these factors, cycled over the free
#: parameters (the start of the performance benchmark, run.py)
WELL_STARTED = (1.3, 0.7, 1.5, 0.8, 1.2, 0.75)


def box(p, default: float) -> tuple[str, float, float]:
    """Benchmark box of one free parameter: (``"log"`` or ``"lin"``, low, high).

    A positive parameter is drawn log-uniformly in [default/10, default·10] ∩ its bounds — "the right
    order of magnitude" — because its bounds are often [0, ∞) or span many decades (``k_fvp`` in
    [0, 1e-3] around 1.6e-5), where a log-uniform draw is undefined or meaningless. A parameter whose
    bounds allow both signs (``k_cable`` in [-1, 1]) is drawn uniformly in ±10·|default| ∩ bounds (the
    sign is not assumed known). Gyro natural frequencies get a narrower box: :data:`GYRO_FREQUENCY_BOX`.
    """
    if p.name in GYRO_FREQUENCY_BOX:
        f = GYRO_FREQUENCY_BOX[p.name]
        return "log", max(p.lower, default / f), min(p.upper, default * f)
    if p.lower >= 0 and default > 0:
        return "log", max(p.lower, default / 10), min(p.upper, default * 10)
    if default == 0:
        return "lin", max(p.lower, -p.typical), min(p.upper, p.typical)
    return "lin", max(p.lower, -10 * abs(default)), min(p.upper, 10 * abs(default))


#: natural frequencies of a mode-matched MEMS gyro are known far better than to a decade: the drive loop
#: measures ω_z (to ~1e-5) and mode matching tunes ω_x to within a few sense bandwidths ω/(2Q) = 5e-4·ω.
#: The box is a factor 1.001 either way (two bandwidths), log-uniform. Beyond a few bandwidths the
#: output-error problem of this lightly damped resonator has a local minimum per beat period: from a
#: ±5 % box 0 of 2 measured starts reached the optimum (costs 9.5e6 and 8.7e6 against 2007).
GYRO_FREQUENCY_BOX = {"omega_xn": 1.001, "omega_zn": 1.001}


def draw_starts(model, free, n: int, seed: int) -> list[dict[str, float]]:
    """``n`` seeded random starts in the benchmark box (independent draws per parameter)."""
    rng = np.random.default_rng(seed)
    defaults = model.parameters.value_dict()
    out = []
    for _ in range(n):
        d = {}
        for name in free:
            kind, a, b = box(model.parameters[name], defaults[name])
            d[name] = float(np.exp(rng.uniform(np.log(a), np.log(b)))) if kind == "log" else float(rng.uniform(a, b))
        out.append(d)
    return out


def well_started(model, free) -> dict[str, float]:
    defaults = model.parameters.value_dict()
    return {n: defaults[n] * WELL_STARTED[k % len(WELL_STARTED)] for k, n in enumerate(free)}


# ======================================================================================================
# Problems
# ======================================================================================================

class Problem:
    """One benchmark problem as every method sees it (built identically in every worker).

    Attributes: ``model``, ``experiments`` (trms_id Experiments), ``parameters`` (ParameterSet at the
    default start), ``free`` (names), ``options`` (trms-id EstimationOptions of the default strategy),
    ``starts`` (list of start dicts; the first is the default start for configs), ``truth`` (synthetic).
    """

    def __init__(self, name: str, quick: bool = False, n_starts: int = N_STARTS):
        self.name = name
        self.truth = None
        if name in CONFIGS:
            self._from_config(name)
        else:
            spec = (QUICK_SYNTHETIC if name in QUICK_SYNTHETIC else SYNTHETIC)[name]
            self._synthetic(spec, n_starts)
        from trms_id.estimation import EstimationProblem
        self.weights = EstimationProblem(self.model, self.experiments, self.parameters, self.options,
                                         self.per_experiment).output_weights()

    def _from_config(self, name: str) -> None:
        from trms_id import pipeline as pl
        from trms_id.config import load_config

        cfg = load_config(ROOT / "configs" / f"{name}.yaml")
        self.kind = "config"
        self.description = cfg.raw.get("description", name)
        self.model = pl.model_from_config(cfg.model)
        self.parameters = pl.apply_parameter_config(self.model.parameters, cfg.parameters, self.model.name)
        self.per_experiment = pl.per_experiment_names(self.parameters, cfg.parameters)
        self.experiments = list(pl.load_data(cfg, self.model).experiments["train"])
        self.options = pl.estimation_options(cfg)
        self.free = [p.name for p in self.parameters.free()]
        self.starts = [{n: self.parameters[n].value for n in self.free}]
        self.reference = self.starts[0]

    def _synthetic(self, spec: dict, n_starts: int) -> None:
        from trms_id.data.synthetic import make_synthetic
        from trms_id.estimation import EstimationOptions, Experiment
        from trms_id.integrators import IntegratorOptions
        from trms_id.models.registry import build_model

        self.kind = "synthetic"
        self.description = spec["description"]
        self.per_experiment = ()
        model = build_model(spec["model"], options=spec.get("options"))
        data_int = IntegratorOptions(substeps=int(spec.get("data_substeps", 4)))
        outs = tuple(spec["sigma"])
        noise = {o: {"sigma": s} for o, s in spec["sigma"].items()}
        exps = []
        if "inputs" in spec:  # the gyro: model time τ = t/T, so the grid is O(1)
            T = spec["options"]["time_scale"]
            f_drive = model.parameters["omega_zn"].value / (2 * math.pi)  # Hz (the parameter is in rad/s)
            dt = 1.0 / (f_drive * spec["samples_per_period"]) / T  # model time units
            ds = make_synthetic(model, inputs=spec["inputs"], duration=spec["periods"] * spec["samples_per_period"] * dt,
                                dt=dt, noise=noise, seed=200, integrator=data_int, name="gyro")
            datasets = [ds]
        else:
            datasets = [make_synthetic(model, e, duration=spec["duration"], dt=spec["dt"], noise=noise, seed=300 + k,
                                       integrator=data_int, name=f"{e}_{k}")
                        for k, e in enumerate(spec["experiments"])]
        for ds in datasets:
            exps.append(Experiment(ds.name, ds.t, ds.columns(model.input_names), ds.columns(outs), outs,
                                   x0={}, x0_free="none"))
        self.model = model
        self.experiments = exps
        self.truth = model.parameters.value_dict()
        self.free = list(spec["free"])
        params = model.parameters
        for p in model.parameters:
            params = params.updated(p.name, vary=p.name in self.free)
        self.parameters = params
        self.options = EstimationOptions(noise_sigma=dict(spec["sigma"]),
                                         integrator=IntegratorOptions(substeps=int(spec["fit_substeps"])))
        seed = sum(ord(c) for c in self.name)  # a fixed seed per problem name
        self.starts = draw_starts(model, self.free, n_starts, seed)
        self.reference = well_started(model, self.free)

    # --- the common evaluator ------------------------------------------------------------------------
    def cost(self, values: dict[str, float], x0s: list[dict[str, float]] | None) -> float:
        """½Σw(ŷ−y)² of free runs with trms-id's simulation (the problem's integrator), NaN if it diverges."""
        from trms_id.estimation import free_run

        p = self.parameters.with_values({k: float(np.clip(v, self.parameters[k].lower, self.parameters[k].upper))
                                         for k, v in values.items()})
        total = 0.0
        for k, exp in enumerate(self.experiments):
            x0 = None if x0s is None else x0s[k]
            try:
                sim = free_run(self.model, exp, p, x0, self.options.integrator)
            except Exception:  # a diverging simulation scores NaN
                return math.nan
            ys = np.column_stack([sim[o] for o in exp.outputs])
            w = np.array([self.weights[o] for o in exp.outputs])
            r = ys - exp.y
            if not np.all(np.isfinite(r)):
                return math.nan
            total += 0.5 * float(np.sum(w * r * r))
        return total

    def parameter_set(self, start: dict[str, float]):
        return self.parameters.with_values(start)

    # --- the peers' view -------------------------------------------------------------------------------
    def peer(self, start: dict[str, float]):
        import casadi as ca

        import baselines as bl

        m = self.model
        xdot, y = m.reduced_ode()
        ode = ca.Function("ode", [m.x, m.u, m.p], [xdot], ["x", "u", "p"], ["xdot"])
        out = ca.Function("out", [m.x, m.u, m.p], [y], ["x", "u", "p"], ["y"])
        outs = self.experiments[0].outputs
        if any(e.outputs != outs for e in self.experiments):
            raise ValueError("the peers need the same outputs in every experiment")
        free_states = self.experiments[0].free_states(m)
        if any(e.free_states(m) != free_states for e in self.experiments):
            raise ValueError("the peers need the same free initial states in every experiment")
        if self.per_experiment:
            raise ValueError("the peers have no per-experiment parameters")
        dts = {round(e.dt, 12) for e in self.experiments}
        if len(dts) != 1:
            raise ValueError("the peers need one sample time for all experiments")
        x0_guess = [self._x0_guess(e) for e in self.experiments]
        scale = np.sqrt(np.mean(np.vstack(x0_guess) ** 2, axis=0))
        scale = np.where(scale > 0, scale, 1.0)
        free_params = [self.parameters[n] for n in self.free]
        peer_exps = [bl.PeerExperiment(np.asarray(e.t), np.asarray(e.u), np.asarray(e.y), x0)
                     for e, x0 in zip(self.experiments, x0_guess)]
        fixed = self.parameters.value_dict()
        return bl.PeerProblem(
            experiments=peer_exps, output_index=[m.output_names.index(o) for o in outs],
            sigma=np.array([1.0 / math.sqrt(self.weights[o]) for o in outs]),
            free=list(self.free), fixed=fixed, start=np.array([start[n] for n in self.free]),
            lower=np.array([p.lower for p in free_params]), upper=np.array([p.upper for p in free_params]),
            typical=np.array([p.typical for p in free_params]), rhs=None, rhs_kwargs=None, ode=ode,
            param_names=list(m.parameters.names), output=out,
            x0_free=[m.state_names.index(s) for s in free_states], x0_scale=scale)

    def _x0_guess(self, exp) -> np.ndarray:
        """The start of the initial state: given values, else the first sample of a directly measured state."""
        m = self.model
        x0 = exp.initial_state(m)
        for s in exp.free_states(m):
            if s in exp.outputs and s not in exp.x0 and m.output_names.index(s) == m.state_names.index(s):
                x0[m.state_names.index(s)] = exp.y[0, exp.outputs.index(s)]
        return x0


def problem_names(quick: bool) -> list[str]:
    if quick:
        return list(QUICK_SYNTHETIC)
    return list(CONFIGS) + list(SYNTHETIC)


# ======================================================================================================
# Worker: one (problem, method), all starts
# ======================================================================================================

def run_method(prob: Problem, method: str, starts: list[dict], well: bool,
               limits: dict | None = None) -> list[dict]:
    """Fit ``prob`` from every start with ``method``; one record per start (plus the well-started one).

    ``limits``: per-start wall-time limits of the peers, ``{"peer": s, "scipy": s}`` (defaults: the constants).
    """
    import dataclasses

    import baselines as bl
    from trms_id.estimation import estimate

    runs = [("start", k, s) for k, s in enumerate(starts)]
    if well and prob.kind == "synthetic":
        runs.append(("well_started", -1, prob.reference))
    limits = limits or {}
    recs = []
    for kind, k, start in runs:
        rec = {"start": k, "kind": kind}
        t0 = time.perf_counter()
        try:
            if method in ("trms_id", "trms_id_ss"):
                # "single shooting" alone: no fallback to multiple shooting, so the column shows that method
                opts = prob.options if method == "trms_id" else dataclasses.replace(
                    prob.options, method="single_shooting", fallback=False)
                res = estimate(prob.model, prob.experiments, prob.parameter_set(start), opts,
                               per_experiment=prob.per_experiment)
                rec.update(status=res.status, solver_success=bool(res.success), iterations=int(res.iterations),
                           time=float(res.wall_time_init + res.wall_time_build + res.wall_time_solve),
                           own_cost=float(res.cost), message=res.message)
                values = {n: res.parameters[n].value for n in prob.free}
                x0s = [dict(f.x0) for f in res.experiments]
                for key in ("n_starts_at_best", "strategy"):
                    if hasattr(res, key):
                        v = getattr(res, key)
                        rec[key] = v.to_dict() if hasattr(v, "to_dict") else v
            elif method == "casadi_peer":
                peer = prob.peer(start)
                substeps = prob.options.integrator.substeps
                r = bl.casadi_peer_fit(peer, substeps=substeps, tol=prob.options.tol,
                                       max_iter=max(prob.options.max_iter, 200), max_wall_time=limits.get("peer", PEER_TIME_LIMIT))
                rec.update(status=r.message, solver_success=r.success, iterations=r.iterations,
                           time=r.wall_time_build + r.wall_time_solve, own_cost=r.extra["cost"])
                values = r.values
                x0s = [dict(zip(prob.model.state_names, x)) for x in r.extra["x0"]]
            elif method == "scipy":
                peer = prob.peer(start)
                peer = dataclasses.replace(peer, rhs=bl.casadi_rhs(peer))
                r = bl.scipy_fit(peer, restarts=20, time_limit=limits.get("scipy", SCIPY_TIME_LIMIT))
                rec.update(status=r.message, solver_success=r.success, iterations=r.iterations,
                           time=r.wall_time_build + r.wall_time_solve, own_cost=r.extra["cost"],
                           restarts=max(0, r.extra["calls"] - 1), simulations=r.extra["simulations"])
                values = r.values
                x0s = [dict(zip(prob.model.state_names, x)) for x in r.extra["x0"]]
            else:
                raise ValueError(f"unknown method {method!r}")
        except Exception as exc:  # one failing start must not lose the others
            rec.update(status="error", solver_success=False, message=f"{type(exc).__name__}: {exc}",
                       time=time.perf_counter() - t0, cost=None)
            recs.append(rec)
            continue
        rec["parameters"] = values
        rec["cost"] = prob.cost(values, x0s)
        if prob.truth is not None:
            rel = [abs(values[n] - prob.truth[n]) / abs(prob.truth[n]) for n in prob.free]
            rec["max_rel_err"] = float(max(rel))
        recs.append(rec)
        print(f"[hard] {prob.name:<24} {METHOD_LABELS[method]:<24} {kind:<12} {k:3d} {rec['status'][:30]:<30} "
              f"cost {rec['cost']:.10g} t {rec['time']:.2f} s", file=sys.stderr, flush=True)
    return recs


def worker(job: dict) -> dict:
    t0 = time.perf_counter()
    prob = Problem(job["problem"], quick=job["quick"], n_starts=job["n_starts"])
    if job.get("estimator_options"):
        import dataclasses
        prob.options = dataclasses.replace(prob.options, **job["estimator_options"])
    starts = prob.starts[:job["max_starts"]] if job.get("max_starts") else prob.starts
    return {"problem": prob.name, "method": job["method"], "records": run_method(prob, job["method"], starts, True, job.get("limits")),
            "setup_time": None, "elapsed": time.perf_counter() - t0,
            "info": {"kind": prob.kind, "description": prob.description, "free": prob.free,
                     "n_samples": int(sum(e.n for e in prob.experiments)), "n_experiments": len(prob.experiments),
                     "starts": starts, "reference_start": prob.reference}}


def run_isolated(job: dict, timeout: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(job), "--worker-out", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=False, stdout=subprocess.DEVNULL, stderr=None, text=True,
                                  timeout=timeout, cwd=str(ROOT))
        except subprocess.TimeoutExpired:
            return {"problem": job["problem"], "method": job["method"], "records": [], "error":
                    f"killed after {timeout:.0f} s", "elapsed": time.perf_counter() - t0}
        if proc.returncode != 0 or not out.exists():
            return {"problem": job["problem"], "method": job["method"], "records": [],
                    "error": f"worker exit code {proc.returncode}", "elapsed": time.perf_counter() - t0}
        return json.loads(out.read_text())


def casiopeia_status() -> dict:
    """casiopeia is not run: the reason, confirmed by trying to import it in this interpreter."""
    found = importlib.util.find_spec("casiopeia") is not None
    reason = CASIOPEIA_REASON
    if found:
        try:
            import casiopeia  # noqa: F401
            reason = "casiopeia imports here, but no adapter is written for it (see the README)"
        except Exception as exc:  # noqa: BLE001 - any import failure is the reason
            reason = f"import casiopeia fails: {type(exc).__name__}: {exc}"
    else:
        reason = "not installed here (`import casiopeia`: ModuleNotFoundError). " + reason
    return {"runs": False, "reason": reason}


# ======================================================================================================
# Summary
# ======================================================================================================

def _pct(values, q):
    return float(np.percentile(values, q)) if values else None


def summarise(problem: str, info: dict, by_method: dict[str, dict]) -> dict:
    """Best cost, per-method success rate and times, and time ratios at equal accuracy."""
    costs = [r["cost"] for m in by_method.values() for r in m.get("records", [])
             if r.get("cost") is not None and math.isfinite(r["cost"])]
    best = min(costs) if costs else None
    thresh = None if best is None else best + SUCCESS_RTOL * abs(best) + 1e-12
    out = {"problem": problem, **info, "best_cost": best, "methods": {}}
    succ_time: dict[str, dict[int, float]] = {}
    well_time = None
    for method, res in by_method.items():
        recs = [r for r in res.get("records", []) if r["kind"] == "start"]
        for r in res.get("records", []):
            r["success"] = bool(thresh is not None and r.get("cost") is not None and math.isfinite(r["cost"])
                                and r["cost"] <= thresh)
        ok = [r for r in recs if r["success"]]
        times = [r["time"] for r in ok]
        succ_time[method] = {r["start"]: r["time"] for r in ok}
        well = [r for r in res.get("records", []) if r["kind"] == "well_started"]
        entry = {"n_starts": len(recs), "n_success": len(ok),
                 "success_rate": len(ok) / len(recs) if recs else None,
                 "median_time_to_success": _pct(times, 50), "p90_time_to_success": _pct(times, 90),
                 "median_time_all": _pct([r["time"] for r in recs], 50),
                 "error": res.get("error"),
                 "well_started_time": well[0]["time"] if well else None,
                 "well_started_success": well[0]["success"] if well else None}
        if method == "trms_id" and well:
            well_time = well[0]["time"]
        out["methods"][method] = entry
    ref = succ_time.get("trms_id", {})
    for method, entry in out["methods"].items():
        if method == "trms_id":
            continue
        both = sorted(set(ref) & set(succ_time.get(method, {})))
        ratios = [succ_time[method][k] / ref[k] for k in both if ref[k] > 0]
        entry["time_over_trms_id_at_equal_accuracy"] = _pct(ratios, 50)
        entry["n_common_successes"] = len(both)
    t = out["methods"].get("trms_id")
    if t:
        base = well_time if info.get("kind") == "synthetic" else None
        t["time_over_well_started"] = (t["median_time_to_success"] / base
                                       if base and t["median_time_to_success"] is not None else None)
        t["p90_time_over_well_started"] = (t["p90_time_to_success"] / base
                                           if base and t["p90_time_to_success"] is not None else None)
        t["target_rate_pass"] = None if t["success_rate"] is None else t["success_rate"] >= TARGET_RATE
        t["target_time_pass"] = (None if t["time_over_well_started"] is None
                                 else t["time_over_well_started"] <= TARGET_TIME)
    return out


def _fmt(v, spec=".3g"):
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def to_markdown(results: dict) -> str:
    meta = results["meta"]
    lines = [f"# trms-id hard-problem benchmark{' (quick run)' if meta['quick'] else ''}", "",
             f"Run {meta['date']} on {meta['machine']} ({meta['cpu_count']} CPUs), Python {meta['python']}, "
             f"CasADi {meta['casadi']}, SciPy {meta['scipy']}, commit {meta['commit']}; command "
             f"`{meta['command']}`. Timings are wall-clock on a shared machine and noisy; compare ratios "
             "within this run.", "",
             f"A start **succeeds** when the free-run cost of its answer (one evaluator for every method: "
             f"trms-id's simulation with the problem's integrator and weights) is within {SUCCESS_RTOL:g} "
             f"relative of the best cost any method reached on that problem. Targets for trms-id default: "
             f"≥ {TARGET_RATE:.0%} of starts on every problem, median time to success ≤ {TARGET_TIME:g}× "
             "the well-started fit (synthetic problems: start at truth × (1.3, 0.7, 1.5, 0.8, 1.2, 0.75)).", "",
             f"casiopeia: not run — {results['casiopeia']['reason']}.", "",
             f"Peer limits: the SciPy baseline runs the first {meta.get('scipy_starts', SCIPY_STARTS)} starts of "
             f"each synthetic problem and stops at {meta.get('scipy_time_limit_s', SCIPY_TIME_LIMIT):g} s per start "
             f"with its best point so far; the CasADi peer stops at "
             f"{meta.get('peer_time_limit_s', PEER_TIME_LIMIT):g} s per start (IPOPT max_wall_time). A start "
             "stopped there counts as a success only if its cost reached the best.", "",
             "## Summary: trms-id default", "",
             "| problem | starts | success | median / p90 time to success s | well-started s | median / well-started | "
             "target |", "|---|---|---|---|---|---|---|"]
    for p in results["problems"]:
        t = p["methods"].get("trms_id", {})
        target = "—" if t.get("target_rate_pass") is None else (
            "pass" if t["target_rate_pass"] and t.get("target_time_pass") in (True, None) else "FAIL")
        lines.append(f"| {p['problem']} | {t.get('n_starts', '—')} | {t.get('n_success', '—')}/{t.get('n_starts', '—')} "
                     f"| {_fmt(t.get('median_time_to_success'))} / {_fmt(t.get('p90_time_to_success'))} | "
                     f"{_fmt(t.get('well_started_time'))} | {_fmt(t.get('time_over_well_started'))} | {target} |")
    lines.append("")
    for p in results["problems"]:
        lines += [f"## {p['problem']}: {p.get('description', '')}", "",
                  f"{p.get('n_samples')} samples in {p.get('n_experiments')} experiment(s); free: "
                  f"{', '.join(p.get('free', []))}; best cost {_fmt(p['best_cost'], '.10g')}.", "",
                  "| method | success | median time to success s | p90 s | median time (all starts) s | "
                  "time / trms-id at equal accuracy (starts) | note |", "|---|---|---|---|---|---|---|"]
        for m in METHODS:
            e = p["methods"].get(m)
            if e is None:
                continue
            ratio = e.get("time_over_trms_id_at_equal_accuracy")
            rtxt = "—" if m == "trms_id" else f"{_fmt(ratio)} ({e.get('n_common_successes', 0)})"
            lines.append(f"| {METHOD_LABELS[m]} | {e['n_success']}/{e['n_starts']} | "
                         f"{_fmt(e['median_time_to_success'])} | {_fmt(e['p90_time_to_success'])} | "
                         f"{_fmt(e['median_time_all'])} | {rtxt} | {e.get('error') or ''} |")
        lines.append("")
    return "\n".join(lines)


def _meta(args) -> dict:
    import casadi as ca
    import scipy

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=str(ROOT), timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    # a run from an exported copy of the tree (git archive) names its commit here
    commit = os.environ.get("TRMS_ID_BENCH_COMMIT", commit) if commit == "unknown" else commit
    return {"date": _dt.datetime.now().isoformat(timespec="seconds"), "quick": bool(args.quick),
            "machine": f"{platform.system()} {platform.machine()}", "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "casadi": ca.__version__, "scipy": scipy.__version__,
            "numpy": np.__version__, "commit": commit, "command": "python benchmarks/hard.py " + " ".join(sys.argv[1:]),
            "success_rtol": SUCCESS_RTOL, "targets": {"rate": TARGET_RATE, "time_over_well_started": TARGET_TIME},
            "scipy_starts": args.scipy_starts, "scipy_time_limit_s": args.scipy_time_limit,
            "peer_time_limit_s": args.peer_time_limit}


def compare_with_reference(results: dict, reference: dict, cost_rtol: float = QUICK_COST_RTOL) -> list[str]:
    """Drift of a quick run from the committed reference: success counts (exact) and best costs (relative)."""
    problems = {p["problem"]: p for p in results["problems"]}
    drift = []
    for ref in reference["problems"]:
        got = problems.get(ref["problem"])
        if got is None:
            drift.append(f"{ref['problem']}: missing")
            continue
        b0, b1 = ref["best_cost"], got["best_cost"]
        if b0 is None or b1 is None or abs(b1 - b0) > cost_rtol * abs(b0):
            drift.append(f"{ref['problem']}: best cost {b1} vs committed {b0}")
        for m, e in ref["methods"].items():
            g = got["methods"].get(m)
            if g is None or g["n_success"] != e["n_success"] or g["n_starts"] != e["n_starts"]:
                drift.append(f"{ref['problem']}/{m}: {None if g is None else g['n_success']}/"
                             f"{None if g is None else g['n_starts']} successes vs committed "
                             f"{e['n_success']}/{e['n_starts']}")
    return drift


def _clean(o):
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return [_clean(v) for v in o.tolist()]
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the CI subset (compared with the committed reference)")
    ap.add_argument("--problems", default=None, help="comma-separated subset of problems")
    ap.add_argument("--methods", default=None, help=f"comma-separated subset of {', '.join(METHODS)}")
    ap.add_argument("--starts", type=int, default=None, help=f"random starts per synthetic problem ({N_STARTS})")
    ap.add_argument("--out", default=None, help="output folder (default: this folder; benchmarks/quick/ with --quick)")
    ap.add_argument("--scipy-time-limit", type=float, default=SCIPY_TIME_LIMIT,
                    help=f"s per start for the SciPy baseline (default {SCIPY_TIME_LIMIT:g})")
    ap.add_argument("--scipy-starts", type=int, default=SCIPY_STARTS,
                    help=f"starts per synthetic problem for the SciPy baseline (default {SCIPY_STARTS})")
    ap.add_argument("--peer-time-limit", type=float, default=PEER_TIME_LIMIT,
                    help=f"s per start for the CasADi peer (IPOPT max_wall_time; default {PEER_TIME_LIMIT:g})")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the (problem, method) results kept in OUT/parts/ by an earlier run with the same "
                         "options (runs split over processes with --problems are joined this way)")
    ap.add_argument("--no-isolate", action="store_true", help="run the workers in this process")
    ap.add_argument("--update-reference", action="store_true", help="with --quick: rewrite the committed reference")
    ap.add_argument("--estimator-options", default="{}",
                    help="JSON mapping of EstimationOptions overrides for the trms-id methods (strategy trials)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--worker-out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        res = worker(json.loads(args.worker))
        Path(args.worker_out).write_text(json.dumps(_clean(res)))
        return 0

    names = problem_names(args.quick)
    if args.problems:
        wanted = [p.strip() for p in args.problems.split(",") if p.strip()]
        bad = [p for p in wanted if p not in names + list(SYNTHETIC) + list(CONFIGS)]
        if bad:
            ap.error(f"unknown problem {bad[0]!r} (problems: {', '.join(names)})")
        names = wanted
    methods = list(QUICK_METHODS if args.quick else METHODS)
    if args.methods:
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        bad = [m for m in methods if m not in METHODS]
        if bad:
            ap.error(f"unknown method {bad[0]!r} (methods: {', '.join(METHODS)})")
    n_starts = args.starts or (QUICK_STARTS if args.quick else N_STARTS)
    out_dir = Path(args.out) if args.out else (HERE / "quick" if args.quick else HERE)
    out_dir.mkdir(parents=True, exist_ok=True)

    cas = casiopeia_status()
    parts = out_dir / "parts"
    parts.mkdir(exist_ok=True)
    problems = []
    for name in names:
        by_method = {}
        info = None
        for method in methods:
            if method == "casiopeia":
                continue
            job = {"problem": name, "method": method, "quick": args.quick, "n_starts": n_starts,
                   "max_starts": args.scipy_starts if method == "scipy" else None,
                   "limits": {"peer": args.peer_time_limit, "scipy": args.scipy_time_limit},
                   "estimator_options": json.loads(args.estimator_options)}
            # every (problem, method) is kept as it finishes: a stopped run loses nothing, --resume goes on
            part = parts / f"{name}.{method}.json"
            if args.resume and part.is_file():
                res = json.loads(part.read_text())
                print(f"[hard] {name:<24} {METHOD_LABELS[method]:<24} resumed from {part}", file=sys.stderr)
            else:
                res = worker(job) if args.no_isolate else run_isolated(job, WORKER_TIMEOUT)
                part.write_text(json.dumps(_clean(res)))
            info = info or res.get("info")
            by_method[method] = res
        problems.append(summarise(name, info or {}, by_method))
        problems[-1]["records"] = {m: r.get("records", []) for m, r in by_method.items()}
    results = {"meta": _meta(args), "casiopeia": cas, "problems": problems}
    stem = "hard"
    (out_dir / f"{stem}.json").write_text(json.dumps(_clean(results), indent=1, allow_nan=False))
    md = to_markdown(results)
    (out_dir / f"{stem}.md").write_text(md + "\n")
    print(md)
    if args.quick and args.update_reference:
        ref = {"meta": results["meta"], "problems": [{"problem": p["problem"], "best_cost": p["best_cost"],
                                                      "methods": {m: {"n_success": e["n_success"],
                                                                      "n_starts": e["n_starts"]}
                                                                  for m, e in p["methods"].items()}}
                                                     for p in problems]}
        QUICK_REFERENCE.write_text(json.dumps(_clean(ref), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
