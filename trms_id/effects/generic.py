"""Generic role-based effects (discovery.md §5): one factory per kind of missing physics, for any model.

Each factory returns an :class:`~trms_id.effects.base.Effect` bound to a role — a velocity, a
position, a storage state, an input or an output — named ``<key>@<signal>``. Grids and bounds are
sized from :class:`~trms_id.effects.scales.SignalScales` (relative to the signal's typical magnitude),
so that the same library works in rad, m or m³. Strength parameters are zero in the nominal model and
enter linearly; nonlinear shapes are gridded.

A factory called with ``site=`` (and any other field overrides) makes the site-bound instance of the
same effect that a system with declared sites uses: the TRMS effects T1, T2, D1, D2 are built this way
(:mod:`trms_id.effects.trms`).

Parameter units: a role-bound term enters dx/dt directly, so a Coulomb level on a velocity in m/s is
in m/s² — force per unit mass ("per-inertia"); the parameter description says so.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from .base import Effect
from .scales import SignalScales

_NO_SCALES = SignalScales()

# Separating experiments (discovery.md §2 partners).
FAST_STEPS = "square-wave / step inputs with fast edges (a delay shifts the whole response, a lag rounds the edge)"
AMPLITUDES = "the same waveform at two amplitudes (Coulomb: amplitude-dependent damping; quadratic drag: grows with speed)"
LOW_SPEED = "slow motion through zero speed (the breakaway excess acts only below the Stribeck speed)"
LOADS = ("the same input waveform around two input offsets (an input dead-zone depends on the input level, "
         "friction on the sign of the velocity)")
LONG_RECORD = "a longer record, or one that returns to its starting point (a drift grows with time, an offset does not)"
LEVELS = "a record that holds the input high while the level is low (input saturation limits it, an overflow does not)"


_FIELDS = ("name", "title", "description", "equation", "term", "placement", "binds", "key")


def _make(*args: Any, acts_on: str = "equation", grid: dict | None = None, sign: str = "any",
          partners: dict | None = None, decoy: bool = False, overrides: dict | None = None,
          refine: dict | None = None) -> Effect:
    """The generic Effect from its fields, then ``overrides`` (``site=`` makes the site-bound instance)."""
    base = dict(zip(_FIELDS, args))
    eff = Effect(base["name"], base["title"], base["description"], base["equation"], None, base["term"],
                 dict(grid or {}), sign, dict(partners or {}), decoy, base["placement"], base["binds"], base["key"],
                 acts_on, dict(refine or {}))
    over = dict(overrides or {})
    if over.get("site") is not None:
        # The site-bound instance: the system's site carries the units (a torque, not an acceleration), so
        # the bounds sized for the role's equation do not apply; the role stays in ``binds``.
        term = {k: v for k, v in base["term"].items() if k not in ("upper", "bound", "scale")}
        over = {"placement": {}, "term": term, **over}
    return replace(eff, **over) if over else eff


def _rel(values, scale: float) -> tuple[float, ...]:
    return tuple(float(f"{v * scale:.3g}") for v in values)


# --- velocities ---------------------------------------------------------------------------------

def coulomb_friction(velocity: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Coulomb friction −F_c·tanh(v/ε) in the acceleration equation of ``velocity`` (T1 on the TRMS)."""
    v, a = scales.size(velocity), scales.speed(velocity)
    return _make(f"coulomb@{velocity}", f"Coulomb friction on {velocity}",
                 "step of the residual force at zero velocity; confusable with viscous friction "
                 "(amplitude-dependent equivalent damping)", f"d{velocity}/dt += −F_c·tanh({velocity}/ε)",
                 {"kind": "friction.coulomb", "viscous": False, "fc": 0.0, "upper": float(f"{100 * a:.3g}")},
                 {"role": "velocity", "state": velocity}, ("velocity", velocity), "coulomb",
                 grid={"width": _rel((0.003, 0.01, 0.03), v)}, sign="F_c ≥ 0 (dissipative)",
                 partners={f"stribeck@{velocity}": LOW_SPEED, f"D.drag@{velocity}": AMPLITUDES}, overrides=overrides)


