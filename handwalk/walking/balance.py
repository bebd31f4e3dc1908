"""Sensor-feedback balance law: torso position compliance (paper Sec. 4).

The paper gives no control law for its balance compensator, only what it may
change: the horizontal torso position. We use the *torso position compliance*
idea of Nagasaka, Inaba and Inoue (1999): the measured ZMP error and the
torso inclination drive a bounded, leaking horizontal offset Δp of the torso.

    d(Δp)/dt = −k_zmp · (p_zmp,meas − p_zmp,ref) − k_tilt · h · λ − Δp / τ

λ is the horizontal lean of the torso from the IMU (pitch, −roll), h the
torso height, τ the leak time that returns Δp to zero when the errors vanish,
and every component of Δp is clamped to ±``limit_m``. The law is static
balance in the limit: a robot whose centre of mass sits too far forward
presses its ZMP forward, and the torso moves back until the ZMP returns.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class ComplianceGains:
    """Gains of the torso position compliance.

    k_zmp: torso speed per metre of ZMP error (1/s).
    k_tilt: torso speed per metre of lean displacement h·λ (1/s).
    leak_time_s: time constant τ of the return to zero (s).
    limit_m: bound of each horizontal component of the offset (m).
    """

    k_zmp: float = 4.0
    k_tilt: float = 4.0
    leak_time_s: float = 2.0
    limit_m: float = 0.03

    def __post_init__(self):
        if self.leak_time_s <= 0.0 or self.limit_m < 0.0 or self.k_zmp < 0.0 or self.k_tilt < 0.0:
            raise ValueError(f"invalid compliance gains {self}")


def lean_of(R_WT: np.ndarray) -> np.ndarray:
    """Horizontal lean direction of the torso (rad, small-angle): the world
    x–y direction in which its z axis tips, i.e. (pitch, −roll)."""
    z = R_WT[:, 2]
    return np.array([z[0], z[1]])


def compliance_step(
    offset: np.ndarray,
    zmp_error: np.ndarray,
    lean: np.ndarray,
    torso_height: float,
    dt: float,
    gains: ComplianceGains,
) -> np.ndarray:
    """One explicit Euler step of the compliance law.

    offset: current Δp (x, y) in world (m). zmp_error: measured − reference
    ZMP (m). lean: from :func:`lean_of` (rad). Returns the new, clamped Δp.
    """
    rate = -gains.k_zmp * zmp_error - gains.k_tilt * torso_height * lean - offset / gains.leak_time_s
    return np.clip(offset + dt * rate, -gains.limit_m, gains.limit_m)
