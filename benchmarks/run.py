"""Performance benchmark of trms-id against a SciPy baseline and a CasADi single-shooting peer (issue 7).

Usage::

    python benchmarks/run.py            # full benchmark (long: tens of minutes)
    python benchmarks/run.py --quick    # small sizes, a smoke test of the whole pipeline
    python benchmarks/run.py --cases trms_1x30,sweep --out /tmp/bench

Every (case, method) pair runs in a fresh Python subprocess so that its peak resident memory
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which counts CasADi's and IPOPT's C++ allocations,
unlike ``tracemalloc``) belongs to that fit alone. Writes ``results.json`` and ``results.md`` to
``--out`` (default: this folder). See ``benchmarks/README.md`` for what is measured and how.
"""

from __future__ import annotations

import argparse
import atexit
import datetime as _dt
import json
import math
import os
import platform
import resource
import shutil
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

METHODS = ("trms_id", "scipy", "casadi_peer")
METHOD_LABELS = {"trms_id": "trms-id", "scipy": "SciPy baseline", "casadi_peer": "CasADi single shooting"}
CASE_NAMES = ("trms_1x30", "trms_5x30", "trms_1x60_1k", "trms_1x1000_1k", "gyro_0p2", "sweep")

# --- what is fitted -----------------------------------------------------------------------------------
# TRMS: friction, cable and thrust parameters are free; geometry, motors and couplings stay at the
# Table 2 / default values (they are the truth too). Start = truth × factor, the same for every method.
TRMS_FREE = ("b_v", "b_h", "fc_h", "k_cable", "k_fvp", "k_fhp")
TRMS_START_FACTOR = {"b_v": 1.3, "b_h": 0.7, "fc_h": 1.5, "k_cable": 0.8, "k_fvp": 1.2, "k_fhp": 0.75}
TRMS_SIGMA = 5e-4  # rad, white encoder-like noise on alpha_v and alpha_h (a chosen default)
TRMS_OUTPUTS = ("alpha_v", "alpha_h")
# Rahideh Table 3 mode 4 (main sine 0.5 Hz 1.5 V, tail square 0.5 Hz 1.5 V) for the one-experiment cases and the
# sweep: it moves both axes, and its sine makes every sample a zero-order-hold input step, so the adaptive
# SciPy baseline's cost grows with the sample count like the others' (a pure square wave would favour it).
SINGLE_MODE = 4
QUICK_MODE = 3  # quick runs only check the pipeline
QUICK_ITERATIONS = 10  # iteration limit of every method in quick runs
TRMS_DATA_SUBSTEPS = 4  # RK4 steps per sample when simulating the data
TRMS_FIT_SUBSTEPS = 1  # RK4 steps per sample in trms-id and the CasADi peer (trms-id's default)

# Gyro: linear model, ideal drive loop, time in units of T = 10 µs so that the grid is O(1).
GYRO_T = 1e-5  # s
GYRO_DRIVE_HZ = 10e3  # default omega_zn / 2π of gyro.linear
GYRO_FREE = ("omega_xn", "omega_zn", "Q_x", "J_zz")
# Frequencies are known to a small fraction of the sense bandwidth ω/(2Q) in practice (the drive PLL
# measures ω_z); Q and the Coriolis gain are the uncertain ones.
GYRO_START_FACTOR = {"omega_xn": 1.0 + 2e-4, "omega_zn": 1.0 - 1e-5, "Q_x": 1.3, "J_zz": 0.8}
GYRO_SIGMA = {"theta_x": 1e-6, "theta_z": 1e-5}  # rad (sense amplitude ≈ 3e-5 rad, drive 1e-3 rad)
GYRO_RATE = 1.0  # rad/s, constant platform rate Ω_y
GYRO_SPP = 20  # samples per drive period (the issue asks for ≥ 10)
# At 20 samples per period one RK4 step per sample damps the undamped ideal drive by ≈ (ωh)⁶/144 per step,
# 23 % over 0.2 s — far above the noise, and Q_x absorbs it. Four steps per sample cut that to 0.02 %.
GYRO_DATA_SUBSTEPS = 16
GYRO_FIT_SUBSTEPS = 4

PILOT_ITERATIONS = 10  # iterations assumed when a pilot evaluation predicts the SciPy time (its count on the TRMS sweep)
TIME_LIMIT = 900.0  # s: a peer predicted to run longer is skipped (issue 7: "over 15 minutes")
QUICK_TIME_LIMIT = 120.0

# --- targets of issue 7 -----------------------------------------------------------------------------------
TARGETS = {
    "speedup_scipy_1x30": 50.0,
    "speedup_peer_1x30": 3.0,
    "accuracy_slack": 1.10,  # "equal or better": trms-id max rel. error ≤ 1.1 × the peer's (noise-level parity)
    "time_60k": 60.0,
    "memory_60k_mb": 4096.0,
    "time_1m": 60.0,  # issue 12 item 6: 10⁶ samples, whole estimate() call
    "memory_1m_mb": 4096.0,
    "sweep_exponent": 1.2,
    "build_fraction": 0.20,
    "gyro_vs_trms": 2.0,
}


# ======================================================================================================
# Case specifications
# ======================================================================================================

#: the 10⁶-sample case: trms-id with compiled interval functions (``compile: true``, cache warmed by an
#: untimed fit of a 1 s record first) and the peers skipped (the CasADi peer's graph alone would take
#: tens of minutes; the SciPy baseline hours)
MILLION_OPTIONS = {"compile": True}
SCIPY_RESTARTS = 20  # "run to convergence": least_squares restarted while its cost still falls


def case_specs(quick: bool) -> list[dict]:
    """The benchmark runs as JSON-safe specs (one per data set); the sweep gives several."""
    def trms(name, group, modes, duration, dt, description, **extra):
        return {"name": name, "group": group, "kind": "trms", "modes": list(modes), "duration": duration,
                "dt": dt, "description": description, "data_substeps": TRMS_DATA_SUBSTEPS,
                "fit_substeps": TRMS_FIT_SUBSTEPS, **extra}

    if quick:
        # Square-wave mode 3 has few input steps, which keeps the adaptive SciPy baseline cheap here.
        specs = [
            trms("trms_1x30", "trms_1x30", [QUICK_MODE], 2.0, 0.01, "trms.newton, 1 × 2 s at 100 Hz (quick)"),
            trms("trms_5x30", "trms_5x30", [QUICK_MODE] * 5, 0.3, 0.01,
                 "trms.newton, 5 × 0.3 s at 100 Hz (quick; mode 3 with five noise seeds)"),
            trms("trms_1x60_1k", "trms_1x60_1k", [QUICK_MODE], 0.3, 0.001, "trms.newton, 1 × 0.3 s at 1 kHz (quick)"),
            # quick: interpreted (a cold compile would dominate a CI run; tests/test_hard_problems.py checks it)
            trms("trms_1x1000_1k", "trms_1x1000_1k", [QUICK_MODE], 0.5, 0.001,
                 "trms.newton, 1 × 0.5 s at 1 kHz (quick)", peers=False),
        ]
        gyro_periods = 10
        sweep_n, sweep_duration, sweep_mode = [200, 400], 2.0, QUICK_MODE
    else:
        specs = [
            trms("trms_1x30", "trms_1x30", [SINGLE_MODE], 30.0, 0.01, "trms.newton, 1 experiment × 30 s at 100 Hz"),
            trms("trms_5x30", "trms_5x30", [1, 2, 3, 4, 5], 30.0, 0.01,
                 "trms.newton, 5 experiments (Table 3 modes 1–5) × 30 s at 100 Hz"),
            trms("trms_1x60_1k", "trms_1x60_1k", [SINGLE_MODE], 60.0, 0.001,
                 "trms.newton, 1 experiment × 60 s at 1 kHz"),
            trms("trms_1x1000_1k", "trms_1x1000_1k", [SINGLE_MODE], 1000.0, 0.001,
                 "trms.newton, 1 experiment × 1000 s at 1 kHz (10⁶ samples), compiled intervals",
                 trms_id_options=MILLION_OPTIONS, peers=False),
        ]
        gyro_periods = 2000  # 0.2 s at 10 kHz
        sweep_n, sweep_duration, sweep_mode = [1000, 3000, 10000, 30000, 100000], 30.0, SINGLE_MODE
    dt_phys = 1.0 / (GYRO_DRIVE_HZ * GYRO_SPP)
    specs.append({"name": "gyro_0p2", "group": "gyro_0p2", "kind": "gyro", "duration": gyro_periods / GYRO_DRIVE_HZ,
                  "dt": dt_phys, "data_substeps": GYRO_DATA_SUBSTEPS, "fit_substeps": GYRO_FIT_SUBSTEPS,
                  "description": f"gyro.linear (ideal drive), {gyro_periods / GYRO_DRIVE_HZ:g} s "
                                                f"at {GYRO_SPP} samples per drive period"})
    for n in sweep_n:
        # Fixed record length, sample rate varied: the information in the data and hence the iteration
        # count stay comparable, so the exponent measures the cost per sample (a 1 s record at 1 kHz
        # is too short to identify the friction and the fit wanders to the iteration limit).
        specs.append(trms(f"sweep_{n}", "sweep", [sweep_mode], sweep_duration, sweep_duration / (n - 1),
                          f"trms.newton size sweep, N = {n} samples over {sweep_duration:g} s "
                          f"({(n - 1) / sweep_duration:.4g} Hz)"))
    for spec in specs:
        spec["iteration_limit"] = QUICK_ITERATIONS if quick else None
    # Sweep first: its small sizes give the power laws used to predict (and skip) long peer runs.
    return sorted(specs, key=lambda s: (s["group"] != "sweep", s.get("duration", 0)))


def n_samples(spec: dict) -> int:
    n = int(round(spec["duration"] / spec["dt"])) + 1
    return n * (len(spec["modes"]) if spec["kind"] == "trms" else 1)


# ======================================================================================================
# Problems (built identically in every worker)
# ======================================================================================================

