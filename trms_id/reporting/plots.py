"""Headless figures: recorded vs simulated outputs and residuals (matplotlib Figure objects, no pyplot)."""

from __future__ import annotations

from typing import Mapping

import numpy as np
from matplotlib.figure import Figure


def data_label(meta: Mapping | None) -> str:
    """How a figure names a dataset's recorded outputs, from its provenance (``Dataset.meta``).

    ``"measured"`` only for recordings (the manifest loader sets ``kind: measured``); ``"synthetic data"``
    for simulated data (``make_synthetic`` records its ``generator`` and the declared truth); ``"data"``
    when the provenance says neither — a figure never calls simulated data measured.
    """
    meta = meta or {}
    if meta.get("kind") == "measured":
        return "measured"
    if meta.get("kind") == "synthetic" or "generator" in meta or "true_parameters" in meta:
        return "synthetic data"
    return "data"


def plot_fit(t: np.ndarray, measured: Mapping[str, np.ndarray], simulated: Mapping[str, np.ndarray],
             *, units: Mapping[str, str] | None = None, labels: Mapping[str, str] | None = None,
             title: str = "", data: str = "data") -> Figure:
    """Recorded vs free-run simulated output (top row) and the residual (bottom row), one column per output.

    ``data`` labels the recorded curve: :func:`data_label` of the dataset's provenance ("measured",
    "synthetic data", "data"). Building a ``Figure`` directly (not through pyplot) keeps plotting
    headless and free of global state.
    """
    names = [n for n in measured if n in simulated]
    units = units or {}
    labels = labels or {}
    fig = Figure(figsize=(5.0 * max(len(names), 1), 5.5), layout="constrained")
    axes = fig.subplots(2, max(len(names), 1), sharex=True, squeeze=False)
    for j, name in enumerate(names):
        ym, ys = np.asarray(measured[name]), np.asarray(simulated[name])
        ax = axes[0, j]
        ax.plot(t, ym, color="0.3", lw=1.0, label=data)
        ax.plot(t, ys, color="C1", lw=1.2, label="simulated (free run)")
        ax.set_ylabel(f"{labels.get(name, name)} [{units.get(name, '-')}]")
        ax.legend(loc="best", fontsize="small")
        ax.grid(alpha=0.3)
        axr = axes[1, j]
        axr.plot(t, ym - ys, color="C3", lw=0.8)
        axr.axhline(0.0, color="k", lw=0.5)
        axr.set_ylabel(f"residual [{units.get(name, '-')}]")
        axr.set_xlabel("t [s]")
        axr.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def plot_inputs(t: np.ndarray, inputs: Mapping[str, np.ndarray], *, units: Mapping[str, str] | None = None,
                title: str = "") -> Figure:
    """The input signals of one experiment, stacked."""
    units = units or {}
    fig = Figure(figsize=(8.0, 1.8 * max(len(inputs), 1) + 0.6), layout="constrained")
    axes = fig.subplots(max(len(inputs), 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, u) in zip(axes, inputs.items()):
        ax.step(t, u, where="post", lw=1.0)
        ax.set_ylabel(f"{name} [{units.get(name, '-')}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig
