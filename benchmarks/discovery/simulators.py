"""Independent simulators for the discovery benchmarks: NumPy right-hand sides integrated by SciPy ``solve_ivp``.

Nothing here uses ``trms_id`` model code: the equations are written again from the physics (models.md §1–§4 and
the seed papers), with structure details that differ from the fitted ``trms_id`` models, so a benchmark built on
them checks discovery on data nobody fitted with the same code:

* :class:`TwoRotorRig` — a TRMS-like 2-DOF beam (pitch and yaw) whose rotors follow a DC-motor chain
  (quasi-static armature current, speed-dependent load torque) and whose thrust has a linear inflow term,
  ``F = k·ω|ω| + k_lin·ω``; undeclared effects: yaw Coulomb–Stribeck friction, cubic cable stiffness, a
  transport delay on the yaw input, the main rotor's reaction torque on yaw.
* :class:`RateGyro` — a vibratory rate gyro's sense axis in the small-angle form (seed 002 eqs. 71–79) with a
  drive that is a sinusoid plus a small second harmonic; undeclared effects: quadrature stiffness, damping
  coupling (zero-rate output), an extra angular-acceleration term.
* :class:`Carriage` and :class:`TwoTanks` — the truths of the generic-effect suite.

Inputs are held constant between samples (zero-order hold, what a DAC does), a transport delay τ shifts the
held input by τ exactly (not by whole samples), and every integration uses ``solve_ivp`` (DOP853,
rtol 1e-9) restarted at every input edge so no step straddles a discontinuity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81  # m/s²

RTOL = 1e-9


# --- zero-order-hold integration ----------------------------------------------------------------------------

def held_segments(t: np.ndarray, U: np.ndarray, delays: Mapping[int, float] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints and the input held on each segment for ZOH inputs ``U`` (N, nu) on the grid ``t``.

    ``delays``: channel -> transport delay (s); that channel's held value switches at t_k + τ instead of t_k
    (before t_0 + τ it holds U[0], the rig at rest before the record).

    Returns ``(edges, values)``: segment j spans [edges[j], edges[j+1]) with inputs values[j].
    """
    t = np.asarray(t, dtype=float)
    U = np.asarray(U, dtype=float).reshape(t.size, -1)
    delays = {int(k): float(v) for k, v in (delays or {}).items() if v}
    edges = set(t.tolist())
    for tau in delays.values():
        edges.update((t + tau)[t + tau < t[-1]].tolist())
    edges = np.array(sorted(edges))
    mids = 0.5 * (edges[:-1] + edges[1:]) if edges.size > 1 else edges
    values = np.empty((mids.size, U.shape[1]))
    for c in range(U.shape[1]):
        tau = delays.get(c, 0.0)
        idx = np.clip(np.searchsorted(t, mids - tau, side="right") - 1, 0, t.size - 1)
        values[:, c] = U[idx, c]
    return edges, values


def integrate_held(rhs: Callable[[float, np.ndarray, np.ndarray], np.ndarray], x0: np.ndarray, t: np.ndarray,
                   U: np.ndarray, delays: Mapping[int, float] | None = None, *, atol: float | np.ndarray = 1e-12,
                   rtol: float = RTOL, max_step: float = np.inf, method: str = "DOP853") -> np.ndarray:
    """States (N, nx) at the sample times ``t`` of dx/dt = rhs(t, x, u) with ZOH (and delayed) inputs.

    ``method``: the ``solve_ivp`` method; a truth that can turn stiff (a weir spilling fast) needs one that
    switches to an implicit scheme (``"LSODA"``), or an explicit method crawls at its stability limit."""
    edges, values = held_segments(t, U, delays)
    X = np.empty((t.size, len(x0)))
    X[0] = x0
    x = np.array(x0, dtype=float)
    k = 1
    for j in range(edges.size - 1):
        a, b = edges[j], edges[j + 1]
        u = values[j]
        sol = solve_ivp(lambda tt, xx: rhs(tt, xx, u), (a, b), x, method=method, rtol=rtol, atol=atol,
                        max_step=max_step)
        if not sol.success:
            raise RuntimeError(f"independent simulator: solve_ivp failed at t = {a:.4g} s: {sol.message}")
        x = sol.y[:, -1]
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"independent simulator: non-finite state at t = {b:.4g} s")
        while k < t.size and abs(t[k] - b) <= 1e-12 * max(1.0, abs(b)):
            X[k] = x
            k += 1
    if k != t.size:
        raise RuntimeError("independent simulator: sample times were not all reached")
    return X


# --- input waveforms (not trms_id.data.inputs: the benchmark draws its own) ---------------------------------

