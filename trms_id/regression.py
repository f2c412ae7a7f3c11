"""Regression of identified parameters: golden results as JSON, and the comparison of a new fit against them."""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from .reporting.run_folder import jsonable

GOLDEN_FORMAT = "trms-id-golden-2"
OLD_FORMATS = ("trms-id-golden-1",)  # one flat, loose tolerance; read with the defaults below

SAME_PLATFORM_TOLERANCE = {
    # The same code, libraries and machine type repeat a fit bit for bit (measured: 0.00σ on every reference
    # fit); these allowances only absorb the last digits of a converged solve (threaded map reductions).
    "n_sigma": 1e-3,  # a parameter may move this many of its own standard errors ...
    "rel": 1e-6,  # ... plus this fraction of its value
    "mse_rel": 1e-6,  # an MSE may grow by this fraction
}
CROSS_PLATFORM_TOLERANCE = {
    # Another OS, CPU or CasADi / NumPy build changes the floating-point path; a solve to tol 1e-8 then
    # still lands far inside its statistical uncertainty. A stated allowance (not measured across
    # platforms here): a shift of a quarter standard error, or an MSE 2 % larger, is a regression.
    "n_sigma": 0.25,
    "rel": 1e-5,
    "mse_rel": 0.02,
}
PLATFORM_KEYS = ("system", "machine", "python", "numpy", "casadi")


def platform_fingerprint() -> dict[str, str]:
    """What must be equal for a refit to repeat a golden fit to the last digits: OS, CPU type, library versions."""
    import platform

    import casadi
    import numpy

    return {"system": platform.system(), "machine": platform.machine(),
            "python": ".".join(platform.python_version_tuple()[:2]), "numpy": numpy.__version__,
            "casadi": casadi.__version__}


def _tolerances(golden: Mapping) -> tuple[dict, dict]:
    """(same-platform, cross-platform) tolerances of a golden record (its own, over the defaults)."""
    if golden.get("format") in OLD_FORMATS:
        return dict(SAME_PLATFORM_TOLERANCE), dict(CROSS_PLATFORM_TOLERANCE)
    tol = golden.get("tolerance", {}) or {}
    return ({**SAME_PLATFORM_TOLERANCE, **tol.get("same_platform", {})},
            {**CROSS_PLATFORM_TOLERANCE, **tol.get("cross_platform", {})})


@dataclass(frozen=True)
class ParameterCheck:
    name: str
    golden: float
    new: float
    sigma: float | None
    tolerance: float
    unit: str = ""

    @property
    def moved_sigma(self) -> float | None:
        if self.sigma is None or not self.sigma > 0:
            return None
        return abs(self.new - self.golden) / self.sigma

    @property
    def failed(self) -> bool:
        return not abs(self.new - self.golden) <= self.tolerance


@dataclass(frozen=True)
class MseCheck:
    split: str
    output: str
    golden: float
    new: float
    limit: float

    @property
    def failed(self) -> bool:
        return not self.new <= self.limit


@dataclass(frozen=True)
class RegressionReport:
    """Outcome of comparing one fit with its golden file."""

    name: str
    parameters: tuple[ParameterCheck, ...]
    mse: tuple[MseCheck, ...]
    problems: tuple[str, ...] = field(default_factory=tuple)  # structural: missing parameters, solver failure
    basis: str = ""  # which tolerance applied (same- or cross-platform) and why

    @property
    def failed_parameters(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.parameters if c.failed)

    @property
    def passed(self) -> bool:
        return not self.problems and not self.failed_parameters and not any(c.failed for c in self.mse)

    def to_dict(self) -> dict:
        return jsonable({"name": self.name, "passed": self.passed, "basis": self.basis,
                         "parameters": [{**c.__dict__, "moved_sigma": c.moved_sigma, "failed": c.failed}
                                        for c in self.parameters],
                         "mse": [{**m.__dict__, "failed": m.failed} for m in self.mse],
                         "problems": list(self.problems)})

    def table(self) -> str:
        """Readable table: parameter, golden, new, σ, how many σ it moved, verdict."""
        head = f"{'parameter':<14} {'golden':>13} {'new':>13} {'sigma':>11} {'moved':>9}  verdict"
        lines = [f"regression check: {self.name}"] + ([f"({self.basis})"] if self.basis else []) + [head, "-" * len(head)]
        for c in self.parameters:
            moved = c.moved_sigma
            lines.append(f"{c.name:<14} {c.golden:>13.6g} {c.new:>13.6g} "
                         f"{(f'{c.sigma:.3g}' if c.sigma is not None else '–'):>11} "
                         f"{(f'{moved:.3g}σ' if moved is not None else '–'):>9}  "
                         f"{'REGRESSED' if c.failed else 'ok'}")
        if self.mse:
            lines.append("")
            lines.append(f"{'split/output':<28} {'golden MSE':>12} {'new MSE':>12} {'limit':>12}  verdict")
            for m in self.mse:
                lines.append(f"{m.split + '/' + m.output:<28} {m.golden:>12.4g} {m.new:>12.4g} {m.limit:>12.4g}  "
                             f"{'REGRESSED' if m.failed else 'ok'}")
        for p in self.problems:
            lines.append(f"problem: {p}")
        lines.append(f"=> {'PASS' if self.passed else 'FAIL'}")
        return "\n".join(lines)


