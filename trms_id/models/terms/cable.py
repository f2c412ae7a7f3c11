"""Yaw cable torque M_cable(α_h): linear, polynomial or a knot table (Rahideh eq. 10, Chalupa §4.4).

Family ``cable``. A cable term acts at a site with an ``angle`` signal (the yaw angle α_h) and adds
−M_cable(α_h) to the site's channel (the yaw torque). Rahideh calls the torque "completely non-linear,
obtained by point-by-point measurement" and gives no numbers; Chalupa's values are unreadable. The
default stiffness k = 2e-3 N·m/rad is a physically sensible default, not a paper value: the tail thrust
torque at 1 V (≈ 5e-4 N·m with Table 2) then deflects the beam by ≈ 0.2 rad, i.e. the cable gives the
proportional (not integrating) yaw behaviour Chalupa observed at low tail speed.

Kinds
-----
``linear``:      M = k·(α_h − α₀)
``polynomial``:  M = Σ_{k=1..degree} c_k·(α_h − α₀)^k
``table``:       M = interpolation of knot torques τ_0..τ_{n−1} at ``knots`` equally spaced angles on
                 ``range`` — piecewise linear or a natural cubic spline (C²), extrapolated linearly.

α₀ is a parameter only with ``offset: true`` (an asymmetric cable); otherwise α₀ = 0.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ...errors import ModelError
from ..base import ModelBuilder, Site, Term
from . import register

DEFAULT_STIFFNESS = 2e-3  # N·m/rad, a default (see module docstring), not a seed value
_SOURCE = "default (Rahideh eq. 10 and Chalupa §4.4 give no readable numbers)"
INTERPOLATION = ("linear", "cubic")


def _offset(b: ModelBuilder, site: Site, angle: ca.SX, use: bool) -> ca.SX:
    if not use:
        return angle
    a0 = b.parameter(site.param_name("alpha0"), 0.0, -math.pi, math.pi, unit="rad",
                     description=f"cable neutral angle α₀ ({site.name})", source=_SOURCE, scale=0.1)
    return angle - a0


@register
class LinearCable(Term):
    family, kind = "cable", "linear"
    description = "linear cable torque"
    equation = "M_cable = k·(α_h − α₀)"
    options = {"k": DEFAULT_STIFFNESS, "offset": False}

    def apply(self, b: ModelBuilder, site: Site) -> None:
        x = _offset(b, site, b[site.signal("angle")], self.config["offset"])
        k = b.parameter(site.param_name("k"), float(self.config["k"]), -1.0, 1.0, unit="N·m/rad",
                        description=f"cable stiffness ({site.name})", source=_SOURCE, scale=DEFAULT_STIFFNESS)
        b.add(site.channel, -k * x, f"cable.linear@{site.name}")


@register
class PolynomialCable(Term):
    family, kind = "cable", "polynomial"
    description = "polynomial cable torque"
    equation = "M_cable = Σ_k c_k·(α_h − α₀)^k,  k = 1..degree"
    options = {"degree": 3, "offset": False}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        deg = self.config["degree"]
        if isinstance(deg, bool) or not isinstance(deg, int) or deg < 1:
            raise ModelError(f"term cable.polynomial: option degree must be a positive integer, got {deg!r}")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        x = _offset(b, site, b[site.signal("angle")], self.config["offset"])
        torque = ca.SX(0)
        for k in range(1, self.config["degree"] + 1):
            c = b.parameter(site.param_name(f"c{k}"), DEFAULT_STIFFNESS if k == 1 else 0.0, -1.0, 1.0,
                            unit=f"N·m/rad^{k}", description=f"cable polynomial coefficient of (α_h − α₀)^{k} ({site.name})",
                            source=_SOURCE, scale=DEFAULT_STIFFNESS)
            torque = torque + c * x ** k
        b.add(site.channel, -torque, f"cable.polynomial@{site.name}")


def natural_spline_basis(knots: np.ndarray) -> np.ndarray:
    """Per-segment cubic coefficients of the natural cubic spline as linear maps of the knot values.

    Returns W of shape (n−1, 4, n): on segment j the spline is Σ_m (W[j, m] @ τ)·(x − x_j)^m.
    """
    x = np.asarray(knots, dtype=float)
    n = x.size
    h = np.diff(x)
    # Second derivatives M (M_0 = M_{n−1} = 0) solve A·M_inner = R·τ (standard tridiagonal system).
    a = np.zeros((n, n))
    r = np.zeros((n, n))
    a[0, 0] = a[-1, -1] = 1.0
    for i in range(1, n - 1):
        a[i, i - 1] = h[i - 1]
        a[i, i] = 2.0 * (h[i - 1] + h[i])
        a[i, i + 1] = h[i]
        r[i, i - 1] = 6.0 / h[i - 1]
        r[i, i] = -6.0 / h[i - 1] - 6.0 / h[i]
        r[i, i + 1] = 6.0 / h[i]
    m = np.linalg.solve(a, r)  # (n, n): M = m @ τ
    eye = np.eye(n)
    w = np.zeros((n - 1, 4, n))
    for j in range(n - 1):
        w[j, 0] = eye[j]
        w[j, 1] = (eye[j + 1] - eye[j]) / h[j] - h[j] * (2.0 * m[j] + m[j + 1]) / 6.0
        w[j, 2] = m[j] / 2.0
        w[j, 3] = (m[j + 1] - m[j]) / (6.0 * h[j])
    return w


@register
class TableCable(Term):
    family, kind = "cable", "table"
    description = "cable torque interpolated from a knot table (knot torques are parameters)"
    equation = "M_cable = interp(α_h; knots, τ_i), linear or natural cubic spline, linear extrapolation"
    options = {"knots": 7, "range": (-2.0, 2.0), "interpolation": "linear"}

    def __init__(self, **options) -> None:
        super().__init__(**options)
        n = self.config["knots"]
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ModelError(f"term cable.table: option knots must be an integer ≥ 2, got {n!r}")
        rng = self.config["range"]
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise ModelError(f"term cable.table: option range must be a pair [lower, upper] in rad, got {rng!r}") from None
        if not lo < hi:
            raise ModelError(f"term cable.table: option range lower ({lo:g}) must be < upper ({hi:g})")
        if self.config["interpolation"] not in INTERPOLATION:
            raise ModelError(f"term cable.table: option interpolation must be one of {', '.join(INTERPOLATION)}, "
                             f"got {self.config['interpolation']!r}")
        if self.config["interpolation"] == "cubic" and n < 3:
            raise ModelError("term cable.table: cubic interpolation needs at least 3 knots")

    def apply(self, b: ModelBuilder, site: Site) -> None:
        x = b[site.signal("angle")]
        lo, hi = (float(v) for v in self.config["range"])
        n = self.config["knots"]
        grid = np.linspace(lo, hi, n)
        taus = []
        for i, a in enumerate(grid):
            taus.append(b.parameter(site.param_name(f"tau{i}"), DEFAULT_STIFFNESS * float(a), -1.0, 1.0, unit="N·m",
                                    description=f"cable torque at knot {i}, α_h = {a:.4g} rad ({site.name})",
                                    source=f"{_SOURCE}; default = linear stiffness {DEFAULT_STIFFNESS:g} N·m/rad",
                                    scale=DEFAULT_STIFFNESS * max(abs(lo), abs(hi))))
        tau = ca.vertcat(*taus)
        if self.config["interpolation"] == "linear":
            torque = self._linear(x, grid, taus)
        else:
            torque = self._cubic(x, grid, tau)
        b.add(site.channel, -torque, f"cable.table@{site.name}")

    @staticmethod
    def _linear(x: ca.SX, grid: np.ndarray, taus: list) -> ca.SX:
        # Ramp form: first segment's line plus a slope change at every interior knot. It equals the
        # piecewise-linear interpolant inside the range and extrapolates the end segments linearly.
        slopes = [(taus[i + 1] - taus[i]) / float(grid[i + 1] - grid[i]) for i in range(len(grid) - 1)]
        out = taus[0] + slopes[0] * (x - float(grid[0]))
        for i in range(1, len(grid) - 1):
            out = out + (slopes[i] - slopes[i - 1]) * ca.fmax(x - float(grid[i]), 0)
        return out

    @staticmethod
    def _cubic(x: ca.SX, grid: np.ndarray, tau: ca.SX) -> ca.SX:
        w = natural_spline_basis(grid)
        nseg = len(grid) - 1
        segs = []
        for j in range(nseg):
            coef = [ca.mtimes(ca.DM(w[j, m]).T, tau) for m in range(4)]
            d = x - float(grid[j])
            segs.append(coef[0] + d * (coef[1] + d * (coef[2] + d * coef[3])))
        # Linear extrapolation with the end slopes (the natural spline has zero curvature there).
        h_last = float(grid[-1] - grid[-2])
        c_last = [ca.mtimes(ca.DM(w[-1, m]).T, tau) for m in range(4)]
        slope_end = c_last[1] + 2 * c_last[2] * h_last + 3 * c_last[3] * h_last ** 2
        c_first = [ca.mtimes(ca.DM(w[0, m]).T, tau) for m in range(4)]
        left = c_first[0] + c_first[1] * (x - float(grid[0]))
        right = tau[-1] + slope_end * (x - float(grid[-1]))
        out = right
        for j in reversed(range(nseg)):
            out = ca.if_else(x < float(grid[j + 1]), segs[j], out)
        return ca.if_else(x < float(grid[0]), left, out)