def build_problem(spec: dict) -> dict:
    """Synthetic data, truth, start and the three estimators' views of the same problem."""
    from trms_id.estimation import EstimationOptions, Experiment
    from trms_id.integrators import IntegratorOptions
    from trms_id.models.registry import build_model
    from trms_id.data.synthetic import make_synthetic

    import baselines as bl

    # Data are simulated finer than the fits' RK4 steps, so that no method fits its own discretisation.
    data_integrator = IntegratorOptions(substeps=int(spec["data_substeps"]))
    if spec["kind"] == "trms":
        model = build_model("trms.newton")
        free, factor, outputs = TRMS_FREE, TRMS_START_FACTOR, TRMS_OUTPUTS
        sigma = {o: TRMS_SIGMA for o in outputs}
        datasets = [make_synthetic(model, f"rahideh_mode_{mode}", duration=spec["duration"], dt=spec["dt"],
                                   noise={o: {"sigma": sigma[o]} for o in outputs}, seed=100 + k,
                                   integrator=data_integrator, name=f"mode{mode}_{k}")
                    for k, mode in enumerate(spec["modes"])]
        xdot, _ = model.reduced_ode()
        rhs = bl.trms_rhs
        rhs_kwargs = bl.trms_lumped_kwargs
    else:
        model = build_model("gyro.linear", options={"drive": "ideal", "time_scale": GYRO_T})
        free, factor = GYRO_FREE, GYRO_START_FACTOR
        outputs = tuple(GYRO_SIGMA)
        sigma = dict(GYRO_SIGMA)
        dt = spec["dt"] / GYRO_T  # model time τ = t/T
        datasets = [make_synthetic(model, inputs={"rate_x": 0.0, "rate_y": GYRO_RATE}, duration=spec["duration"] / GYRO_T,
                                   dt=dt, noise={o: {"sigma": sigma[o]} for o in outputs}, seed=200,
                                   integrator=data_integrator, name="gyro")]
        xdot = model.ode
        rhs = bl.gyro_rhs
        rhs_kwargs = bl.gyro_kwargs(GYRO_T)
    import casadi as ca

    truth = model.parameters.value_dict()
    params = model.parameters
    for p in model.parameters:
        if p.name in free:
            params = params.updated(p.name, vary=True, value=p.value * factor[p.name])
        else:
            params = params.updated(p.name, vary=False)
    experiments = []
    peer_exps = []
    for ds in datasets:
        u = ds.columns(model.input_names)
        y = ds.columns(outputs)
        experiments.append(Experiment(ds.name, ds.t, u, y, outputs, x0={}, x0_free="none"))
        peer_exps.append(bl.PeerExperiment(np.asarray(ds.t), np.asarray(u), np.asarray(y), model.x0.copy()))
    free_params = [params[n] for n in free]
    peer = bl.PeerProblem(
        experiments=peer_exps,
        output_index=[model.state_names.index(o) for o in outputs],  # both models measure states directly
        sigma=np.array([sigma[o] for o in outputs]),
        free=list(free), fixed=truth,
        start=np.array([p.value for p in free_params]),
        lower=np.array([p.lower for p in free_params]), upper=np.array([p.upper for p in free_params]),
        typical=np.array([p.typical for p in free_params]),
        rhs=rhs, rhs_kwargs=rhs_kwargs,
        ode=ca.Function("ode", [model.x, model.u, model.p], [xdot], ["x", "u", "p"], ["xdot"]),
        param_names=list(model.parameters.names))
    return {"model": model, "experiments": experiments, "parameters": params, "truth": truth, "free": list(free),
            "noise_sigma": sigma, "peer": peer, "EstimationOptions": EstimationOptions}


def parameter_errors(values: dict, truth: dict, free) -> dict:
    rel = {k: (values[k] - truth[k]) / abs(truth[k]) for k in free}
    arr = np.array(list(rel.values()))
    finite = bool(np.all(np.isfinite(arr)))
    return {"relative": rel,
            "max_rel": float(np.max(np.abs(arr))) if finite else None,
            "rms_rel": float(np.sqrt(np.mean(arr ** 2))) if finite else None}


# ======================================================================================================
# Worker: one (spec, method) in this process
# ======================================================================================================