def random_steps(t: np.ndarray, rng: np.random.Generator, low: float, high: float, dwell: tuple[float, float]
                 ) -> np.ndarray:
    """Piecewise-constant levels drawn uniformly in [low, high], each held for a dwell time drawn in ``dwell`` (s)."""
    u = np.empty(t.size)
    t_next, level = t[0], 0.0
    for k, tk in enumerate(t):
        if tk >= t_next - 1e-12:
            level = rng.uniform(low, high)
            t_next = tk + rng.uniform(*dwell)
        u[k] = level
    return u


def sine(t: np.ndarray, amplitude: float, frequency: float, offset: float = 0.0, phase: float = 0.0) -> np.ndarray:
    return offset + amplitude * np.sin(2 * np.pi * frequency * t + phase)


def square(t: np.ndarray, amplitude: float, frequency: float, offset: float = 0.0, phase: float = 0.0) -> np.ndarray:
    # sign of a sine, evaluated with a tiny shift so an edge on a sample belongs to the new level
    return offset + amplitude * np.where(np.sin(2 * np.pi * frequency * t + phase + 1e-9) >= 0.0, 1.0, -1.0)


def log_uniform(rng: np.random.Generator, centre: float, factor: float) -> float:
    """A value drawn log-uniformly in [centre/factor, centre·factor]."""
    return float(centre * math.exp(rng.uniform(-math.log(factor), math.log(factor))))


# --- measurement noise ----------------------------------------------------------------------------------------

def add_noise(y: np.ndarray, sigma: float, kind: str, rng: np.random.Generator) -> np.ndarray:
    """Measurement ``y`` (N,) plus noise of one of the benchmark's kinds (σ sets the scale of all of them).

    ``white``: N(0, σ²). ``coloured``: 0.5·σ white plus an AR(1) process with φ = 0.995 per sample and
    stationary standard deviation σ (slow: a correlation time of 200 samples). ``drift``: σ white plus a random
    walk started at zero and scaled to an RMS of σ over the record (a slowly wandering sensor offset,
    independent from record to record).
    """
    n = y.size
    white = rng.standard_normal(n)
    if kind == "white":
        return y + sigma * white
    if kind == "coloured":
        phi = 0.995
        e = rng.standard_normal(n) * sigma * math.sqrt(1 - phi * phi)
        c = np.empty(n)
        c[0] = rng.standard_normal() * sigma
        for k in range(1, n):
            c[k] = phi * c[k - 1] + e[k]
        return y + 0.5 * sigma * white + c
    if kind == "drift":
        w = np.cumsum(rng.standard_normal(n))
        w -= w[0]
        rms = float(np.sqrt(np.mean(w * w)))
        return y + sigma * white + (sigma * w / rms if rms > 0 else 0.0)
    raise ValueError(f"unknown noise kind {kind!r} (white, coloured, drift)")


# --- a TRMS-like two-rotor beam ------------------------------------------------------------------------------

# Rahideh & Shaheed (2007) Table 2 geometry and masses (models.md §1), written out again here.
_GEOMETRY = dict(l_t=0.282, l_m=0.246, l_b=0.290, l_cb=0.276, r_ms=0.155, r_ts=0.100, m_tr=0.221, m_mr=0.236,
                 m_cb=0.068, m_t=0.015, m_m=0.014, m_b=0.022, m_ts=0.119, m_ms=0.219)


def _lumped(g: Mapping[str, float]) -> dict[str, float]:
    """First moments and inertias of the beam (models.md §1, Chalupa eqs. 4–13)."""
    A = (g["m_t"] / 2 + g["m_tr"] + g["m_ts"]) * g["l_t"]
    B = (g["m_m"] / 2 + g["m_mr"] + g["m_ms"]) * g["l_m"]
    C = g["m_b"] / 2 * g["l_b"] + g["m_cb"] * g["l_cb"]
    D = g["m_b"] / 3 * g["l_b"] ** 2 + g["m_cb"] * g["l_cb"] ** 2
    E = (g["m_m"] / 3 + g["m_mr"] + g["m_ms"]) * g["l_m"] ** 2 + (g["m_t"] / 3 + g["m_tr"] + g["m_ts"]) * g["l_t"] ** 2
    F = g["m_ms"] * g["r_ms"] ** 2 + g["m_ts"] / 2 * g["r_ts"] ** 2
    Jv = E + g["m_ms"] * g["r_ms"] ** 2 / 2 + g["m_ts"] * g["r_ts"] ** 2 + D
    return dict(A=A, B=B, C=C, D=D, E=E, F=F, J_v=Jv, H=E - D)


