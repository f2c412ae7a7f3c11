"""One-interval transition functions of a model: fixed-step RK4, CVODES, IDAS and collocation.

Every method yields the same CasADi function

    step(x0[nx], z0[nz], u[nu], p[np]) -> (xf[nx], zf[nz])

over one interval of length ``h`` with the input held constant (zero-order hold). Simulation maps
it along a time grid; the estimator maps it over shooting intervals. Building it once per
(model, method, h, substeps) and reusing it is what keeps graphs small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca

from .errors import ModelError
from .models.base import Model

METHODS = ("rk4", "cvodes", "idas", "collocation")
MAX_SUBSTEPS = 1000  # steps per sample; beyond this the graph alone exhausts memory


@dataclass(frozen=True)
class IntegratorOptions:
    """How to integrate one interval.

    Parameters
    ----------
    method : {"rk4", "cvodes", "idas", "collocation"}
        ``rk4`` eliminates algebraic variables symbolically (linear-in-z DAEs) or by Newton's
        method; ``cvodes`` needs an ODE (a linear-in-z DAE is reduced first); ``idas`` and
        ``collocation`` integrate the DAE as it is.
    substeps : int
        RK4 steps or collocation finite elements per interval.
    rtol, atol : float
        SUNDIALS tolerances.
    degree : int
        Collocation polynomial degree (Radau points).
    """

    method: str = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    atol: float = 1e-10
    degree: int = 3

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ModelError(f"integrator.method: {self.method!r} unknown (choose from {', '.join(METHODS)})")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 1 <= self.substeps <= MAX_SUBSTEPS:
            raise ModelError(f"integrator.substeps: must be an integer from 1 to {MAX_SUBSTEPS}, got {self.substeps!r}")
        for name in ("rtol", "atol"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0 < v < 1):
                raise ModelError(f"integrator.{name}: must be a number in (0, 1), got {v!r}")
        if isinstance(self.degree, bool) or not isinstance(self.degree, int) or not 1 <= self.degree <= 9:
            raise ModelError(f"integrator.degree: must be an integer from 1 to 9, got {self.degree!r}")

    @classmethod
    def from_mapping(cls, spec: Mapping | None, where: str = "integrator") -> "IntegratorOptions":
        spec = dict(spec or {})
        allowed = {"method", "substeps", "rtol", "atol", "degree"}
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise ModelError(f"{where}.{unknown[0]}: unknown integrator option (allowed: {', '.join(sorted(allowed))})")
        try:
            return cls(**spec)
        except ModelError as exc:
            msg = str(exc)
            raise ModelError(where + msg[len("integrator"):] if msg.startswith("integrator.") else f"{where}: {msg}") from None


def transition(model: Model, h: float, opts: IntegratorOptions | None = None) -> ca.Function:
    """The one-interval map ``step(x0, z0, u, p) -> (xf, zf)`` of ``model`` over ``h`` seconds.

    Built once per (h, options) and kept on the model: simulation, estimation and analysis of the
    same record then share one function instead of differentiating and compiling it again.
    """
    opts = opts or IntegratorOptions()
    if not h > 0:
        raise ModelError(f"interval length must be positive, got {h!r}")
    if opts.method == "rk4":
        return model._function(("transition", float(h), opts), lambda: _rk4(model, h, opts.substeps))
    return model._function(("transition", float(h), opts), lambda: _sundials_or_collocation(model, h, opts))


def _algebraic_solver(model: Model) -> ca.Function:
    """z(x, u, p): explicit when g is linear in z, else a Newton rootfinder seeded with model.z0."""
    zexpr = model.explicit_algebraics()
    if zexpr is not None:
        return ca.Function("zsolve", [model.x, model.u, model.p], [zexpr])
    g = ca.Function("g", [model.z, ca.vertcat(model.x, model.u, model.p)], [model.alg])
    root = ca.rootfinder("zroot", "newton", g)
    xs, us, ps = (ca.MX.sym(n, s.numel()) for n, s in (("x", model.x), ("u", model.u), ("p", model.p)))
    return ca.Function("zsolve", [xs, us, ps], [root(model.z0, ca.vertcat(xs, us, ps))])


def _rk4(model: Model, h: float, substeps: int) -> ca.Function:
    zsolve = _algebraic_solver(model)
    f = model.f_ode
    use_sx = model.explicit_algebraics() is not None
    sym = ca.SX.sym if use_sx else ca.MX.sym
    x0 = sym("x0", model.nx)
    z0 = sym("z0", model.nz)
    u = sym("u", model.nu)
    p = sym("p", model.np)
    dt = h / substeps

    def rhs(x):
        return f(x, zsolve(x, u, p), u, p)

    x = x0
    for _ in range(substeps):
        k1 = rhs(x)
        k2 = rhs(x + dt / 2 * k1)
        k3 = rhs(x + dt / 2 * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    zf = zsolve(x, u, p)
    # z0 is accepted for a uniform signature; explicit methods do not need a guess.
    return ca.Function("step", [x0, z0, u, p], [x, zf], ["x0", "z0", "u", "p"], ["xf", "zf"])


def _sundials_or_collocation(model: Model, h: float, opts: IntegratorOptions) -> ca.Function:
    pu = ca.vertcat(model.p, model.u)
    if opts.method == "cvodes":
        if model.is_dae:
            xdot, _ = model.reduced_ode()  # raises for DAEs nonlinear in z
            dae = {"x": model.x, "p": pu, "ode": xdot}
        else:
            dae = {"x": model.x, "p": pu, "ode": model.ode}
        iopts = {"abstol": opts.atol, "reltol": opts.rtol}
    else:
        dae = {"x": model.x, "p": pu, "ode": model.ode}
        if model.is_dae:
            dae.update(z=model.z, alg=model.alg)
        if opts.method == "idas":
            iopts = {"abstol": opts.atol, "reltol": opts.rtol, "calc_ic": True}
        else:
            iopts = {"number_of_finite_elements": opts.substeps, "interpolation_order": opts.degree,
                     "collocation_scheme": "radau", "rootfinder": "newton"}
    integ = ca.integrator(f"{opts.method}_interval", opts.method, dae, 0.0, h, iopts)
    x0 = ca.MX.sym("x0", model.nx)
    z0 = ca.MX.sym("z0", model.nz)
    u = ca.MX.sym("u", model.nu)
    p = ca.MX.sym("p", model.np)
    args = {"x0": x0, "p": ca.vertcat(p, u)}
    if model.is_dae and opts.method != "cvodes":
        args["z0"] = z0
    res = integ(**args)
    if model.is_dae and opts.method == "cvodes":
        zf = ca.Function("zsolve", [model.x, model.u, model.p], [model.explicit_algebraics()])(res["xf"], u, p)
    else:
        zf = res["zf"] if model.is_dae else ca.MX(0, 1)
    return ca.Function("step", [x0, z0, u, p], [res["xf"], zf], ["x0", "z0", "u", "p"], ["xf", "zf"])
