"""What the head cameras saw in a reaching run: the left and right images
re-rendered from the logged plant state at a few instants (the start, the
approach, the switch to the final approach, the grasp, the end), with the
tracker's detections drawn on them, as a PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from handwalk.systems.visual_servo import CLOSING, FINAL  # noqa: E402
from handwalk.util.atomic import save_figure  # noqa: E402


def view_times(phase_t: np.ndarray, phase: np.ndarray, end_s: float) -> list[tuple[str, float]]:
    """The instants shown: labelled start, mid-approach, final approach
    (its first sample), grasp (its first sample) and end (s); those the run
    never reached are left out."""
    times = [("start", 0.1)]
    final = np.nonzero(phase >= FINAL)[0]
    grasp = np.nonzero(phase >= CLOSING)[0]
    approach_end = phase_t[final[0]] if final.size else end_s
    times.append(("approach", 0.5 * approach_end))
    if final.size:
        times.append(("final approach", float(phase_t[final[0]])))
    if grasp.size:
        times.append(("grasp", float(phase_t[grasp[0]])))
    times.append(("end", end_s))
    return times


def plot_camera_views(built, context, path: Path) -> Path:
    """Renders both head cameras at :func:`view_times` from the logged state
    and draws the tracker's hand (cyan) and target (yellow) detections, with
    each triangulated marker's depth."""
    diagram, plant = built.diagram, built.robot.plant
    tracker = built.systems["stereo_tracker"]
    cameras = [diagram.GetSubsystemByName(name) for name in ("left_camera", "right_camera")]
    state = built.logs["state"].FindLog(context)
    phase = built.logs["reach_phase"].FindLog(context)
    t_state, x = state.sample_times(), state.data().T
    scratch = context.Clone()
    pctx = plant.GetMyMutableContextFromRoot(scratch)
    times = view_times(phase.sample_times(), phase.data()[0], float(t_state[-1]))
    fig, axes = plt.subplots(len(times), 2, figsize=(8, 3.1 * len(times)), squeeze=False)
    for row, (label, t) in enumerate(times):
        i = int(np.argmin(np.abs(t_state - t)))
        plant.SetPositions(pctx, x[i, :plant.num_positions()])
        images = [np.asarray(c.color_image_output_port().Eval(c.GetMyContextFromRoot(scratch)).data)[..., :3]
                  for c in cameras]
        q_enc = built.systems["sensors"].encoder_model.joint_positions_at(t_state[i : i + 1], x[i : i + 1])[0]
        hand, target, _ = tracker.perceive(images[0], images[1], q_enc)
        for col, image in enumerate(images):
            ax = axes[row][col]
            ax.imshow(image)
            for point, colour, name in ((hand, "cyan", "hand"), (target, "yellow", "target")):
                if point is None:
                    continue
                blob = point.left if col == 0 else point.right
                ax.plot(blob.u, blob.v, "+", color=colour, ms=14, mew=2)
                ax.annotate(f"{name} {point.p_LM[2]:.2f} m", (blob.u, blob.v), (blob.u + 8, blob.v - 8),
                            color=colour, fontsize=7)
            ax.set_title(f"t = {t:.2f} s, {label}: {'left' if col == 0 else 'right'}", fontsize=8)
            ax.set_axis_off()
    fig.tight_layout()
    try:
        return save_figure(path, fig)
    finally:
        plt.close(fig)
