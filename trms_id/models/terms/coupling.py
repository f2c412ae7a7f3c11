"""Switchable TRMS cross-couplings and inertial terms: rotor momentum, gyroscopic, centrifugal, yaw Coriolis.

Families and kinds
------------------
``coupling`` — rotor → beam cross-coupling at a coupling site (models.md §3a/§3b). Site signals:
``speed`` (rotor speed ω), ``acceleration`` (dω/dt), optional ``projection`` (a signal c(α_v) that
projects the rotor axis on the beam axis, e.g. cos α_v for main → yaw; absent means c = 1) with
``pitch_angle``/``pitch_rate`` to differentiate it, and ``moment`` (the rotor's propulsive moment, for
``filter``). Each kind's gain has its own name, because each has its own unit: the momentum gain ``k`` is
renamed per site (``k_t`` tail → pitch, ``k_m`` main → yaw; N·m·s²/rad, an angular momentum per rotor
speed), the linear gain is ``<k>_lin`` (``k_t_lin``, ``k_m_lin``; N·m·s/rad), the filter gain ``K_c``
(dimensionless, on the moment) or ``K_c_speed`` (N·m·s/rad, on the rotor speed). Rahideh writes k_t,
k_m for both the momentum (eqs. 8, 12) and the linear form (eqs. 39, 41) with the Table 2 values.

* ``momentum`` — rotor reaction torque τ = k·d(c·ω)/dt = k·(c·dω/dt + ω·(∂c/∂α_v)·Ω_v). This is the
  seed's angular-momentum form Ω = S + k·c·ω/J (Rahideh eqs. 8, 12; Chalupa eqs. 15, 17) written for
  the beam rate: exact for pitch (J_v constant); for yaw it is the consistent d(J_h·Ω_h)/dt form, which
  differs from the printed S_h form only by a k·c·ω·J_h′·Ω_v/J_h term of the size of the Coriolis term.
* ``linear``   — τ = k·c·ω (Rahideh eqs. 39, 41 in the Lagrangian model; Chalupa §4.3 tail → pitch).
* ``filter``   — Chalupa's main → yaw model (§4.3, Fig. 3) in the Feedback-manual form
  τ = K_c·(T_0·s + 1)/(T_p·s + 1)·in, with in = the site's ``moment`` (source ``moment``, Chalupa's
  M_v2 = l_m·F_v) or c·ω (source ``speed``, rotor momentum); one filter state per site.

``gyroscopic.on`` — pitch torque k_g·F_v·Ω_h·cos α_v (Rahideh eq. 6, k_g Table 2). Site signals
``thrust_main``, ``yaw_rate``, ``angle``.

``centrifugal.on`` — pitch torque −½·H·Ω_h²·sin 2α_v with the dimensionally correct H (geometry
signal, models.md §3a). Site signals ``angle``, ``yaw_rate``, ``centrifugal_coefficient``.

``coriolis.on`` — yaw torque −(∂J_h/∂α_v)·Ω_v·Ω_h, the term the printed Newtonian yaw equation omits
(models.md §3a "Energy and the missing Coriolis term"). Site signals ``rate``, ``pitch_angle``,
``pitch_rate``, ``yaw_inertia``.
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register

# Rahideh Table 2 cross-coupling gains by resolved parameter name (models.md §2a).
SEED_K = {"k_t": (2.6e-5, "Rahideh Table 2 (k_t)"), "k_m": (2e-4, "Rahideh Table 2 (k_m)")}
_GENERIC_K = (1e-4, "default (no seed value for this site)")
FILTER_SOURCES = ("moment", "speed")


def _projection(b: ModelBuilder, site: Site) -> tuple[ca.SX, ca.SX]:
    """(c, dc/dt) of the site's projection signal; (1, 0) when the site has none."""
    if "projection" not in site.signals:
        return ca.SX(1), ca.SX(0)
    c = b[site.signal("projection")]
    angle = b[site.signal("pitch_angle")]
    rate = b[site.signal("pitch_rate")]
    return c, ca.jacobian(c, angle) * rate


def _gain(b: ModelBuilder, site: Site, unit: str, what: str, suffix: str = "") -> ca.SX:
    """The coupling gain: ``k_t``/``k_m`` (the site's name for ``k``), plus ``suffix`` for kinds of another unit."""
    seed = site.param_name("k")
    value, source = SEED_K.get(seed, _GENERIC_K)
    return b.parameter(seed + suffix, value, -1e-2, 1e-2, unit=unit, description=f"{what} ({site.name})",
                       source=source, scale=value)


@register
class MomentumCoupling(Term):
    family, kind = "coupling", "momentum"
    description = "rotor reaction torque (rate of change of the projected rotor angular momentum)"
    equation = "τ = k·d(c(α_v)·ω)/dt   (Rahideh eqs. 8, 12; Chalupa eqs. 15, 17)"
    options = {}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        k = _gain(b, site, "N·m·s²/rad", "rotor-momentum coupling gain (≈ rotor inertia)")
        w = b[site.signal("speed")]
        dw = b[site.signal("acceleration")]
        c, dc = _projection(b, site)
        b.add(site.channel, k * (c * dw + w * dc), f"coupling.momentum@{site.name}")


