"""Why a nominal fit failed: where its misfit sits and which inputs its residual follows (evidence, never blame).

No effect is blamed on a nominal that is not at an optimum (discovery.md §5, issue 13 item 1). What the stopped
fit still says is *where* the model cannot follow the data: the share of the training cost each record and output
carries, records whose free run is no better than their own mean, and residuals that follow an input — an input
the model does not connect to that output, or connects too weakly (a reaction torque left out shows as the yaw
residual of the pitch-motor runs following the pitch input). :func:`diagnose` reads this from the stopped fit's
training evaluation and residual tests, which the nominal fit job computes whether or not it converged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import casadi as ca
import numpy as np

from ..analysis.statistics import format_p
from ..models.base import Model
from .evaluation import SplitEvaluation

#: family-wise level of the residual–input cross-correlation findings (Bonferroni over every record, output, input)
ALPHA = 0.01


@dataclass(frozen=True)
class Misfit:
    """One training record and output of the stopped fit: its share of the training cost and how it compares with
    the record's own mean."""

    experiment: str
    output: str
    cost_share: float  # N·MSE/σ² of this record and output over the total
    mse: float
    mse_of_mean: float  # MSE of predicting the record's own mean

    def to_dict(self) -> dict:
        return {"experiment": self.experiment, "output": self.output, "cost_share": self.cost_share,
                "mse": self.mse, "mse_of_mean": self.mse_of_mean}


@dataclass(frozen=True)
class InputFollowed:
    """A residual that follows an input: max |r_ue(k)| over lags 0…L, its p-value after Bonferroni, and whether
    the model has any path from that input to that output (``connected``: through its states and equations)."""

    experiment: str
    output: str
    input: str
    max_abs_r: float
    p_adjusted: float
    connected: bool = True

    def sentence(self) -> str:
        what = (f"the model has no path from {self.input} to {self.output}: an input coupling it lacks"
                if not self.connected else
                f"the model's response of {self.output} to {self.input} is not the data's")
        return (f"the {self.output} residual of {self.experiment} follows input {self.input} (max |r_ue| = "
                f"{self.max_abs_r:.2f}, p = {format_p(self.p_adjusted, '.2g')} after Bonferroni): {what}")

    def to_dict(self) -> dict:
        return {"experiment": self.experiment, "output": self.output, "input": self.input,
                "max_abs_r": self.max_abs_r, "p_adjusted": self.p_adjusted, "connected": self.connected}


@dataclass(frozen=True)
class NominalDiagnosis:
    """:func:`diagnose`'s findings, largest first."""

    misfits: tuple[Misfit, ...]
    inputs_followed: tuple[InputFollowed, ...]

    def sentences(self, top: int = 3) -> list[str]:
        """Plain statements for the report: the records and outputs that carry 90 % of the cost (at most ``top``),
        then the ``top`` strongest input findings, inputs the model has no path from first."""
        out, covered = [], 0.0
        for m in self.misfits[:top]:
            if covered >= 0.9:
                break
            covered += m.cost_share
            worse = (f"; its free run is no better than the record's own mean (MSE {m.mse:.4g} vs {m.mse_of_mean:.4g})"
                     if m.mse >= m.mse_of_mean else "")
            out.append(f"{m.output} of {m.experiment} carries {100 * m.cost_share:.0f} % of the training cost{worse}")
        out += [f.sentence() for f in self.inputs_followed[:top]]
        return out

    def to_dict(self) -> dict:
        return {"misfits": [m.to_dict() for m in self.misfits],
                "inputs_followed": [f.to_dict() for f in self.inputs_followed]}


