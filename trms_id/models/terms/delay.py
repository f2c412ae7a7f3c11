"""First-order approximation of an input transport delay (discovery.md §2, T5) as a lagged thrust torque.

Family ``delay``, kind ``thrust_lag``. A transport delay τ_d of the motor input delays the thrust; to first
order in τ_d, F(t − τ_d) ≈ F_d with dF_d/dt = (F − F_d)/τ_d (a first-order Padé/lag). The term adds a
state F_d and replaces a fraction of the thrust torque by its lagged copy:

    M = κ·c(α_v)·(F_d − F),     c = cos α_v (option ``projection: cos_pitch``) or 1 (``none``)

so κ = the thrust lever (l_t for yaw) means the whole thrust is delayed by ≈ τ_d. κ ∈ [0, 1] m is the
parameter; τ_d is an option (gridded by discovery). This is, to first order, identical to a motor-lag
error — only fast input steps separate the two (discovery.md §2). With ``fit_tau: true`` τ_d is a parameter
too (``tau_lag``, started at ``tau``, within [tau, 100·tau]): discover's refit lengthens the grid point's lag
where the data want it; it never shortens it, so the lag state is never faster than on the grid point that was
scored (an explicit integrator stable there stays stable).
"""

from __future__ import annotations

import casadi as ca

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register

PROJECTIONS = ("cos_pitch", "none")


@register
class ThrustLag(Term):
    family, kind = "delay", "thrust_lag"
    description = "input transport delay, first order: lagged thrust torque"
    equation = "M = κ·cos α_v·(F_d − F),  dF_d/dt = (F − F_d)/τ_d"
    options = {"tau": 0.05, "thrust": "thrust_tail", "projection": "cos_pitch", "k": 0.0, "upper": 1.0,
               "scale": 0.1, "fit_tau": False}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        if not float(self.config["tau"]) > 0:
            raise ModelError("term delay.thrust_lag: option tau must be positive (s)")
        if self.config["projection"] not in PROJECTIONS:
            raise ModelError(f"term delay.thrust_lag: option projection must be one of {', '.join(PROJECTIONS)}")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        f = b[site.signal(self.config["thrust"])]
        name = site.param_name("F_lag")
        fd = b.state(name, "N", f"lagged thrust F_d (first-order delay, {site.name})", initial=0.0)
        tau = float(self.config["tau"])
        if self.config["fit_tau"]:
            tau = b.parameter(site.param_name("tau_lag"), tau, tau, 100 * tau, unit="s", scale=tau,
                              description=f"time constant of the lagged thrust ({site.name})",
                              source="discovery.md §2 T5; started at the scored grid point")
        b.derivative(name, (f - fd) / tau)
        k = b.parameter(site.param_name("kappa_lag"), float(self.config["k"]), 0.0, float(self.config["upper"]),
                        unit="m", scale=float(self.config["scale"]),
                        description=f"lever of the delayed thrust ({site.name})",
                        source="discovery.md §2 T5; default 0 (no paper value)")
        c = ca.cos(b[site.signal("pitch_angle")]) if self.config["projection"] == "cos_pitch" else 1.0
        b.add(site.channel, k * c * (fd - f), f"delay.thrust_lag@{site.name}")