def _hwm_mb() -> float:
    """High-water mark of the resident set so far (MB), from /proc (Linux) or getrusage."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_worker(spec: dict, method: str, estimator_options: dict | None = None,
               time_limit: float | None = None) -> dict:
    """Fit one benchmark problem with one method; returns a JSON-safe record.

    ``time_limit`` (s), for the SciPy baseline only: skip it when a pilot evaluation shows it would run longer.
    """
    import casadi  # noqa: F401  (import cost outside the timings)

    import baselines as bl
    from trms_id.estimation import estimate

    rss_import = _hwm_mb()
    prob = build_problem(spec)
    rss_data = _hwm_mb()
    rec: dict = {"method": method, "status": "ok"}
    t0 = time.perf_counter()
    if method == "trms_id":
        base = {"noise_sigma": prob["noise_sigma"], "integrator": {"substeps": int(spec["fit_substeps"])},
                **spec.get("trms_id_options", {})}
        if spec.get("iteration_limit"):
            base["max_iter"] = int(spec["iteration_limit"])
        opts = prob["EstimationOptions"].from_mapping({**base, **(estimator_options or {})})
        if opts.compile:
            # Warm the compiled-function cache with an untimed fit of a short head of the record. The
            # interval functions depend on the model structure and the interval *lengths*, not on the
            # record length, so the head must be cut into intervals of the lengths the long record gets
            # (max_nodes lengthens them: 51 samples and a 44-sample tail for 10⁶ samples) — a head of
            # 1001 samples at the configured 10 left both to a cold compile inside the timed call.
            import dataclasses

            from trms_id.estimation.options import effective_shooting_interval
            from trms_id.estimation.shooting import interval_split
            length = effective_shooting_interval(opts, sum(e.n for e in prob["experiments"]))
            short = []
            for e in prob["experiments"]:
                k = 20 * length + interval_split(e.n, length)[3]  # 20 full intervals and the same tail
                short.append(dataclasses.replace(e, t=e.t[:k], u=e.u[:k], y=e.y[:k]))
            # A fresh cache folder: the warm-up always compiles cold, so its time is what a user's first fit
            # of this model structure pays on top of the timed call (reported beside it).
            if opts.compile_cache is None:
                fresh_cache = tempfile.mkdtemp(prefix="trms_id_jit_")
                atexit.register(shutil.rmtree, fresh_cache, True)  # removed however the worker ends
                opts = dataclasses.replace(opts, compile_cache=fresh_cache)
            t_warm = time.perf_counter()
            estimate(prob["model"], short, prob["parameters"],
                     dataclasses.replace(opts, max_iter=1, shooting_interval=length))
            rec["wall_time_warmup"] = time.perf_counter() - t_warm
            rss_data = _hwm_mb()
            t0 = time.perf_counter()
        res = estimate(prob["model"], prob["experiments"], prob["parameters"], opts)
        call = time.perf_counter() - t0
        values = {k: res.parameters[k].value for k in prob["free"]}
        rec.update(success=bool(res.success), message=res.message, iterations=int(res.iterations),
                   wall_time_init=float(res.wall_time_init), wall_time_build=float(res.wall_time_build),
                   wall_time_solve=float(res.wall_time_solve),
                   wall_time_analysis=float(res.wall_time_analysis), wall_time_call=call,
                   options=opts.to_dict())
    elif method == "scipy":
        if time_limit is not None:
            # No smaller size of this problem was measured (the gyro): one evaluation at the start, times
            # the n_free + 1 evaluations of a finite-difference iteration, times a typical iteration count.
            pilot = bl.scipy_pilot(prob["peer"])
            bound = pilot * (len(prob["free"]) + 1) * PILOT_ITERATIONS
            if bound > time_limit:
                return {"method": method, "status": "skipped", "extrapolated_time": bound, "pilot_time": pilot,
                        "message": f"one evaluation took {pilot:.3g} s: ≥ {bound:.0f} s for {PILOT_ITERATIONS} "
                                   f"iterations > limit {time_limit:.0f} s (estimate)",
                        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
            t0 = time.perf_counter()  # the pilot is not part of the fit
        r = bl.scipy_fit(prob["peer"], max_nfev=spec.get("iteration_limit"),
                         restarts=0 if spec.get("iteration_limit") else SCIPY_RESTARTS,
                         time_limit=0.8 * (time_limit or TIME_LIMIT))
        values = r.values
        rec.update(success=r.success, message=r.message, iterations=r.iterations, wall_time_build=r.wall_time_build,
                   wall_time_solve=r.wall_time_solve, details=r.extra)
    elif method == "casadi_peer":
        r = bl.casadi_peer_fit(prob["peer"], substeps=int(spec["fit_substeps"]),
                               max_iter=int(spec.get("iteration_limit") or 200))
        values = r.values
        rec.update(success=r.success, message=r.message, iterations=r.iterations, wall_time_build=r.wall_time_build,
                   wall_time_solve=r.wall_time_solve, details=r.extra)
    else:
        raise ValueError(f"unknown method {method!r} (choose from {', '.join(METHODS)})")
    # trms-id's initial simulation (numerical work before the graph is built) is its own column; the
    # peers simulate inside their solve.
    rec.setdefault("wall_time_init", 0.0)
    rec["wall_time_total"] = rec["wall_time_init"] + rec["wall_time_build"] + rec["wall_time_solve"]
    rec["parameters"] = values
    rec["errors"] = parameter_errors(values, prob["truth"], prob["free"])
    rec["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    rec["rss_after_import_mb"] = rss_import
    rec["rss_after_data_mb"] = rss_data
    return rec


# ======================================================================================================
# Parent: orchestration, skipping, summaries
# ======================================================================================================

def _power_law(sizes, times):
    """(exponent, prefactor) of times ≈ c·size^b by least squares in log-log; None with < 2 points."""
    pts = [(s, t) for s, t in zip(sizes, times) if s and t and s > 0 and t > 0]
    if len(pts) < 2 or len({s for s, _ in pts}) < 2:
        return None
    ls = np.log([s for s, _ in pts])
    lt = np.log([t for _, t in pts])
    b, a = np.polyfit(ls, lt, 1)
    return float(b), float(np.exp(a))


def _size(spec: dict, method: str) -> float:
    """Size variable of the skip prediction: the sample count (every sample is an input step, see SINGLE_MODE)."""
    return float(n_samples(spec))


def _predict(history: dict, spec: dict, method: str) -> float | None:
    """Predicted total time of ``method`` on ``spec`` from its measured TRMS sweep points (last three)."""
    if spec["kind"] != "trms":
        return None
    pts = history.get(method, [])[-3:]
    if not pts:
        return None
    fit = _power_law([p[0] for p in pts], [p[1] for p in pts])
    b, c = fit if fit is not None else (0.0, 0.0)  # one point: linear from it (below)
    if b < 1.0:
        # Never extrapolate sub-linearly (the work per sample does not shrink): linear from the largest point.
        s_last, t_last = max(pts)
        b, c = 1.0, t_last / s_last
    return c * _size(spec, method) ** b


def run_one(spec: dict, method: str, *, isolate: bool, timeout: float, estimator_options: dict | None,
            pilot_limit: float | None = None) -> dict:
    if not isolate:
        t0 = time.perf_counter()
        try:
            return run_worker(spec, method, estimator_options, pilot_limit)
        except Exception as exc:  # a crash of one method must not lose the others' results
            return {"method": method, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                    "elapsed": time.perf_counter() - t0}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "record.json"
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker",
               json.dumps({"spec": spec, "method": method, "estimator_options": estimator_options or {},
                           "time_limit": pilot_limit}),
               "--worker-out", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=str(ROOT))
        except subprocess.TimeoutExpired:
            return {"method": method, "status": "timeout", "message": f"killed after {timeout:.0f} s",
                    "elapsed": time.perf_counter() - t0}
        if proc.returncode != 0 or not out.exists():
            tail = (proc.stderr or proc.stdout or "").strip().splitlines()[-5:]
            return {"method": method, "status": "error", "message": " | ".join(tail) or f"exit code {proc.returncode}",
                    "elapsed": time.perf_counter() - t0}
        return json.loads(out.read_text())


def _ratios(methods: dict) -> dict:
    """Per method: its fit time over trms-id's, its time over the baseline's, its error over trms-id's."""
    def t(rec):
        if rec.get("status") == "ok":
            return rec["wall_time_total"], False
        if rec.get("extrapolated_time") is not None:
            return rec["extrapolated_time"], True
        return None, False

    out = {}
    t_ref, _ = t(methods.get("trms_id", {}))
    t_base, base_extra = t(methods.get("scipy", {}))
    e_ref = methods.get("trms_id", {}).get("errors", {}).get("max_rel")
    for name, rec in methods.items():
        tm, extra = t(rec)
        e = rec.get("errors", {}).get("max_rel")
        out[name] = {
            "time_over_trms_id": tm / t_ref if tm and t_ref else None,
            "time_over_baseline": tm / t_base if tm and t_base else None,
            "error_over_trms_id": e / e_ref if e is not None and e_ref else None,
            "extrapolated": bool(extra or (name != "scipy" and base_extra)),
        }
    return out