@dataclass(frozen=True)
class Rotor:
    """A DC motor with propeller: J·dω/dt = k_a·(V − k_a·ω)/R − k_L·ω|ω| − B·ω (quasi-static current).

    The terminal voltage of the power interface compresses large commands, V = U − c₃·U³ (Rahideh's measured
    interface nonlinearity, models.md §2a; ``c3`` = 0 is an ideal amplifier). Thrust ``F = k_p·ω|ω| + k_lin·ω`` for ω ≥ 0 and ``k_n·ω|ω| + k_lin·ω`` for ω < 0 (N); the linear term is
    the inflow correction of a propeller at low advance ratio, absent from the fitted models.
    """

    J: float  # kg·m², rotor + motor inertia
    B: float  # N·m·s/rad
    k_L: float  # N·m·s²/rad², aerodynamic load
    k_a: float = 0.0202  # N·m/A
    R: float = 8.0  # Ω
    k_p: float = 1.6e-5  # N·s²
    k_n: float = 1.0e-5  # N·s²
    k_lin: float = 0.0  # N·s
    c3: float = 0.0  # 1/V²

    def accel(self, u: float, w: float) -> float:
        v = u - self.c3 * u ** 3
        return (self.k_a * (v - self.k_a * w) / self.R - self.k_L * w * abs(w) - self.B * w) / self.J

    def thrust(self, w: float) -> float:
        k = self.k_p if w >= 0 else self.k_n
        return k * w * abs(w) + self.k_lin * w


