"""Plots of a run, written as PNG files."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from handwalk.util.atomic import save_figure  # noqa: E402


def plot_hand_tracking(series: dict, scenario, path: Path, side: str | None = None) -> Path:
    """Commanded against actual hand position (x, y, z) over time, the actual
    one both from ground truth and from the encoders with dead reckoning
    (as in the paper's Fig. 5)."""
    sides = [side] if side else [s for s in ("r", "l") if s in scenario.hand_command.moving] or ["r"]
    fig, axes = plt.subplots(3, len(sides), figsize=(6.5 * len(sides), 7), sharex=True, squeeze=False)
    t = series["t"]
    for col, s in enumerate(sides):
        for k, axis in enumerate("xyz"):
            ax = axes[k][col]
            ax.plot(t, series["hand_cmd"][s][:, k] * 1e3, "k--", lw=1.2, label="commanded")
            ax.plot(t, series["hand_true"][s][:, k] * 1e3, "C0", lw=1.0, label="actual (ground truth)")
            ax.plot(t, series["hand_encoder"][s][:, k] * 1e3, "C1", lw=0.8, alpha=0.8,
                    label="from encoders + dead reckoning")
            ax.set_ylabel(f"{axis} [mm]")
            ax.grid(alpha=0.3)
        axes[0][col].set_title(f"{scenario.name}: {'right' if s == 'r' else 'left'} hand in world")
        axes[-1][col].set_xlabel("time [s]")
    axes[0][0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    try:
        return save_figure(path, fig)
    finally:
        plt.close(fig)
