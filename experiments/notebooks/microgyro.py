# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Vibratory microgyro: the sense amplitude, identification of the resonator and its couplings, and a
# # consumer gyro at the output level
#
# 1. **Sense amplitude vs frequency mismatch** (`gyro.linear`, ideal drive θ_z = Z₀·cos ω_zn·t): simulated
#    steady-state amplitude of the sense axis against the analytic formula of models.md §4 (seed 002 eqs.
#    80–88).
# 2. **Identification** of ω_xn, Q_x, the Coriolis gain J_zz/J_xx, the quadrature (stiffness) coupling κ_xz and
#    the zero-rate output (damping) coupling ν_xz (`gyro.anisoelastic`, whose coupling slots hold the
#    `gyro_coupling` terms) from drive and sense records at two platform rates — and what happens at one rate.
# 3. **The packaged consumer gyro** (`gyro.output`, models.md §5) fitted to an MPU6050 against an encoder
#    (`mpu6050_*` manifest datasets; skipped without the data directory).
#
# Time base: ω_n/2π = 10 kHz, and the models' `time_scale` option T = 10 µs makes the model time τ = t/T, so
# a drive period is 10 τ-units and the solver sees O(1) numbers (`trms_id/models/gyro.py`). Every time
# below is in τ-units unless it says s. **Quick mode** (`TRMS_ID_QUICK=1`): fewer sweep points, shorter records.

# %%
import math
import os
import sys
import tempfile
from pathlib import Path

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # headless when run as a script (CI); inline figures in Jupyter
import matplotlib.pyplot as plt
import numpy as np

import trms_id
from trms_id.config import parse_config
from trms_id.estimation import EstimationOptions, Experiment, estimate
from trms_id.integrators import IntegratorOptions
from trms_id.data.measured import data_dir, dataset_status, load_measured
from trms_id.models.registry import build_model
from trms_id.pipeline import run_fit
from trms_id.reporting.tables import markdown_table
from trms_id.simulation import simulate
from trms_id.data.synthetic import make_synthetic

QUICK = os.environ.get("TRMS_ID_QUICK", "").strip() not in ("", "0")
ROOT = Path(trms_id.__file__).resolve().parent.parent
WORK = Path(tempfile.mkdtemp(prefix="trms_nb_gyro_"))
FIGURES = WORK / "figures" if QUICK else ROOT / "experiments" / "notebooks" / "figures"
FIGURES.mkdir(parents=True, exist_ok=True)

T = 1e-5  # s, time scale of the models (τ = t/T)
W_N = 2 * math.pi * 10e3  # rad/s, ω_n of the models' defaults (typical magnitude, models.md §4)
PERIOD = 2 * math.pi / (W_N * T)  # drive period in τ-units (= 10)
SPP = 20  # samples per drive period
RK4 = IntegratorOptions("rk4", substeps=2)
print(f"quick mode: {QUICK}; figures in {FIGURES}")

# %% [markdown]
# ## 1. Sense amplitude vs frequency mismatch
#
# Open loop, constant input rate Ω_y, sense axis at rest initially; after the transient (time constant
# 2Q_x/ω_xn) the sense axis oscillates at the drive frequency with amplitude
#
# |X₀| = (J_zz/J_xx)·Z₀·ω_zn·|Ω_y| / √((ω_xn² − ω_zn²)² + (ω_xn·ω_zn/Q_x)²)
#
# and at matched frequencies |X₀/Z₀| = J_zz·Q_x·|Ω_y| / (J_xx·ω_n). The simulated amplitude is the
# least-squares fit of a·cos ω_zn·τ + b·sin ω_zn·τ + c over the last periods of each run.

# %%
lin = build_model("gyro.linear", options={"drive": "ideal", "time_scale": T})
P = lin.parameters
J_xx, J_zz = P["J_xx"].value, P["J_zz"].value
Z0 = dict(zip(lin.state_names, lin.x0))["theta_z"]
Q_SWEEP = 50.0 if QUICK else 100.0  # a low Q keeps the transient short (it decays by e every Q/π periods)
N_PERIODS = 150 if QUICK else 300
mismatch = np.linspace(-0.03, 0.03, 9 if QUICK else 25)  # (ω_xn − ω_zn)/ω_zn
OMEGA_Y = 1.0  # rad/s