@register
class LinearCoupling(Term):
    family, kind = "coupling", "linear"
    description = "cross-coupling torque linear in the rotor speed"
    equation = "τ = k_lin·c(α_v)·ω   (Rahideh eqs. 39, 41; Chalupa §4.3)"
    options = {}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        k = _gain(b, site, "N·m·s/rad", "linear rotor-speed coupling gain", suffix="_lin")
        c, _ = _projection(b, site)
        b.add(site.channel, k * c * b[site.signal("speed")], f"coupling.linear@{site.name}")


@register
class FilterCoupling(Term):
    family, kind = "coupling", "filter"
    description = "lead-lag filtered cross-coupling (Chalupa Fig. 3, Feedback manual form)"
    equation = "τ = K_c·(T_0·s + 1)/(T_p·s + 1)·in,  in = moment or c(α_v)·ω"
    options = {"source": "moment"}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        if self.config["source"] not in FILTER_SOURCES:
            raise ModelError(f"term coupling.filter: option source must be one of {', '.join(FILTER_SOURCES)}, "
                             f"got {self.config['source']!r}")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        if self.config["source"] == "moment":
            signal_in = b[site.signal("moment")]
            # Default gain: the Rahideh main rotor's drag-to-thrust-moment ratio k_tv/(l_m·k_fvp) ≈ 0.22,
            # i.e. the steady motor reaction torque; sign and size are to be identified.
            kc = b.parameter(site.param_name("K_c"), 0.2, -5.0, 5.0, unit="-",
                             description=f"coupling gain on the propulsive moment ({site.name})",
                             source="default: ≈ k_tv/(l_m·k_fvp) from Rahideh Table 2 (Chalupa's value unreadable)",
                             scale=0.2)
        else:
            c, _ = _projection(b, site)
            signal_in = c * b[site.signal("speed")]
            kc = b.parameter(site.param_name("K_c") + "_speed", 2e-4, -1e-2, 1e-2, unit="N·m·s/rad",
                             description=f"coupling gain on the rotor momentum ({site.name})",
                             source="default: Rahideh Table 2 k_m magnitude", scale=2e-4)
        tp = b.parameter(site.param_name("T_p"), 1.0, 1e-3, 100.0, unit="s",
                         description=f"coupling filter lag time constant ({site.name})",
                         source="default (Chalupa Fig. 3 values unreadable)")
        t0 = b.parameter(site.param_name("T_0"), 0.0, 0.0, 100.0, unit="s",
                         description=f"coupling filter lead time constant ({site.name})",
                         source="default: pure lag (Chalupa Fig. 3 values unreadable)", scale=1.0)
        state = site.param_name("x_cpl")
        x = b.state(state, "N·m" if self.config["source"] == "moment" else "rad/s",
                    f"coupling filter state, first-order lag of the coupling input ({site.name})", initial=0.0)
        b.derivative(state, (signal_in - x) / tp)
        # (T_0 s + 1)/(T_p s + 1) = T_0/T_p + (1 − T_0/T_p)/(T_p s + 1)
        ratio = t0 / tp
        b.add(site.channel, kc * (ratio * signal_in + (1 - ratio) * x), f"coupling.filter@{site.name}")


@register
class Gyroscopic(Term):
    family, kind = "gyroscopic", "on"
    description = "gyroscopic pitch torque of the main rotor under yaw rotation"
    equation = "τ_v = k_g·F_v·Ω_h·cos α_v   (Rahideh eq. 6, eq. 41)"
    options = {}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        kg = b.parameter(site.param_name("k_g"), 0.2, -5.0, 5.0, unit="m·s/rad",
                         description="gyroscopic constant (Table 2 prints it without unit)", source="Rahideh Table 2")
        f_v = b[site.signal("thrust_main")]
        b.add(site.channel, kg * f_v * b[site.signal("yaw_rate")] * ca.cos(b[site.signal("angle")]),
              f"gyroscopic@{site.name}")


@register
class Centrifugal(Term):
    family, kind = "centrifugal", "on"
    description = "centrifugal pitch torque of the yaw rotation"
    equation = "τ_v = −½·H·Ω_h²·sin 2α_v,  H = E − D   (models.md §3a)"
    options = {}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        h = b[site.signal("centrifugal_coefficient")]
        om = b[site.signal("yaw_rate")]
        b.add(site.channel, -0.5 * h * om ** 2 * ca.sin(2 * b[site.signal("angle")]), f"centrifugal@{site.name}")


@register
class CoriolisYaw(Term):
    family, kind = "coriolis", "on"
    description = "yaw Coriolis torque from the pitch-dependent yaw inertia"
    equation = "τ_h = −(∂J_h/∂α_v)·Ω_v·Ω_h   (models.md §3a; Rahideh eq. 36 term 2(J_2 − J_1)·sα·cα·Ω_h·Ω_v)"
    options = {}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        j_h = b[site.signal("yaw_inertia")]
        dj = ca.jacobian(j_h, b[site.signal("pitch_angle")])
        b.add(site.channel, -dj * b[site.signal("pitch_rate")] * b[site.signal("rate")], f"coriolis@{site.name}")