def golden_from_result(name: str, config: str, result_doc: Mapping, tolerance: Mapping | None = None,
                       platform: Mapping[str, str] | None = None) -> dict:
    """The golden record of a fit: free parameters with standard errors, the MSE table, the platform
    that produced them and the two tolerances (JSON-safe).

    ``tolerance`` may override ``same_platform`` and ``cross_platform`` entries; a tolerance in the
    old flat format (``n_sigma``/``rel_floor``) is dropped. ``platform`` defaults to this one.
    """
    params = {r["name"]: {"value": r["value"], "stderr": r.get("stderr"), "unit": r.get("unit", "")}
              for r in result_doc["parameters"] if r.get("free")}
    tol = tolerance if isinstance(tolerance, Mapping) else {}
    return jsonable({
        "format": GOLDEN_FORMAT,
        "name": name,
        "config": config,
        "model": result_doc.get("model"),
        "platform": dict(platform) if platform is not None else platform_fingerprint(),
        "parameters": params,
        "mse": result_doc.get("mse", {}),
        "tolerance": {"same_platform": {**SAME_PLATFORM_TOLERANCE, **(tol.get("same_platform") or {})},
                      "cross_platform": {**CROSS_PLATFORM_TOLERANCE, **(tol.get("cross_platform") or {})}},
    })


def compare_to_golden(golden: Mapping, result_doc: Mapping, platform: Mapping[str, str] | None = None
                      ) -> RegressionReport:
    """Check a fit (``result.json`` content) against a golden record.

    The same-platform tolerance applies when ``platform`` (default: this one) equals the golden
    record's on every key of :data:`PLATFORM_KEYS`; otherwise (or for a record without a platform)
    the cross-platform tolerance. The report says which applied and why.
    """
    same_tol, cross_tol = _tolerances(golden)
    here = dict(platform) if platform is not None else platform_fingerprint()
    recorded = golden.get("platform") or {}
    differs = [k for k in PLATFORM_KEYS if recorded.get(k) != here.get(k)]
    tol = cross_tol if differs else same_tol
    if not recorded:
        basis = "cross-platform tolerance (the golden file records no platform)"
    elif differs:
        basis = ("cross-platform tolerance (" + ", ".join(f"{k} {recorded.get(k)} -> {here.get(k)}" for k in differs)
                 + ")")
    else:
        basis = "same-platform tolerance"
    basis += f": {tol['n_sigma']:g}σ + {tol['rel']:g}·|value| per parameter, MSE +{tol['mse_rel']:g}"
    new = {r["name"]: r for r in result_doc["parameters"]}
    problems = []
    if not result_doc.get("success", False):
        problems.append(f"solver did not converge ({result_doc.get('solver', {}).get('status')})")
    checks = []
    for name, g in golden["parameters"].items():
        if name not in new or new[name].get("value") is None:
            problems.append(f"parameter {name} missing from the new fit")
            continue
        sigma = g.get("stderr")
        sigma = float(sigma) if sigma is not None and math.isfinite(float(sigma)) else None
        gval = float(g["value"])
        allowed = tol["n_sigma"] * (sigma or 0.0) + tol["rel"] * abs(gval) + 1e-300
        checks.append(ParameterCheck(name, gval, float(new[name]["value"]), sigma, allowed, g.get("unit", "")))
    extra = sorted(n for n, r in new.items() if r.get("free") and n not in golden["parameters"])
    if extra:
        problems.append(f"new free parameter(s) not in the golden file: {', '.join(extra)}")
    mse_checks = []
    new_mse = result_doc.get("mse", {})
    for split, per in golden.get("mse", {}).items():
        for output, gval in per.items():
            if gval is None:
                continue
            nval = new_mse.get(split, {}).get(output)
            if nval is None:
                problems.append(f"MSE {split}/{output} missing from the new fit")
                continue
            mse_checks.append(MseCheck(split, output, float(gval), float(nval), float(gval) * (1 + tol["mse_rel"])))
    return RegressionReport(str(golden.get("name", "")), tuple(checks), tuple(mse_checks), tuple(problems), basis)


def write_golden(path: Path, golden: Mapping) -> str:
    """Write a golden file and return the unified diff against its previous content (empty if unchanged)."""
    text = json.dumps(golden, indent=2, ensure_ascii=False, sort_keys=False) + "\n"
    old = path.read_text(encoding="utf-8") if path.is_file() else ""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return "".join(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                        fromfile=f"{path} (old)", tofile=f"{path} (new)"))