def input_paths(model: Model) -> dict[str, set[str]]:
    """Per output, the inputs it depends on through the model's equations (Jacobian sparsity of the ODE, the
    algebraic equations and the output map, closed over the states and algebraic variables)."""
    nodes = list(model.state_names) + list(model.algebraic_names)
    rhs = ca.vertcat(model.ode, model.alg) if model.alg.numel() else model.ode
    xz = ca.vertcat(model.x, model.z) if model.z.numel() else model.x
    inputs = list(model.input_names)

    def edges(expr, wrt) -> list[set[int]]:
        if expr.numel() == 0 or wrt.numel() == 0:
            return [set() for _ in range(expr.numel())]
        sp = ca.jacobian(expr, wrt).sparsity()
        out = [set() for _ in range(expr.numel())]
        for r, c in zip(*sp.get_triplet()):
            out[r].add(c)
        return out

    dep_x, dep_u = edges(rhs, xz), edges(rhs, model.u)
    nx = len(model.state_names)
    if len(nodes) > nx:  # the algebraic equations solve jointly: every algebraic variable depends on all of them
        ax, au = set().union(*dep_x[nx:]), set().union(*dep_u[nx:])
        dep_x[nx:] = [set(ax) for _ in dep_x[nx:]]
        dep_u[nx:] = [set(au) for _ in dep_u[nx:]]
    reach = [set(dep_u[i]) for i in range(len(nodes))]
    changed = True
    while changed:
        changed = False
        for i in range(len(nodes)):
            new = set().union(*(reach[j] for j in dep_x[i])) - reach[i] if dep_x[i] else set()
            if new:
                reach[i] |= new
                changed = True
    out_x, out_u = edges(model.y, xz), edges(model.y, model.u)
    return {o: {inputs[k] for k in out_u[i] | set().union(*(reach[j] for j in out_x[i]))}
            for i, o in enumerate(model.output_names)}


def diagnose(evaluation: SplitEvaluation | None, tests: Mapping[str, Any], sigma: Mapping[str, float],
             alpha: float = ALPHA, model: Model | None = None) -> NominalDiagnosis | None:
    """Where the stopped nominal fit cannot follow its training data (None without finite training free runs).

    ``tests`` are the residual tests of the training free runs (keys ``experiment/output``,
    :func:`~trms_id.discovery.evaluation.run_residual_tests`); their cross-correlation p-values are corrected over
    every (record, output, input) tested. With ``model``, each finding says whether the model has a path from that
    input to that output (:func:`input_paths`); findings without one come first.
    """
    if evaluation is None:
        return None
    recs = evaluation.records.get("train", {})
    parts = []
    for name, rec in recs.items():
        for j, o in enumerate(rec["outputs"]):
            e = np.asarray(rec["y"][:, j] - rec["y_sim"][:, j], dtype=float)
            if not np.all(np.isfinite(e)):
                continue
            y = np.asarray(rec["y"][:, j], dtype=float)
            s = float(sigma.get(o, 1.0)) or 1.0
            parts.append((name, o, float(np.sum(e ** 2)) / s ** 2, float(np.mean(e ** 2)),
                          float(np.mean((y - np.mean(y)) ** 2))))
    total = sum(p[2] for p in parts)
    if not parts or not total > 0:
        return None
    misfits = tuple(sorted((Misfit(n, o, c / total, m, m0) for n, o, c, m, m0 in parts),
                           key=lambda m: -m.cost_share))
    paths = input_paths(model) if model is not None else None
    ps = [(key, inp, p, t) for key, t in tests.items() for inp, p in t.xcorr_p.items()
          if p is not None and math.isfinite(p)]
    m = max(len(ps), 1)
    followed = []
    for key, inp, p, t in ps:
        if p * m < alpha:
            exp, _, out = key.rpartition("/")
            connected = paths is None or inp in paths.get(out, set())
            followed.append(InputFollowed(exp, out, inp, float(np.max(np.abs(t.xcorr[inp]))), min(1.0, p * m),
                                          connected))
    followed.sort(key=lambda f: (f.connected, f.p_adjusted, -f.max_abs_r))
    return NominalDiagnosis(misfits, tuple(followed))