def summarise(runs: list[dict], quick: bool) -> dict:
    """Cases, sweep fits and target checks from the run records."""
    cases = [r for r in runs if r["spec"]["group"] != "sweep"]
    sweep = [r for r in runs if r["spec"]["group"] == "sweep"]
    for r in runs:
        r["ratios"] = _ratios(r["methods"])
    sw = {"N": [n_samples(r["spec"]) for r in sweep], "methods": {}}
    for m in METHODS:
        tot = [r["methods"].get(m, {}).get("wall_time_total") if r["methods"].get(m, {}).get("status") == "ok" else None
               for r in sweep]
        it = [r["methods"].get(m, {}).get("iterations") for r in sweep]
        solve = [r["methods"].get(m, {}).get("wall_time_solve") for r in sweep]
        per_it = [s / i if s and i else None for s, i in zip(solve, it)]
        build = [r["methods"].get(m, {}).get("wall_time_build") for r in sweep]
        frac = [b / t_ if b is not None and t_ else None for b, t_ in zip(build, tot)]
        init = [r["methods"].get(m, {}).get("wall_time_init") for r in sweep]
        frac_init = [i / t_ if i is not None and t_ else None for i, t_ in zip(init, tot)]
        fit_tot = _power_law(sw["N"], tot)
        fit_it = _power_law(sw["N"], per_it)
        sw["methods"][m] = {"wall_time_total": tot, "iterations": it, "solve_time_per_iteration": per_it,
                            "build_fraction": frac, "init_fraction": frac_init,
                            "exponent_total": fit_tot[0] if fit_tot else None,
                            "exponent_per_iteration": fit_it[0] if fit_it else None,
                            "prefactor_total": fit_tot[1] if fit_tot else None}
    targets = _targets({r["spec"]["group"]: r for r in cases}, sw)
    return {"cases": cases, "sweep": {"runs": sweep, **sw}, "targets": targets}