t = np.arange(0, N_PERIODS * SPP + 1) * (PERIOD / SPP)
tail = t >= t[-1] - 40 * PERIOD
wz = W_N * T  # drive frequency in rad per τ-unit
basis = np.column_stack([np.cos(wz * t[tail]), np.sin(wz * t[tail]), np.ones(tail.sum())])
amp_sim = []
for m in mismatch:
    wx = W_N * (1 + m)
    sim = simulate(lin, t, {"rate_x": 0.0, "rate_y": OMEGA_Y}, {"omega_xn": wx, "omega_zn": W_N, "Q_x": Q_SWEEP},
                   None, RK4)
    coef, *_ = np.linalg.lstsq(basis, sim["theta_x"][tail], rcond=None)
    amp_sim.append(math.hypot(coef[0], coef[1]))
amp_sim = np.array(amp_sim)


def sense_amplitude(wx, wz_, q, omega_y=OMEGA_Y):
    """models.md §4: open-loop sense amplitude |X₀| (rad)."""
    return (J_zz / J_xx) * Z0 * wz_ * abs(omega_y) / np.sqrt((wx ** 2 - wz_ ** 2) ** 2 + (wx * wz_ / q) ** 2)


fine = np.linspace(mismatch[0], mismatch[-1], 400)
amp_ana = sense_amplitude(W_N * (1 + mismatch), W_N, Q_SWEEP)
rel_err = amp_sim / amp_ana - 1
matched = J_zz * Q_SWEEP * OMEGA_Y / (J_xx * W_N) * Z0
print(f"matched-frequency formula |X0| = {matched:.4g} rad; simulated at zero mismatch "
      f"{amp_sim[np.argmin(abs(mismatch))]:.4g} rad")
print(f"largest relative deviation simulation vs formula over the sweep: {np.max(abs(rel_err)):.2e}")
print("(RK4 with 40 steps per drive period: its amplitude/phase error at the resonance is of order 1e-4)")

fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained")
axes[0].semilogy(100 * fine, sense_amplitude(W_N * (1 + fine), W_N, Q_SWEEP), color="C0", label="models.md §4 formula")
axes[0].semilogy(100 * mismatch, amp_sim, "o", color="C3", ms=4, label="simulated (gyro.linear)")
axes[0].set_ylabel("sense amplitude |X₀| [rad]")
axes[0].set_title(f"Ω_y = {OMEGA_Y} rad/s, Q_x = {Q_SWEEP:g}, Z₀ = {Z0:g} rad, ω_zn/2π = 10 kHz", fontsize="small")
axes[0].legend(fontsize="small")
axes[1].plot(100 * mismatch, rel_err, "o-", color="C3", ms=4)
axes[1].set_ylabel("simulated / formula − 1")
axes[1].set_xlabel("frequency mismatch (ω_xn − ω_zn)/ω_zn [%]")
for ax in axes:
    ax.grid(alpha=0.3)
fig.savefig(FIGURES / "gyro_sense_amplitude.png", dpi=80)

# %% [markdown]
# ## 2. Identifying ω_xn, Q_x, the Coriolis gain and the couplings
#
# Synthetic drive (θ_z) and sense (θ_x) records of `gyro.anisoelastic` with a 0.4 % mismatch, Q_x = 150, a
# quadrature coupling κ_xz = 2e-4 (sense stiffness coupled to the drive angle) and a zero-rate output
# ν_xz = 0.5 s⁻¹ (damping coupled to the drive rate); white noise σ = 2e-8 rad on θ_x and 1e-6 rad on θ_z.
# Two records at Ω_y = 0 and 1 rad/s: with one rate level ν_xz·θ̇_z and (J_zz/J_xx)·Ω_y·θ̇_z force the
# sense axis identically (models.md §4), and only the second rate separates them. The truth is declared
# here; these are chosen magnitudes, not seed values.

