"""The PNG figures of the model-error report, drawn on :class:`matplotlib.figure.Figure` (no pyplot, no backend)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.design import Design
from rss6_pin.kinematics.poses import poses_from_coordinates
from rss6_pin.kinematics.position import gamma

from .bounds_search import SearchResult
from .error_bounds import Bounds
from .error_region import DOF
from .model_comparison import ErrorMap

#: Display names and SI -> display scale of the pose coordinates [dx, dy, dz, roll, pitch, yaw].
AXIS_LABELS = ("dx [mm]", "dy [mm]", "dz [mm]", "roll [deg]", "pitch [deg]", "yaw [deg]")
AXIS_SCALE = (1e3, 1e3, 1e3, 180.0 / math.pi, 180.0 / math.pi, 180.0 / math.pi)


def _png(draw: Callable, size: tuple[float, float]) -> bytes:
    """Render ``draw(figure)`` on a new figure of ``size`` inches to PNG bytes."""
    figure = new_figure(size)
    draw(figure)
    return png_bytes(figure)


def figure_bounds(result: SearchResult, design: Design) -> bytes:
    """F_i per joint and variant (left); every exact per-pose supremum of the search against Γ_i (right)."""
    bounds = result.bounds

    def draw(figure) -> None:
        ax_f, ax_g = figure.subplots(1, 2)
        width = 0.8 / len(bounds)
        joints = np.arange(1, DOF + 1)
        for v, b in enumerate(bounds):
            ax_f.bar(joints + (v - (len(bounds) - 1) / 2) * width, b.F_per_joint_nm, width, label=f"F, {b.variant}")
            ax_f.plot(joints + (v - (len(bounds) - 1) / 2) * width, b.sample_max_per_joint_nm, "k_", ms=12,
                      label="largest sampled value" if v == 0 else None)
        ax_f.set_xlabel("joint")
        ax_f.set_ylabel("Fᵢ = sup |Δfᵢ| [N·m]")
        ax_f.set_title("bounds per joint")
        ax_f.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
        evaluated = result.evaluated
        coords = np.array([s.coordinates for s in evaluated])
        gammas = gamma(design, *poses_from_coordinates(design, coords))                     # (K, 6)
        for v, b in enumerate(bounds):
            values = np.array([s.value_nm[v] for s in evaluated])                          # (K, 6)
            ax_g.loglog(gammas.ravel() * 1e6, values.ravel(), ".", color=f"C{v}", ms=4, label=b.variant)
        ax_g.axvline(bounds[0].region.gamma_margin_m2 * 1e6, color="k", ls=":", label="margin")
        ax_g.set_xlabel("Γᵢ of the leg [mm²]")
        ax_g.set_ylabel("exact sup over (ξ, ξ̇, m) of |Δfᵢ| [N·m]")
        ax_g.set_title("per-pose suprema vs distance to type I")
        ax_g.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    return _png(draw, (12.0, 4.5))


def figure_maps(maps: Sequence[ErrorMap], variants: Sequence[Bounds], quantity: str, label: str) -> bytes:
    """The ErrorMap field ``quantity`` (colour bar ``label``): one row per map, one column per variant."""

    def draw(figure) -> None:
        axes = figure.subplots(len(maps), len(variants), squeeze=False)
        for row, emap in enumerate(maps):
            a, b = emap.axes
            x, y = emap.grid[0] * AXIS_SCALE[a], emap.grid[1] * AXIS_SCALE[b]
            for col, bounds in enumerate(variants):
                ax = axes[row, col]
                data = getattr(emap, quantity)[col]
                data = np.where(np.abs(data) <= 1e-12 * max(np.nanmax(np.abs(data)), 1.0), 0.0, data)  # noise: 0
                top = float(np.nanmax(data)) if np.isfinite(data).any() else 1.0
                mesh = ax.pcolormesh(x, y, data, shading="nearest", cmap="viridis", vmin=0.0, vmax=max(top, 1e-9))
                figure.colorbar(mesh, ax=ax, label=label)
                ax.set_xlabel(AXIS_LABELS[a])
                ax.set_ylabel(AXIS_LABELS[b])
                ax.set_title(f"{bounds.variant} variant ({AXIS_LABELS[a].split()[0]}–{AXIS_LABELS[b].split()[0]} "
                             "slice; white: outside the region)", fontsize=9)
    return _png(draw, (5.2 * len(variants), 4.0 * len(maps)))


def figure_histograms(result: SearchResult) -> bytes:
    """Per joint, the distribution of Δf_i at the dense stage's random states, with ±F_i of each variant."""
    samples = result.samples

    def draw(figure) -> None:
        axes = figure.subplots(2, 3).ravel()
        for i, ax in enumerate(axes):
            reach = 1.05 * max(float(b.F_per_joint_nm[i]) for b in result.bounds)
            values = samples.delta_f_nm[:, :, i]
            bins = np.linspace(values.min(), values.max(), 81)  # fine bins over the data, the axis out to ±F_i
            for v, bounds in enumerate(result.bounds):
                data = samples.delta_f_nm[v, :, i]
                ax.hist(data, bins=bins, histtype="stepfilled", alpha=0.55, label=f"{bounds.variant}", color=f"C{v}")
                for sign in (-1, 1):
                    ax.axvline(sign * bounds.F_per_joint_nm[i], color=f"C{v}", ls="--", lw=1)
            ax.set_title(f"joint {i + 1}")
            ax.set_xlabel("Δfᵢ [N·m]")
            ax.set_ylabel("samples (log scale)")
            ax.set_yscale("log")
            ax.set_xlim(-reach, reach)
        figure.legend(*axes[0].get_legend_handles_labels(), title="dashed: ±Fᵢ", loc="outside right upper")
    return _png(draw, (12.0, 6.5))