def _targets(cases: dict, sw: dict) -> list[dict]:
    out = []

    def add(name, target, measured, ok, note=""):
        out.append({"name": name, "target": target, "measured": measured,
                    "pass": None if ok is None else bool(ok), "note": note})

    c = cases.get("trms_1x30")
    if c:
        rat = c["ratios"]
        for peer, key in (("scipy", "speedup_scipy_1x30"), ("casadi_peer", "speedup_peer_1x30")):
            v = rat.get(peer, {}).get("time_over_trms_id")
            e_ref = c["methods"].get("trms_id", {}).get("errors", {}).get("max_rel")
            e_peer = c["methods"].get(peer, {}).get("errors", {}).get("max_rel")
            # "at equal accuracy": a speed-up counts only when the peer's answer is as accurate (to the
            # slack) as trms-id's — a peer that stopped early at a worse answer gives no speed-up figure
            equal = None if e_ref is None or e_peer is None else e_peer <= TARGETS["accuracy_slack"] * e_ref
            note = "peer time extrapolated (skipped)" if rat.get(peer, {}).get("extrapolated") else ""
            if equal is False:
                note = (f"peer stopped at max rel. error {e_peer:.3g} vs trms-id's {e_ref:.3g}: not at equal "
                        "accuracy, no speed-up at equal accuracy can be stated")
            if equal is False:
                add(f"1×30 s: speed-up over {METHOD_LABELS[peer]} at equal accuracy", f"≥ {TARGETS[key]:g}×",
                    {"time ratio (not at equal accuracy)": v}, False, note)
            else:
                add(f"1×30 s: speed-up over {METHOD_LABELS[peer]} at equal accuracy", f"≥ {TARGETS[key]:g}×", v,
                    None if v is None or equal is None else v >= TARGETS[key], note)
            ok = None if e_ref is None or e_peer is None else e_ref <= TARGETS["accuracy_slack"] * e_peer
            add(f"1×30 s: accuracy vs {METHOD_LABELS[peer]}",
                f"max rel. error ≤ {TARGETS['accuracy_slack']:g} × peer's",
                None if e_ref is None or e_peer is None else {"trms_id": e_ref, "peer": e_peer}, ok)
    c = cases.get("trms_1x60_1k")
    if c:
        rec = c["methods"].get("trms_id", {})
        okrun = rec.get("status") == "ok"
        v = rec.get("wall_time_call") if okrun else None
        add("1×60 s at 1 kHz: total time (estimate() call incl. analysis)", f"< {TARGETS['time_60k']:g} s", v,
            None if v is None else v < TARGETS["time_60k"])
        v = rec.get("peak_rss_mb") if okrun else None
        add("1×60 s at 1 kHz: peak memory", f"< {TARGETS['memory_60k_mb']:g} MB", v,
            None if v is None else v < TARGETS["memory_60k_mb"])
    c = cases.get("trms_1x1000_1k")
    if c:
        rec = c["methods"].get("trms_id", {})
        okrun = rec.get("status") == "ok"
        v = rec.get("wall_time_call") if okrun else None
        add("1×1000 s at 1 kHz (10⁶ samples): total time (estimate() call incl. analysis)",
            f"< {TARGETS['time_1m']:g} s", v, None if v is None else v < TARGETS["time_1m"],
            "compiled intervals, cache warm" + (f"; the untimed warm-up that compiled them cold took "
                                                f"{rec['wall_time_warmup']:.0f} s" if rec.get("wall_time_warmup")
                                                else ""))
        v = rec.get("peak_rss_mb") if okrun else None
        add("1×1000 s at 1 kHz (10⁶ samples): peak memory", f"< {TARGETS['memory_1m_mb']:g} MB", v,
            None if v is None else v < TARGETS["memory_1m_mb"])
    m = sw["methods"].get("trms_id", {})
    if m.get("exponent_total") is not None:
        add("sweep: cost exponent (total fit time vs N)", f"≤ {TARGETS['sweep_exponent']:g}", m["exponent_total"],
            m["exponent_total"] <= TARGETS["sweep_exponent"])
        fr = [f for f in m["build_fraction"] if f is not None]
        add("sweep: graph build fraction at every size", f"< {TARGETS['build_fraction']:.0%}", max(fr) if fr else None,
            (max(fr) < TARGETS["build_fraction"]) if fr else None)
    c = cases.get("gyro_0p2")
    if c and m.get("exponent_total") is not None:
        rec = c["methods"].get("trms_id", {})
        if rec.get("status") == "ok":
            n = n_samples(c["spec"])
            t_trms = m["prefactor_total"] * n ** m["exponent_total"]
            inside = min(sw["N"]) <= n <= max(sw["N"])
            v = rec["wall_time_total"] / t_trms
            add("gyro vs TRMS at the same sample count", f"≤ {TARGETS['gyro_vs_trms']:g}×", v,
                v <= TARGETS["gyro_vs_trms"],
                f"TRMS time at N = {n} from the sweep power law ({'interpolated' if inside else 'extrapolated'})")
    return out


# --- report -----------------------------------------------------------------------------------------------

