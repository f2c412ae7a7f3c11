"""Simulate a model on a uniform time grid; inputs held (zero-order) or interpolated (first-order hold)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import casadi as ca
import numpy as np

from .errors import ModelError
from .integrators import IntegratorOptions, step_inputs, transition
from .models.base import Model
from .params import ParameterSet


@dataclass(frozen=True)
class Simulation:
    """A simulated trajectory; arrays have one row per time sample."""

    model: str
    t: np.ndarray  # (N,)
    x: np.ndarray  # (N, nx)
    z: np.ndarray  # (N, nz)
    u: np.ndarray  # (N, nu)
    y: np.ndarray  # (N, ny)
    state_names: tuple[str, ...]
    algebraic_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def __getitem__(self, name: str) -> np.ndarray:
        for names, arr in ((self.output_names, self.y), (self.state_names, self.x),
                           (self.algebraic_names, self.z), (self.input_names, self.u)):
            if name in names:
                return arr[:, names.index(name)]
        raise KeyError(name)


def parameter_vector(model: Model, p: "ParameterSet | Mapping[str, float] | np.ndarray | None") -> np.ndarray:
    """Full parameter vector: model defaults overridden by ``p`` (by name or as a full vector).

    A ParameterSet is taken as it is: its bounds (a config may widen the model's) were checked when it
    was made, so its values are not re-checked against the model's default bounds.
    """
    if p is None:
        return model.parameters.values
    if isinstance(p, ParameterSet):
        if p.names != model.parameters.names:
            raise ModelError(f"model {model.name}: parameter set does not match the model's parameters")
        return p.values
    return model.parameters.with_values(p).values


def input_matrix(model: Model, t: np.ndarray, u) -> np.ndarray:
    """(N, nu) input array from an array or a name → array / constant mapping."""
    n = t.size
    if model.nu == 0:
        return np.zeros((n, 0))
    if isinstance(u, Mapping):
        unknown = [k for k in u if k not in model.input_names]
        if unknown:
            raise ModelError(f"model {model.name} has no input {unknown[0]!r} (inputs: {', '.join(model.input_names)})")
        cols = [np.broadcast_to(np.asarray(u.get(name, 0.0), dtype=float), (n,)) for name in model.input_names]
        return np.column_stack(cols)
    arr = np.asarray(u, dtype=float)
    if arr.ndim == 1 and model.nu == 1:
        arr = arr[:, None]
    if arr.shape != (n, model.nu):
        raise ModelError(f"inputs must have shape ({n}, {model.nu}), got {arr.shape}")
    return arr


def initial_state(model: Model, x0) -> np.ndarray:
    if x0 is None:
        return model.x0
    if isinstance(x0, Mapping):
        unknown = [k for k in x0 if k not in model.state_names]
        if unknown:
            raise ModelError(f"model {model.name} has no state {unknown[0]!r} (states: {', '.join(model.state_names)})")
        return np.array([float(x0.get(s.name, s.initial)) for s in model.states])
    arr = np.asarray(x0, dtype=float).ravel()
    if arr.size != model.nx:
        raise ModelError(f"x0 must have {model.nx} entries, got {arr.size}")
    return arr


def simulate(
    model: Model,
    t: np.ndarray,
    u=None,
    p: Mapping[str, float] | np.ndarray | None = None,
    x0: Mapping[str, float] | np.ndarray | None = None,
    integrator: IntegratorOptions | None = None,
) -> Simulation:
    """Integrate ``model`` over the uniform grid ``t`` (s).

    Parameters
    ----------
    t : (N,) array
        Uniform, increasing sample times.
    u : (N, nu) array or mapping name → array/constant
        Inputs; ``u[k]`` is held over ``[t[k], t[k+1])`` (``integrator.hold`` "foh": interpolated to ``u[k+1]``).
    p : mapping or (np,) array, optional
        Parameter values (defaults from the model).
    x0 : mapping or (nx,) array, optional
        Initial state (defaults from the model's signal metadata).
    integrator : IntegratorOptions, optional
        Method and steps; RK4 with one step per sample by default.
    """
    t, h = _uniform_grid(t)
    U, P, X0 = (input_matrix(model, t, np.zeros((t.size, model.nu)) if u is None else u),
                parameter_vector(model, p), initial_state(model, x0))
    X, Zf, zfun, z_guess = _states(model, h, U, P, X0, integrator)
    if zfun is None and model.is_dae:
        Z = np.vstack([np.asarray(z_guess)[None, :], Zf])
    else:
        Z = None
    return _with_outputs(model, t, X, Z, U, P)


def simulate_from_states(model: Model, t: np.ndarray, u, p: Mapping[str, float] | np.ndarray | None,
                         X: np.ndarray) -> Simulation:
    """:func:`simulate`'s result for states ``X`` (N, nx) already integrated with the same inputs and
    parameters (e.g. by :func:`simulate_states`): only the algebraics and outputs are computed.

    For ODEs and DAEs whose algebraics are explicit (``z(x, u, p)``); an implicit DAE needs the integrator's
    own z and raises :class:`ModelError`."""
    if model.is_dae and model.explicit_algebraics() is None:
        raise ModelError(f"{model.name}: implicit algebraic equations; simulate() instead")
    t, _ = _uniform_grid(t)
    U = input_matrix(model, t, np.zeros((t.size, model.nu)) if u is None else u)
    X = np.asarray(X, dtype=float)
    if X.shape != (t.size, model.nx):
        raise ModelError(f"simulate_from_states: states of shape {X.shape}, expected {(t.size, model.nx)}")
    return _with_outputs(model, t, X, None, U, parameter_vector(model, p))


def _with_outputs(model: Model, t: np.ndarray, X: np.ndarray, Z: np.ndarray | None, U: np.ndarray,
                  P: np.ndarray) -> Simulation:
    """The :class:`Simulation` of states ``X``: ``Z`` given (an implicit DAE's integrator z), else solved."""
    n = t.size
    if Z is None:
        if model.is_dae:
            # Consistent z at each sample with the input that holds from that sample on.
            Z = _map_columns(model, "z", _z_function(model), [X, U], P)
        else:
            Z = np.zeros((n, 0))
    Y = _map_columns(model, "out", model.f_out, [X, Z, U], P) if model.ny else np.zeros((n, 0))
    return Simulation(model.name, t, X, Z, U, Y, model.state_names, model.algebraic_names,
                      model.input_names, model.output_names)


def _z_function(model: Model) -> ca.Function:
    """``z(x, u, p)`` of a DAE whose algebraics are explicit (cached on the model)."""
    zsolve = model.explicit_algebraics()
    return model._function("z_of_xup", lambda: ca.Function("z", [model.x, model.u, model.p], [zsolve]))


def simulate_states(
    model: Model,
    t: np.ndarray,
    u=None,
    p: Mapping[str, float] | np.ndarray | None = None,
    x0: Mapping[str, float] | np.ndarray | None = None,
    integrator: IntegratorOptions | None = None,
) -> np.ndarray:
    """(N, nx) states of :func:`simulate` without the algebraics and outputs (half the work on long records)."""
    t, h = _uniform_grid(t)
    U = input_matrix(model, t, np.zeros((t.size, model.nu)) if u is None else u)
    return _states(model, h, U, parameter_vector(model, p), initial_state(model, x0), integrator)[0]


def _uniform_grid(t) -> tuple[np.ndarray, float]:
    t = np.asarray(t, dtype=float).ravel()
    if t.size < 2:
        raise ModelError("simulation needs at least two time samples")
    dt = np.diff(t)
    if not np.all(dt > 0):
        raise ModelError("simulation time grid must be strictly increasing")
    h = float(np.mean(dt))
    if np.max(np.abs(dt - h)) > 1e-6 * h + 1e-12:
        raise ModelError("simulation time grid must be uniform")
    return t, h


def _states(model: Model, h: float, U: np.ndarray, P: np.ndarray, X0: np.ndarray,
            integrator: IntegratorOptions | None):
    """States at every sample, the integrator's z after each step, the z(x, u, p) function and z guess."""
    integrator = integrator or IntegratorOptions()
    step = transition(model, h, integrator)
    zfun = _z_function(model) if model.is_dae and model.explicit_algebraics() is not None else None
    z_guess = np.asarray(zfun(X0, U[0], P)).ravel() if zfun is not None else model.z0
    Xf, Zf = _accumulate(model, step, X0, z_guess, step_inputs(U, integrator.hold), P)
    return np.vstack([X0[None, :], Xf]), Zf, zfun, z_guess


# Long records are processed in chunks of a fixed length: the mapped CasADi function is built once per
# length (cached on the model) and called repeatedly, instead of building a 60 000-long map per call,
# whose construction alone took longer than the evaluation.
_CHUNK = 2048


def _accumulate(model: Model, step: ca.Function, x0: np.ndarray, z0: np.ndarray, U: np.ndarray,
                P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """States and algebraics after each of the ``len(U)`` steps of ``step`` (rows)."""
    steps = U.shape[0]
    X = np.empty((steps, model.nx))
    Z = np.empty((steps, model.nz))
    x, z = ca.DM(x0), ca.DM(z0)
    start = 0
    # An SX step is inlined _BLOCK times into one SX function: a mapped call per block instead of per
    # step halves the cost per sample on long records (measured on trms.newton: 2.1 vs 3.8 µs), with
    # the same operations in the same order, so the numbers do not change.
    block = _BLOCK if step.is_a("SXFunction") and steps >= _CHUNK else 1
    while start < steps:
        b = block if steps - start >= block * (_CHUNK // block) else 1
        m = min(_CHUNK // b, (steps - start) // b)
        key = ("accumulate", id(step), b, m)
        if b == 1:
            acc = model._function(key, lambda: step.mapaccum("simulate", m, [0, 1], [0, 1]))
            xs, zs = acc(x, z, U[start:start + m].T, P)  # P broadcasts over the chunk
        else:
            acc = model._function(key, lambda: _steps_function(model, step, b).mapaccum("simulate", m, [0, 1], [0, 1]))
            _, _, xs, zs = acc(x, z, U[start:start + m * b].T, P)
        n = m * b
        X[start:start + n] = np.asarray(xs).T.reshape(n, model.nx)
        Z[start:start + n] = np.asarray(zs).T.reshape(n, model.nz)
        x, z = xs[:, -1], zs[:, -1]
        start += n
    return X, Z


_BLOCK = 8


def _steps_function(model: Model, step: ca.Function, b: int) -> ca.Function:
    """``(x, z, U (nu_step×b), p) -> (x_b, z_b, X (nx×b), Z (nz×b))``: ``b`` inlined steps of the SX ``step``."""
    x, z = ca.SX.sym("x", model.nx), ca.SX.sym("z", model.nz)
    U, p = ca.SX.sym("U", step.size1_in(2), b), ca.SX.sym("p", model.np)
    xs, zs = [], []
    xk, zk = x, z
    for j in range(b):
        xk, zk = step(xk, zk, U[:, j], p)
        xs.append(xk)
        zs.append(zk)
    return ca.Function(f"steps_{b}", [x, z, U, p], [xk, zk, ca.horzcat(*xs), ca.horzcat(*zs)])


def _map_columns(model: Model, key: str, fn: ca.Function, arrays: list[np.ndarray], P: np.ndarray) -> np.ndarray:
    """``fn(*row, P)`` for every row of the sample-wise ``arrays`` (parameters broadcast), as rows."""
    n = arrays[0].shape[0]
    out = np.empty((n, fn.size1_out(0)))
    start = 0
    while start < n:
        m = min(_CHUNK, n - start)
        mapped = model._function(("map", key, m), lambda: fn.map(m))
        cols = [a[start:start + m].T if a.shape[1] else np.zeros((0, m)) for a in arrays]
        out[start:start + m] = np.asarray(mapped(*cols, P)).T.reshape(m, fn.size1_out(0))
        start += m
    return out