# %%
aniso = build_model("gyro.anisoelastic", options={"drive": "ideal", "time_scale": T})
TRUTH = {"omega_xn": W_N * 1.004, "omega_zn": W_N, "Q_x": 150.0, "J_zz": 1.8e-13, "kappa_xz": 2e-4, "nu_xz": 0.5}
START = {"omega_xn": W_N * 0.99, "Q_x": 100.0, "J_zz": 2e-13, "kappa_xz": 0.0, "nu_xz": 0.0}
SIGMA = {"theta_x": 2e-8, "theta_z": 1e-6}
ID_PERIODS = 60 if QUICK else 120


def records(rates, seed0=100):
    out = []
    for k, rate in enumerate(rates):
        ds = make_synthetic(aniso, inputs={"rate_x": 0.0, "rate_y": rate}, duration=ID_PERIODS * PERIOD,
                            dt=PERIOD / SPP, true_params=TRUTH, noise={o: {"sigma": s} for o, s in SIGMA.items()},
                            seed=seed0 + k, integrator=RK4, name=f"omega_y={rate:g}")
        out.append(Experiment(ds.name, ds.t, ds.columns(aniso.input_names), ds.columns(tuple(SIGMA)),
                              tuple(SIGMA), dict(ds.meta["x0"]), "none"))
    return out


def fit(experiments, start):
    params = aniso.parameters
    for p in params:
        params = params.updated(p.name, vary=p.name in start, value=start.get(p.name, TRUTH.get(p.name, p.value)))
    return estimate(aniso, experiments, params, EstimationOptions(integrator=RK4, shooting_interval=10,
                                                                  noise_sigma=dict(SIGMA)))


two_rates = records([0.0, 1.0])
res2 = fit(two_rates, START)
print(f"two rate levels: {res2.status}, {res2.iterations} iterations, σ̂² = {res2.sigma2:.3f}")
rows = []
for e in res2.estimates:
    z = (e.value - TRUTH[e.name]) / e.stderr if e.stderr else float("nan")
    rows.append([e.name, TRUTH[e.name], e.value, e.stderr if e.stderr else float("nan"), z, e.unit])
print(markdown_table(["parameter", "truth", "estimate", "σ", "(estimate − truth)/σ", "unit"], rows))

fig, axes = plt.subplots(2, 1, figsize=(9, 4.8), sharex=True, layout="constrained")
for exp, fitres in zip(two_rates, res2.experiments):
    axes[0].plot(exp.t, exp.y[:, 0], lw=0.5, label=f"θ_x, {exp.name}")
    axes[0].plot(exp.t, fitres.free_run["theta_x"], lw=0.8, ls="--", color="k")
axes[1].plot(two_rates[0].t, two_rates[0].y[:, 1], lw=0.5, color="C2")
axes[0].set_ylabel("sense θ_x [rad]")
axes[1].set_ylabel("drive θ_z [rad]")
axes[1].set_xlabel("τ = t/T (T = 10 µs)")
axes[0].legend(fontsize="x-small")
for ax in axes:
    ax.grid(alpha=0.3)
fig.savefig(FIGURES / "gyro_identification.png", dpi=80)

# %% [markdown]
# ### One rate level only: the zero-rate output is confounded with the Coriolis gain
#
# The same fit of ω_xn, Q_x, J_zz and ν_xz from the Ω_y = 1 rad/s record alone. The identifiability report
# names the pair; the resonator parameters stay identified.

# %%
res1 = fit(records([1.0]), {k: v for k, v in START.items() if k != "kappa_xz"})
print("identifiability:", "; ".join(res1.identifiability.sentences()) or "no confounding reported")
for e in res1.estimates:
    print(f"  {e.name:9s} {e.value:.6g} ± {e.stderr if e.stderr is not None else float('nan'):.3g} "
          f"(truth {TRUTH[e.name]:.6g})")