def _fmt(v, spec=".3g"):
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _method_row(name: str, rec: dict, ratio: dict) -> str:
    st = rec.get("status", "—")
    if st == "ok":
        status = "ok" if rec.get("success") else "not converged"
        total = _fmt(rec["wall_time_total"])
    elif rec.get("extrapolated_time") is not None:
        status = st
        total = f"≈{_fmt(rec['extrapolated_time'])} (extrap.)"
    else:
        status = st
        total = "—"
    err = rec.get("errors", {})
    cells = [METHOD_LABELS[name], status, _fmt(rec.get("wall_time_init")), _fmt(rec.get("wall_time_build")),
             _fmt(rec.get("wall_time_solve")), total,
             _fmt(rec.get("iterations")), _fmt(rec.get("peak_rss_mb"), ".0f"), _fmt(err.get("max_rel")),
             _fmt(err.get("rms_rel")), _fmt(ratio.get("time_over_baseline")), _fmt(ratio.get("time_over_trms_id"))]
    return "| " + " | ".join(cells) + " |"


_HEADER = ("| method | status | init s | build s | solve s | total s | iterations | peak RSS MB | max rel. err | "
           "RMS rel. err | time / baseline | time / trms-id |\n|---|---|---|---|---|---|---|---|---|---|---|---|")


def to_markdown(results: dict) -> str:
    meta = results["meta"]
    lines = [f"# trms-id performance benchmark{' (quick run)' if meta['quick'] else ''}", "",
             f"Run {meta['date']} on {meta['machine']} ({meta['cpu_count']} CPUs), Python {meta['python']}, "
             f"CasADi {meta['casadi']}, SciPy {meta['scipy']}, commit {meta['commit']}. "
             "Timings are wall-clock on a shared machine and noisy; ratios compare runs of the same invocation.", ""]
    if meta.get("command"):
        lines += [f"Command: `python {meta['command']}`.", ""]
    ran = {m for c in results.get("cases", []) for m in c.get("methods", {})}
    if "scipy" not in ran:
        lines += ["The SciPy baseline was not run in this invocation (its rows read —): it is compared run to "
                  "convergence, from the same far starts, at equal accuracy, in `hard.md` "
                  "(`benchmarks/hard.py`).", ""]
    lines += ["## Targets (issue 7)", "", "| target | required | measured | pass |", "|---|---|---|---|"]
    for t in results["targets"]:
        meas = t["measured"]
        if isinstance(meas, dict):
            meas = ", ".join(f"{k} {_fmt(v)}" for k, v in meas.items())
        else:
            meas = _fmt(meas)
        note = f" ({t['note']})" if t.get("note") else ""
        lines.append(f"| {t['name']}{note} | {t['target']} | {meas} | {_fmt(t['pass'])} |")
    lines.append("")
    order = {name: k for k, name in enumerate(CASE_NAMES)}
    for c in sorted(results["cases"], key=lambda c: order.get(c["spec"]["group"], len(order))):
        spec = c["spec"]
        lines += [f"## {spec['name']}: {spec['description']}", "",
                  f"{n_samples(spec)} samples; free parameters {', '.join(c['free'])}.", "", _HEADER]
        for m in METHODS:
            if m in c["methods"]:
                lines.append(_method_row(m, c["methods"][m], c["ratios"].get(m, {})))
        lines.append("")
    sw = results["sweep"]
    if sw["runs"]:
        lines += [f"## Size sweep (trms.newton, Table 3 mode {SINGLE_MODE}, fixed record length, sample rate varied)", "",
                  "| N | " + " | ".join(f"{METHOD_LABELS[m]} total s (iter)" for m in METHODS) + " | trms-id build share | trms-id initial-simulation share |",
                  "|---|" + "---|" * (len(METHODS) + 2)]
        for k, n in enumerate(sw["N"]):
            cells = [str(n)]
            for m in METHODS:
                rec = sw["runs"][k]["methods"].get(m, {})
                if rec.get("status") == "ok":
                    cells.append(f"{_fmt(rec['wall_time_total'])} ({rec.get('iterations')})")
                elif rec.get("extrapolated_time") is not None:
                    cells.append(f"{rec['status']}, ≈{_fmt(rec['extrapolated_time'])} extrap.")
                else:
                    cells.append(rec.get("status", "—"))
            for key in ("build_fraction", "init_fraction"):
                frac = sw["methods"]["trms_id"].get(key, [None] * len(sw["N"]))[k]
                cells.append(_fmt(None if frac is None else 100 * frac, ".1f") + ("%" if frac is not None else ""))
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        for m in METHODS:
            d = sw["methods"][m]
            lines.append(f"- {METHOD_LABELS[m]}: cost exponent (total) {_fmt(d['exponent_total'])}, "
                         f"per iteration {_fmt(d['exponent_per_iteration'])}")
        lines.append("")
    return "\n".join(lines)