def stribeck_friction(velocity: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Coulomb friction with a breakaway excess [F_c + F_s·exp(−(v/v_s)²)]·tanh(v/ε); v_s gridded."""
    v, a = scales.size(velocity), scales.speed(velocity)
    return _make(f"stribeck@{velocity}", f"Stribeck (breakaway) friction on {velocity}",
                 "Coulomb step plus extra force at low speed", f"d{velocity}/dt += −[F_c + F_s·exp(−({velocity}/v_s)²)]"
                 f"·tanh({velocity}/ε)",
                 {"kind": "friction.breakaway", "width": float(f"{0.01 * v:.3g}"), "upper": float(f"{100 * a:.3g}"),
                  "scale": float(f"{0.1 * a:.3g}")},
                 {"role": "velocity", "state": velocity}, ("velocity", velocity), "stribeck",
                 grid={"speed": _rel((0.1, 0.3), v)}, sign="F_c, F_s ≥ 0", partners={f"coulomb@{velocity}": LOW_SPEED},
                 overrides=overrides)


def quadratic_drag(velocity: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Decoy: quadratic drag −c·v·|v| (D2 on the TRMS)."""
    v, a = scales.size(velocity), scales.speed(velocity)
    return _make(f"D.drag@{velocity}", f"decoy: quadratic drag on {velocity}", "even-power damping",
                 f"d{velocity}/dt += −c_q·{velocity}·|{velocity}|",
                 {"kind": "forcing.drag", "bound": float(f"{100 * a / v ** 2:.3g}"),
                  "scale": float(f"{0.1 * a / v ** 2:.3g}")},
                 {"role": "velocity", "state": velocity}, ("velocity", velocity), "drag", sign="c_q ≥ 0", decoy=True,
                 partners={f"coulomb@{velocity}": AMPLITUDES}, overrides=overrides)


def bias_force(state: str, role: str = "velocity", scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Decoy: a constant term in the equation of ``state`` (D1 on the TRMS; a constant inflow on a storage)."""
    a = scales.speed(state)
    return _make(f"D.bias@{state}", f"decoy: constant bias in d{state}/dt", "constant offset force or inflow",
                 f"d{state}/dt += c₀", {"kind": "forcing.bias", "bound": float(f"{100 * a:.3g}"),
                                        "scale": float(f"{0.1 * a:.3g}")},
                 {"role": role, "state": state}, (role, state), "bias", decoy=True, overrides=overrides)


# --- positions ----------------------------------------------------------------------------------

def cubic_stiffness(position: str, velocity: str | None = None, scales: SignalScales = _NO_SCALES,
                    **overrides) -> Effect:
    """Hardening (or softening) cubic stiffness −k₃·q³ in the equation of q's velocity (T2 on the TRMS)."""
    q, a = scales.top(position), scales.speed(velocity)
    k = a / q ** 3
    return _make(f"cubic@{position}", f"cubic stiffness on {position}",
                 "odd in position, independent of velocity; confusable with a mis-estimated linear stiffness and "
                 "with end stops", f"d{velocity or 'v'}/dt += −k₃·{position}³",
                 {"kind": "stiffness.cubic", "bound": float(f"{1e3 * k:.3g}"), "scale": float(f"{0.1 * k:.3g}")},
                 {"role": "position", "state": position}, ("position", position), "cubic_stiffness",
                 sign="any (hardening k₃ > 0)", overrides=overrides)


# --- storages -----------------------------------------------------------------------------------

def overflow(storage: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Outflow above a level −k·δ·sp((h − H)/δ) in the balance of a storage state; H gridded."""
    h, r = scales.top(storage), scales.speed(storage)
    k = r / max(scales.size(storage), 1e-300)
    return _make(f"overflow@{storage}", f"overflow / saturation of {storage} above a level",
                 "outflow that appears only while the level is high", f"d{storage}/dt += −k·δ·sp(({storage} − H)/δ)",
                 {"kind": "storage.overflow", "width": float(f"{0.02 * h:.3g}"), "upper": float(f"{1e3 * k:.3g}"),
                  "scale": float(f"{0.1 * k:.3g}")},
                 {"role": "storage", "state": storage}, ("storage", storage), "overflow",
                 # the level is unknown and a nominal fit without the overflow overshoots it: a wide grid
                 # to score, then the refit fits the level itself (a crest between grid points otherwise
                 # leaves a residual that a second, wrong addition absorbs)
                 grid={"level": _rel((0.3, 0.45, 0.6, 0.75, 0.9), h)}, sign="k ≥ 0 (outflow)", overrides=overrides,
                 refine={"fit_level": True, "level_lower": 0.0, "level_upper": float(f"{1.5 * h:.3g}")})


# --- inputs ---------------------------------------------------------------------------------------

def _time_grid(scales: SignalScales, fallback=(0.02, 0.06, 0.2, 0.6)) -> tuple[float, ...]:
    # One to thirty samples in steps of about 3: the score only has to pick the basin (the refit fits the
    # time itself, ``refine``), and an actuator delay or lag can be many samples long at a high sample rate.
    return _rel((1, 3, 10, 30), scales.dt) if scales.dt else tuple(fallback)


#: RK4 is stable on the poles (−3 ± i√3)/τ of the order-2 Padé delay for τ ≥ 1.22 integrator steps (|R(λh)| ≤ 1
#: of R(z) = 1 + z + z²/2 + z³/6 + z⁴/24): a shorter Padé delay makes every simulation diverge.
PADE2_RK4_STEPS = 1.25


def _delay_grid(scales: SignalScales) -> tuple[float, ...]:
    """:func:`_time_grid` with no point shorter than :data:`PADE2_RK4_STEPS` integrator steps.

    At one sample and one RK4 step per sample (the default integrator) the Padé delay's simulation diverged: the
    score at that grid point was not finite, and the refit, which starts there, ended `Invalid_Number_Detected`
    on every record (a user DC motor at 250 Hz, stop 24)."""
    grid = _time_grid(scales)
    if not scales.step:
        return grid
    shortest = PADE2_RK4_STEPS * float(scales.step)
    if grid[0] >= shortest:
        return grid
    first = float(f"{shortest:.3g}")
    if first < shortest * (1.0 - 1e-9):  # rounded up, never below (a sample time's float noise is not "below")
        first = float(f"{shortest * 1.001:.3g}")
    return (first,) + tuple(g for g in grid if g > first)


def _refit_itself(option: str, grid: tuple[float, ...]) -> dict:
    """Refit options of a delay or a lag: the delay τ_d (the lag T) itself wherever it lies, interpolated only
    below the first point of its ``grid`` (one sample, or the delay's shortest stable Padé time).

    Scored at a grid point τ, the effect is a blend of u(t) and u delayed (lagged) by τ — a delay or lag only
    at τ itself. Refitted in that form, a 50 ms delay between grid points lost to a lag and a 25 s lag read
    25.9 s with an interval that excluded 25 s (user-model probes, stop 23). The Padé delay and the lag are
    exact above one sample; below it they stay interpolated, because a Padé delay or lag much shorter than an
    integrator step is too stiff for explicit RK4 (pole ≈ 3.5/τ_d) and a sub-sample delay is barely resolved.
    """
    return {"extend": True, option: grid[0]}


def input_delay(inp: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Input transport delay (Padé), scored interpolated (τ_d ∈ [0, τ], τ gridded in sample times) and refitted
    as the Padé delay τ_d itself (:func:`_refit_itself`)."""
    grid = _delay_grid(scales)
    return _make(f"delay@{inp}", f"input transport delay of {inp}",
                 "residual–input cross-correlation peaking at the delay; to first order a lag",
                 f"{inp} → {inp}(t − τ_d)", {"kind": "input.delay"}, {"role": "input", "input": inp}, ("input", inp),
                 "delay", acts_on="input", grid={"delay": grid},
                 sign="τ_d ≥ 0 s (scored on [0, τ])",
                 partners={f"lag@{inp}": FAST_STEPS}, overrides=overrides,
                 refine=_refit_itself("delay", grid))


def input_lag(inp: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """First-order input lag, scored interpolated (T ∈ [0, T₀], T₀ gridded in sample times) and refitted as the
    lag T itself (:func:`_refit_itself`)."""
    grid = _time_grid(scales)
    return _make(f"lag@{inp}", f"first-order lag of input {inp}", "an actuator slower than modelled",
                 f"{inp} → ℓ, dℓ/dt = ({inp} − ℓ)/T", {"kind": "input.lag"}, {"role": "input", "input": inp},
                 ("input", inp), "lag", acts_on="input", grid={"time_constant": grid},
                 sign="T ≥ 0 s (scored on [0, T₀])", partners={f"delay@{inp}": FAST_STEPS}, overrides=overrides,
                 refine=_refit_itself("time_constant", grid))


def input_deadzone(inp: str, scales: SignalScales = _NO_SCALES, partners: dict | None = None, **overrides) -> Effect:
    """Smooth symmetric dead-zone of half-width δ ∈ [0, ½·peak] on an input."""
    u = scales.top(inp)
    return _make(f"deadzone@{inp}", f"dead-zone of input {inp}", "no response to small inputs",
                 f"{inp} → dz_δ({inp})", {"kind": "input.deadzone", "width": float(f"{0.01 * u:.3g}"),
                                         "bound": float(f"{0.5 * u:.3g}")},
                 {"role": "input", "input": inp}, ("input", inp), "deadzone", acts_on="input", sign="δ ≥ 0",
                 partners=partners, overrides=overrides)


def input_saturation(inp: str, scales: SignalScales = _NO_SCALES, partners: dict | None = None,
                     **overrides) -> Effect:
    """Smooth symmetric saturation at ±L (L gridded as fractions of the input's peak)."""
    u = scales.top(inp)
    return _make(f"saturation@{inp}", f"saturation of input {inp}", "the response stops growing with large inputs",
                 f"{inp} → sat_L({inp})", {"kind": "input.saturation", "width": float(f"{0.01 * u:.3g}")},
                 {"role": "input", "input": inp}, ("input", inp), "saturation", acts_on="input",
                 grid={"level": _rel((0.5, 0.7, 0.9), u)}, sign="L > 0; scored as a share κ ∈ [0, 1] at the grid level",
                 partners=partners, overrides=overrides,
                 # the refit fits a hard clip at a free level L (started at the grid level) instead of a share
                 # κ of saturation at a fixed level: a real limiter saturates fully (κ = 1 would sit on its bound)
                 refine={"exact": True})


def input_coupling(inp: str, state: str, role: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    """Coupling k·u from an input into an equation it does not enter yet."""
    k = scales.speed(state) / scales.size(inp)
    return _make(f"coupling@{inp}>{state}", f"coupling from {inp} into d{state}/dt",
                 "residual correlated with the input at lag 0", f"d{state}/dt += k·{inp}",
                 {"kind": "forcing.input", "bound": float(f"{100 * k:.3g}"), "scale": float(f"{0.1 * k:.3g}")},
                 {"role": role, "state": state, "input": inp}, (role, state), f"coupling:{inp}", overrides=overrides)


# --- outputs --------------------------------------------------------------------------------------

def output_offset(out: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    y = scales.top(out)
    return _make(f"offset@{out}", f"sensor offset of {out}", "constant shift of the measurement",
                 f"{out} → {out} + b", {"kind": "output.offset", "bound": float(f"{y:.3g}")},
                 {"role": "output", "output": out}, ("output", out), "offset", acts_on="output",
                 partners={f"drift@{out}": LONG_RECORD}, overrides=overrides)


def output_scale(out: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    return _make(f"scale@{out}", f"sensor gain error of {out}", "residual proportional to the output",
                 f"{out} → (1 + g)·{out}", {"kind": "output.scale", "bound": 0.5},
                 {"role": "output", "output": out}, ("output", out), "scale", acts_on="output", sign="|g| ≤ 0.5",
                 overrides=overrides)


def output_drift(out: str, scales: SignalScales = _NO_SCALES, **overrides) -> Effect:
    y = scales.top(out)
    return _make(f"drift@{out}", f"sensor drift of {out}", "residual growing linearly with time",
                 f"{out} → {out} + r·t", {"kind": "output.drift", "bound": float(f"{y:.3g}")},
                 {"role": "output", "output": out}, ("output", out), "drift", acts_on="output",
                 partners={f"offset@{out}": LONG_RECORD}, overrides=overrides)