# %% [markdown]
# ## 3. The consumer gyro: output-level fit on the MPU6050 records
#
# The packaged gyro reports a demodulated rate: ω_meas = (1 + s_f)·ω_true + b through a first-order
# bandwidth τ (models.md §5; `gyro.output` with `axes: z`). The reference rate is the Savitzky–Golay
# derivative of the shaft encoder (zero-phase, so a lag found is the gyro's). The encoder counts the other
# way round from the IMU's z axis, hence the reference is −dθ_enc/dt. Train on a window of the slow yaw
# trial, validate on one of the fast yaw trial (about 5× the rate); the config is built here because the
# windows start at each record's calibration end (`data_start_index`). The 50 ms derivative window (5
# samples) is a compromise: longer windows smooth away the stepper motor's rate ripple (≈ 12 Hz, visible in
# the gyro) from the reference and the fit then mistakes the missing ripple for a longer bandwidth τ;
# shorter ones amplify the 0.088° encoder quantisation. The remaining error is mostly that ripple.

# %%
mpu = ("mpu6050_yaw_slow", "mpu6050_yaw_fast")
mpu_status = {k: v for k, v in dataset_status().items() if k in mpu}
if not all(mpu_status.get(k) == "present" for k in mpu):
    print(f"MPU6050 recordings unavailable in {data_dir()} ({mpu_status}); skipping the output-level fit")
else:
    length = 15.0 if QUICK else 60.0  # s of each record
    starts = {}
    for name in mpu:
        ds = load_measured(name)
        i0 = int(ds.meta["constants"]["data_start_index"]["value"]) - 1  # 1-based in the file
        starts[name] = float(ds.t[i0]) + 2.0  # 2 s after the calibration phase ends
    config = {
        "name": "mpu6050_gyro_z",
        "model": {"name": "gyro.output", "options": {"axes": "z"}},
        "parameters": {"sf_z": {"vary": True}, "bias_z": {"vary": True}, "tau_z": {"vary": True}},
        "data": {
            "outputs": ["rate_meas_z"],
            "columns": {"rate_meas_z": {"column": "gyro_z"},
                        "rate_z": {"column": "theta_enc", "scale": -1.0,
                                   "derivative": {"method": "savgol", "window": 0.05, "order": 2}}},
            "train": [{"measured": mpu[0], "window": [starts[mpu[0]], starts[mpu[0]] + length]}],
            "validation": [{"measured": mpu[1], "window": [starts[mpu[1]], starts[mpu[1]] + length]}],
        },
        "estimation": {"integrator": {"method": "rk4", "substeps": 1}, "initial_states": {"default": "estimate"},
                       "max_iter": 20 if QUICK else 100},
        "report": {"plots": False},
    }
    mpu_fit = run_fit(parse_config(config, WORK / "mpu6050_gyro_z.yaml"), out=WORK / "runs" / "mpu6050")
    res = mpu_fit.result
    print(f"{res.status} after {res.iterations} iterations")
    rows = [[e.name, e.value, e.stderr if e.stderr is not None else float("nan"), e.unit] for e in res.estimates]
    print(markdown_table(["parameter", "value", "σ", "unit"], rows))
    for split in ("train", "validation"):
        for name, rec in mpu_fit.evaluation[split].items():
            m = rec["metrics"]["rate_meas_z"]
            print(f"{split:10s} {name}: RMS error {math.sqrt(m['mse']):.4f} rad/s, NRMSE {m['nrmse']:.3g}")
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), layout="constrained")
    for ax, split in zip(axes, ("train", "validation")):
        name, rec = next(iter(mpu_fit.evaluation[split].items()))
        ax.plot(rec["t"], rec["y"][:, 0], lw=0.6, color="0.3", label="gyro_z (measured)")
        ax.plot(rec["t"], rec["y_sim"][:, 0], lw=0.8, color="C1", label="model from encoder rate")
        ax.set_title(f"{name} ({split})", fontsize="small")
        ax.set_ylabel("rate [rad/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="x-small")
    axes[-1].set_xlabel("t [s]")
    fig.savefig(FIGURES / "gyro_mpu6050.png", dpi=80)