def _meta(quick: bool, args) -> dict:
    import casadi as ca
    import scipy

    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=str(ROOT), timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"date": _dt.datetime.now().isoformat(timespec="seconds"), "quick": quick,
            "machine": f"{platform.system()} {platform.machine()}", "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "casadi": ca.__version__, "scipy": scipy.__version__,
            "numpy": np.__version__, "commit": commit, "command": " ".join(sys.argv),
            "isolated_processes": not args.no_isolate, "time_limit_s": args.time_limit,
            "trms": {"free": list(TRMS_FREE), "start_factor": TRMS_START_FACTOR, "noise_sigma_rad": TRMS_SIGMA,
                     "outputs": list(TRMS_OUTPUTS)},
            "gyro": {"free": list(GYRO_FREE), "start_factor": GYRO_START_FACTOR, "noise_sigma_rad": GYRO_SIGMA,
                     "time_scale_s": GYRO_T, "samples_per_drive_period": GYRO_SPP, "rate_y": GYRO_RATE},
            "targets": TARGETS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke test of the pipeline)")
    ap.add_argument("--cases", default=",".join(CASE_NAMES),
                    help=f"comma-separated subset of {', '.join(CASE_NAMES)}")
    ap.add_argument("--methods", default=",".join(METHODS), help=f"comma-separated subset of {', '.join(METHODS)}")
    ap.add_argument("--out", default=None,
                    help="folder for results.json and results.md (default: this folder; benchmarks/quick/ with "
                         "--quick, which is git-ignored: quick results are not committed)")
    ap.add_argument("--time-limit", type=float, default=None,
                    help=f"seconds; peers predicted to take longer are skipped (default {TIME_LIMIT:g}, "
                         f"quick {QUICK_TIME_LIMIT:g})")
    ap.add_argument("--no-isolate", action="store_true", help="run in this process (peak memory not per fit)")
    ap.add_argument("--estimator-options", default="{}", help="JSON mapping of EstimationOptions overrides")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--worker-out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        job = json.loads(args.worker)
        rec = run_worker(job["spec"], job["method"], job.get("estimator_options"), job.get("time_limit"))
        Path(args.worker_out).write_text(json.dumps(rec))
        return 0

    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [c for c in cases if c not in CASE_NAMES] + [m for m in methods if m not in METHODS]
    if bad:
        ap.error(f"unknown case or method {bad[0]!r} (cases: {', '.join(CASE_NAMES)}; methods: {', '.join(METHODS)})")
    try:
        est_opts = json.loads(args.estimator_options)
    except json.JSONDecodeError as exc:
        ap.error(f"--estimator-options is not JSON: {exc}")
    if args.time_limit is None:
        args.time_limit = QUICK_TIME_LIMIT if args.quick else TIME_LIMIT
    out_dir = Path(args.out) if args.out else (HERE / "quick" if args.quick else HERE)
    out_dir.mkdir(parents=True, exist_ok=True)

    specs = [s for s in case_specs(args.quick) if s["group"] in cases]
    history: dict[str, list[tuple[float, float]]] = {}
    runs = []
    for spec in specs:
        recs = {}
        for method in methods:
            pred = _predict(history, spec, method) if method != "trms_id" else None
            if method != "trms_id" and spec.get("peers") is False:
                recs[method] = {"method": method, "status": "skipped",
                                "message": "not run on this case (the 10⁶-sample scale case measures trms-id alone)"}
            elif pred is not None and pred > args.time_limit:
                recs[method] = {"method": method, "status": "skipped", "extrapolated_time": pred,
                                "message": f"predicted {pred:.0f} s > limit {args.time_limit:.0f} s "
                                           "(power law of this run's smaller sweep sizes)"}
            else:
                # A peer that overruns is killed at the limit; trms-id gets a generous margin.
                limit = args.time_limit * (4.0 if method == "trms_id" else 1.0) + 60.0
                pilot = args.time_limit if (method == "scipy" and pred is None and spec["group"] != "sweep") else None
                recs[method] = run_one(spec, method, isolate=not args.no_isolate, timeout=limit,
                                       estimator_options=est_opts, pilot_limit=pilot)
                if recs[method].get("status") == "timeout" and pred is not None:
                    recs[method]["extrapolated_time"] = pred
                if spec["group"] == "sweep" and recs[method].get("status") == "ok":
                    history.setdefault(method, []).append((_size(spec, method), recs[method]["wall_time_total"]))
            r = recs[method]
            print(f"[bench] {spec['name']:<14} {METHOD_LABELS[method]:<24} {r.get('status'):<8} "
                  f"total {_fmt(r.get('wall_time_total', r.get('extrapolated_time')))} s, "
                  f"iter {_fmt(r.get('iterations'))}, peak {_fmt(r.get('peak_rss_mb'), '.0f')} MB, "
                  f"max rel err {_fmt(r.get('errors', {}).get('max_rel'))}", file=sys.stderr, flush=True)
        free = list(TRMS_FREE if spec["kind"] == "trms" else GYRO_FREE)
        runs.append({"spec": spec, "n_samples": n_samples(spec), "free": free, "methods": recs})

    results = {"meta": _meta(args.quick, args), **summarise(runs, args.quick)}
    (out_dir / "results.json").write_text(json.dumps(_clean(results), indent=1, allow_nan=False))
    md = to_markdown(results)
    (out_dir / "results.md").write_text(md + "\n")
    print(md)
    return 0


def _clean(o):
    """JSON-safe copy: numpy scalars and arrays to Python, NaN/inf to None."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return [_clean(v) for v in o.tolist()]
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


if __name__ == "__main__":
    sys.exit(main())
