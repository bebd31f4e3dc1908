"""The ZMP of the feet's F/T readings and the soles' poses: one compiled
kernel, shared by the ZMP sensor and the controllers' measured ZMP, and the
plate's own reading that both it and the feet's tare remove.

For each foot, with S its sensor frame (parallel to the sole frame F and
straight above Fo) and the plate below the sensor of mass m at p_SPcm:

1. the sensor carries the plate, so the ground's wrench on the foot is the
   reading minus the plate's weight, R_SW (0, 0, −m g) = −m g (r20, r21,
   r22) from the z row of R_WF, and its moment p_SPcm × that weight;
2. shifted to the sole origin Fo, d below So: τ_F = τ_S + p_FS × f;
3. in world about Wo: f_W = R_WF f, τ_W = R_WF τ_F + p_WF × f_W.

The summed wrench has no horizontal moment about the point p_WZ of the plane
z = h, with h the sole height weighted by the feet's normal forces; with
both soles in one horizontal plane, p_WZ is the force-weighted mean of the
feet's CoPs. Below ``min_normal_force`` in total (in the air) the ZMP is
undefined and the midpoint of the soles is returned.
"""

from __future__ import annotations

import numpy as np

from handwalk.constants import GRAVITY
from handwalk.util.jit import kernel

#: Columns of a foot's row in the ``geometry`` array: the sensor's height
#: above the sole (m), the plate's mass (kg) and its centre p_SPcm (m, in S).
GEOMETRY_COLUMNS = ("sensor_height", "plate_mass", "p_SPcm_x", "p_SPcm_y", "p_SPcm_z")


def geometry_array(feet) -> np.ndarray:
    """The ``geometry`` array (n, 5) of n foot sensors, each with
    ``sensor_height``, ``plate_mass`` and ``p_SPcm`` (a FootSensorGeometry)."""
    return np.array([[f.sensor_height, f.plate_mass, *f.p_SPcm] for f in feet], dtype=float)


@kernel
def plate_wrench_S(geometry, k, r20, r21, r22):
    """What foot k's sensor reads, [τ; f] in S (N·m; N), of the plate below
    it alone (a foot in the air at rest): its weight R_SW (0, 0, −m g) =
    −m g (r20, r21, r22), from the z row of the sole's R_WF (S parallel to
    F), and that weight's moment p_SPcm × f about So."""
    mg = geometry[k, 1] * GRAVITY
    g0, g1, g2 = -mg * r20, -mg * r21, -mg * r22
    c0, c1, c2 = geometry[k, 2], geometry[k, 3], geometry[k, 4]
    return c1 * g2 - c2 * g1, c2 * g0 - c0 * g2, c0 * g1 - c1 * g0, g0, g1, g2


@kernel
def zmp_of_feet(readings, poses, geometry, min_normal_force, p_WZ, normals, cops):
    """The ZMP (module docstring) of n feet, and each foot's own CoP.

    ``readings`` (n, 6): each foot sensor's [τ; f] about So, in S (N·m; N).
    ``poses`` (n, 12): each sole's X_WF, R_WF row-major then p_WF (m).
    ``geometry`` (n, 5): :data:`GEOMETRY_COLUMNS`.
    Writes p_WZ (3, m, world), ``normals`` (n, N: each foot's normal
    force along its sole normal, less the plate's weight) and ``cops``
    (n, 2, m: each foot's centre of pressure (x, y) in its sole frame F, on
    the sole plane: x = −τ_y / f_z, y = τ_x / f_z about Fo; (0, 0), the sole
    origin, for a foot whose normal force is under ``min_normal_force``);
    returns the total normal force (N, world z).
    """
    f_x = f_y = f_z = tau_x = tau_y = 0.0
    weight = weighted_height = 0.0
    n = readings.shape[0]
    for k in range(n):
        t0, t1, t2, f0, f1, f2 = readings[k, 0], readings[k, 1], readings[k, 2], readings[k, 3], readings[k, 4], readings[k, 5]
        r00, r01, r02 = poses[k, 0], poses[k, 1], poses[k, 2]
        r10, r11, r12 = poses[k, 3], poses[k, 4], poses[k, 5]
        r20, r21, r22 = poses[k, 6], poses[k, 7], poses[k, 8]
        p0, p1, p2 = poses[k, 9], poses[k, 10], poses[k, 11]
        # 1. The ground's wrench on the foot: the reading minus the plate's weight.
        w0, w1, w2, g0, g1, g2 = plate_wrench_S(geometry, k, r20, r21, r22)
        f0, f1, f2 = f0 - g0, f1 - g1, f2 - g2
        t0, t1, t2 = t0 - w0, t1 - w1, t2 - w2
        normals[k] = f2
        # 2. About Fo: p_FS × f = (-d f_y, d f_x, 0).
        d = geometry[k, 0]
        t0, t1 = t0 - d * f1, t1 + d * f0
        if f2 >= min_normal_force:
            cops[k, 0], cops[k, 1] = -t1 / f2, t0 / f2
        else:
            cops[k, 0], cops[k, 1] = 0.0, 0.0
        # 3. Rotated to world, moment about Wo.
        F0 = r00 * f0 + r01 * f1 + r02 * f2
        F1 = r10 * f0 + r11 * f1 + r12 * f2
        F2 = r20 * f0 + r21 * f1 + r22 * f2
        tau_x += r00 * t0 + r01 * t1 + r02 * t2 + p1 * F2 - p2 * F1
        tau_y += r10 * t0 + r11 * t1 + r12 * t2 + p2 * F0 - p0 * F2
        f_x, f_y, f_z = f_x + F0, f_y + F1, f_z + F2
        if F2 > 0.0:
            weight += F2
            weighted_height += F2 * p2
    if f_z < min_normal_force:
        for i in range(3):
            total = 0.0
            for k in range(n):
                total += poses[k, 9 + i]
            p_WZ[i] = total / n
        return f_z
    h = weighted_height / weight
    p_WZ[0] = (h * f_x - tau_y) / f_z
    p_WZ[1] = (tau_x + h * f_y) / f_z
    p_WZ[2] = h
    return f_z


def warm_up() -> None:
    """Compile (or load) this module's kernels."""
    poses = np.zeros((2, 12))
    poses[:, [0, 4, 8]] = 1.0
    readings = np.zeros((2, 6))
    readings[:, 5] = 300.0
    zmp_of_feet(readings, poses, np.ones((2, 5)), 10.0, np.empty(3), np.empty(2), np.empty((2, 2)))
    plate_wrench_S(np.ones((2, 5)), 0, 0.0, 0.0, 1.0)