@dataclass(frozen=True)
class TwoRotorRig:
    """TRMS-like 2-DOF beam. States [α_v, Ω_v, α_h, Ω_h, ω_m, ω_t]; inputs [u_v, u_h] (V); outputs α_v, α_h (rad).

    Pitch: J_v·Ω̇_v = l_m·F_m + g·((A−B)·cos α_v − C·sin α_v) − b_v·Ω_v − ½·H·Ω_h²·sin 2α_v.
    Yaw:   J_h(α_v)·Ω̇_h = l_t·F_t·cos α_v − b_h·Ω_h − k_c·α_h + M_extra, J_h = D·sin²α_v + E·cos²α_v + F.

    Undeclared effects (zero by default): ``fc_h`` yaw Coulomb friction with a Stribeck peak
    ``[fc_h + (fs_ratio − 1)·fc_h·exp(−(Ω/Ω_s)²)]·tanh(Ω/eps_h)``; ``k3`` cubic cable ``−k3·α_h³``; ``tau_t``
    transport delay of the yaw input (s); ``k_react`` main-rotor reaction on yaw
    ``cos α_v·(k_react·ω̇_m + drag_ratio·k_react·ω_m|ω_m|/ω_ref)`` (spin-up momentum plus drag).
    """

    main: Rotor
    tail: Rotor
    b_v: float = 0.01
    b_h: float = 0.01
    k_c: float = 2e-3
    fc_h: float = 0.0
    fs_ratio: float = 1.0
    omega_s: float = 0.05
    eps_h: float = 0.01
    k3: float = 0.0
    tau_t: float = 0.0
    k_react: float = 0.0
    drag_ratio: float = 0.0
    omega_ref: float = 100.0
    geometry: Mapping[str, float] = field(default_factory=lambda: dict(_GEOMETRY))

    def lumped(self) -> dict[str, float]:
        return _lumped(self.geometry)

    def rest_angle(self) -> float:
        L = self.lumped()
        return math.atan2(L["A"] - L["B"], L["C"])

    def rhs_function(self) -> Callable[[float, np.ndarray, np.ndarray], np.ndarray]:
        L = self.lumped()
        g = self.geometry
        A, B, C, D, E, F, Jv, H = (L[k] for k in ("A", "B", "C", "D", "E", "F", "J_v", "H"))
        lm, lt = g["l_m"], g["l_t"]
        main, tail = self.main, self.tail
        b_v, b_h, k_c, fc, fs, ws, eps, k3 = (self.b_v, self.b_h, self.k_c, self.fc_h, self.fs_ratio, self.omega_s,
                                              self.eps_h, self.k3)
        kr, kd = self.k_react, self.drag_ratio * self.k_react / self.omega_ref

        def rhs(_t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            av, wv, ah, wh, wm, wt = x
            dwm = main.accel(u[0], wm)
            dwt = tail.accel(u[1], wt)
            ca, sa = math.cos(av), math.sin(av)
            pitch = (lm * main.thrust(wm) + G * ((A - B) * ca - C * sa) - b_v * wv - H * wh * wh * sa * ca)
            yaw = lt * tail.thrust(wt) * ca - b_h * wh - k_c * ah
            if fc:
                yaw -= (fc + (fs - 1.0) * fc * math.exp(-(wh / ws) ** 2)) * math.tanh(wh / eps)
            if k3:
                yaw -= k3 * ah ** 3
            if kr:
                yaw += ca * (kr * dwm + kd * wm * abs(wm))
            Jh = D * sa * sa + E * ca * ca + F
            return np.array([wv, pitch / Jv, wh, yaw / Jh, dwm, dwt])

        return rhs

    def simulate(self, t: np.ndarray, U: np.ndarray, x0: Sequence[float] | None = None) -> np.ndarray:
        """(N, 2) outputs α_v, α_h on ``t`` for inputs ``U`` (N, 2), from rest at the beam's rest angle."""
        x0 = np.array(x0 if x0 is not None else [self.rest_angle(), 0, 0, 0, 0, 0], dtype=float)
        X = integrate_held(self.rhs_function(), x0, t, U, {1: self.tau_t} if self.tau_t else None,
                           atol=np.array([1e-10, 1e-9, 1e-10, 1e-9, 1e-7, 1e-7]))
        return X[:, [0, 2]]


# --- a vibratory rate gyro ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RateGyro:
    """Sense axis θ_x of a vibratory rate gyro, small-angle form, in model time τ = ω_0·t (ω_0 = 2π·10 kHz).

    θ̈_x + (ω_x/Q_x)·θ̇_x + ω_x²·θ_x = −r·θ̇_z·Ω_y − Ω̇_y·θ_z − κ·ω_x²·θ_z − ν·θ̇_z + γ·Ω̇_y·θ_z

    with r = J_zz/J_xx and the drive θ_z = Z_0·(cos ω_z t + h₂·cos 2ω_z t) (an ideal drive loop plus a small
    second harmonic, ``h2``). ``kappa`` (quadrature stiffness), ``nu`` (damping coupling, a zero-rate output) and
    ``gamma`` (an extra angular-acceleration term) are the undeclared effects (zero by default). The platform rate
    Ω_y and Ω̇_y are callables of model time. Time and frequencies are in units of ω_0.
    """

    omega_x: float = 1.0  # sense natural frequency / ω_0
    omega_z: float = 1.0  # drive frequency / ω_0
    Q_x: float = 50.0
    ratio: float = 2.0  # J_zz / J_xx
    Z0: float = 1e-3  # rad
    h2: float = 0.0
    kappa: float = 0.0
    nu: float = 0.0  # 1/s (physical)
    gamma: float = 0.0
    omega_0: float = 2 * math.pi * 1e4  # rad/s

    def simulate(self, tau: np.ndarray, rate: Callable[[float], float], rate_dot: Callable[[float], float]
                 ) -> np.ndarray:
        """θ_x (rad) on the model-time grid ``tau`` from rest.

        ``rate``/``rate_dot`` give Ω_y (rad/s) and Ω̇_y (rad/s², physical time) at a model time: the platform
        moves smoothly, so the truth sees them continuously, while the fitted model gets their samples held over
        each sample interval (a realistic difference of the two descriptions).
        """
        w0 = self.omega_0
        wx, wz, Q, r, Z0, h2 = self.omega_x, self.omega_z, self.Q_x, self.ratio, self.Z0, self.h2
        kap, nu, gam = self.kappa, self.nu, self.gamma

        def rhs(t: float, x: np.ndarray) -> np.ndarray:
            th, dth = x
            c1, s1 = math.cos(wz * t), math.sin(wz * t)
            c2, s2 = math.cos(2 * wz * t), math.sin(2 * wz * t)
            thz = Z0 * (c1 + h2 * c2)
            dthz = -Z0 * wz * (s1 + 2 * h2 * s2) * w0  # rad/s (physical)
            om, dom = rate(t), rate_dot(t)  # rad/s, rad/s²
            acc = (-(wx / Q) * dth - wx * wx * th  # d²θ_x/dτ²
                   + (-r * dthz * om - dom * thz - nu * dthz + gam * dom * thz) / (w0 * w0)
                   - kap * wx * wx * thz)
            return np.array([dth, acc])

        sol = solve_ivp(rhs, (float(tau[0]), float(tau[-1])), np.zeros(2), method="DOP853", t_eval=tau,
                        rtol=1e-8, atol=1e-13, max_step=0.5)
        if not sol.success or sol.y.shape[1] != tau.size:
            raise RuntimeError(f"independent gyro simulator: solve_ivp failed: {sol.message}")
        return sol.y[0]


# --- generic-effect suite truths -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Carriage:
    """A carriage on a spring: m·v̇ = g_u·u_d − c·v − k·x − k3·x³ − F_c(v) + bias. States [x, v]; output x + offset.

    Effects (zero by default): ``fc`` Coulomb friction ``fc·tanh(v/eps)``; ``k3`` hardening stiffness;
    ``tau`` input delay (s); ``u_max`` input saturation (a hard clip at ±u_max); ``dead`` input dead-zone of half-width ``dead`` (V); ``offset`` and ``drift`` (m, m/s) on the output.
    """

    m: float = 2.0  # kg
    c: float = 4.0  # N·s/m
    k: float = 40.0  # N/m
    g_u: float = 2.0  # N/V
    fc: float = 0.0
    eps: float = 1e-3
    k3: float = 0.0
    tau: float = 0.0
    u_max: float = 0.0
    dead: float = 0.0
    offset: float = 0.0
    drift: float = 0.0

    def _u_eff(self, u: float) -> float:
        if self.dead:
            u = math.copysign(max(abs(u) - self.dead, 0.0), u)
        if self.u_max:
            u = max(-self.u_max, min(self.u_max, u))
        return u

    def simulate(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        m, c, k, gu, fc, eps, k3 = self.m, self.c, self.k, self.g_u, self.fc, self.eps, self.k3

        def rhs(_t: float, x: np.ndarray, uu: np.ndarray) -> np.ndarray:
            pos, vel = x
            f = gu * self._u_eff(uu[0]) - c * vel - k * pos - k3 * pos ** 3
            if fc:
                f -= fc * math.tanh(vel / eps)
            return np.array([vel, f / m])

        X = integrate_held(rhs, np.zeros(2), t, np.asarray(u).reshape(-1, 1), {0: self.tau} if self.tau else None,
                           atol=np.array([1e-12, 1e-11]))
        return X[:, 0] + self.offset + self.drift * (t - t[0])


@dataclass(frozen=True)
class TwoTanks:
    """Two tanks in cascade with Torricelli outflow: A·ḣ₁ = g_p·u_d − a₁·√(2g·h₁), A·ḣ₂ = a₁·√(2g·h₁) − a₂·√(2g·h₂).

    Pump flow g_p·u (m³/s per V); levels h (m) ≥ 0 (the square root is of max(h, 0)); output h₂ (+ offset).
    Effects (zero by default): ``tau`` pump delay (s); ``h_max`` overflow of tank ``over_tank`` (1 or 2) above
    ``h_max`` (a weir that spills ``c_over·(h − h_max)`` m³/s out of the system per m above it); ``u_max`` pump
    saturation (V); ``offset`` (m) on the level sensor.
    """

    area: float = 0.015  # m²
    a1: float = 5e-5  # m² outlet
    a2: float = 5e-5
    g_p: float = 3e-5  # m³/(s·V)
    tau: float = 0.0
    h_max: float = 0.0
    c_over: float = 0.0
    u_max: float = 0.0
    offset: float = 0.0
    over_tank: int = 1
    h0: tuple[float, float] = (0.1, 0.1)

    def simulate(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The measured lower level (m, plus the sensor offset) on ``t`` for pump commands ``u`` (V)."""
        return self.levels(t, u)[:, 1] + self.offset

    def levels(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(N, 2) true levels h₁, h₂ (m)."""
        A, a1, a2, gp, hmax, cov, umax = self.area, self.a1, self.a2, self.g_p, self.h_max, self.c_over, self.u_max
        k_over = self.over_tank - 1

        def rhs(_t: float, x: np.ndarray, uu: np.ndarray) -> np.ndarray:
            h1, h2 = max(x[0], 0.0), max(x[1], 0.0)
            q_in = gp * (min(uu[0], umax) if umax else uu[0])
            q1 = a1 * math.sqrt(2 * G * h1)
            q2 = a2 * math.sqrt(2 * G * h2)
            spill = cov * max((h1, h2)[k_over] - hmax, 0.0) if hmax else 0.0
            d = np.array([(q_in - q1) / A, (q1 - q2) / A])
            d[k_over] -= spill / A
            return d

        return integrate_held(rhs, np.array(self.h0, dtype=float), t, np.asarray(u).reshape(-1, 1),
                              {0: self.tau} if self.tau else None, atol=np.array([1e-10, 1e-10]),
                              # the spill term has time constant A/c_over: stiff when the sizing tries a large weir
                              method="LSODA")


def with_values(obj, **values):
    """A copy of a simulator dataclass with some fields replaced."""
    return replace(obj, **values)
