"""Numerical description of a hexapod: geometry and rigid bodies as arrays (no config models).

Conventions (docs/conventions.md): world frame z up, base joints in z = 0. Leg i is U-P-S:
cardan centre a_i on the base, ball joint centre b_i on the platform (platform frame). The stator
frame has z along the strut (from a_i towards the platform), x along the first cardan hinge
x0_i = normalise(e_z x u_home_i) when the cardan angles are 0, y = z x x. Body inertias are about
the body's COM, in the body's own frame (kg m^2). The equations and the symbols:
docs/machine-model.md, Geometry (the bodies: Rigid-body dynamics).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np



def joint_points(base_radius: float, base_pair_centres_deg: list[float], base_pair_spread_deg: float,
                 platform_radius: float, platform_pair_centres_deg: list[float],
                 platform_pair_spread_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Base points a (6, 3) in the world and platform points b (6, 3) in the platform frame, m,
    from the radii (m) and the pair centres and spreads (deg) of the two joint circles.

    Leg 2k joins base point (centre k + spread/2) to platform point (platform centre k - spread/2);
    leg 2k+1 joins base point (centre k+1 - spread/2) to platform point (platform centre k + spread/2).
    See docs/machine-model.md, Geometry.
    """
    half_b = 0.5 * base_pair_spread_deg
    half_p = 0.5 * platform_pair_spread_deg
    cb, cp = base_pair_centres_deg, platform_pair_centres_deg
    base_deg, plat_deg = [], []
    for k in range(3):
        base_deg += [cb[k] + half_b, cb[(k + 1) % 3] - half_b]
        plat_deg += [cp[k] - half_p, cp[k] + half_p]
    base_rad, plat_rad = np.radians(base_deg), np.radians(plat_deg)
    base = base_radius * np.stack([np.cos(base_rad), np.sin(base_rad), np.zeros(6)], axis=1)
    plat = platform_radius * np.stack([np.cos(plat_rad), np.sin(plat_rad), np.zeros(6)], axis=1)
    return base, plat


@dataclass(frozen=True)
class MachineModel:
    """Geometry and rigid-body parameters of one hexapod (SI units).

    Per-leg arrays have a leading axis of 6 so that the truth plant can carry a spread between legs.
    """

    base_points: np.ndarray  # (6, 3) m, world
    platform_points: np.ndarray  # (6, 3) m, platform frame
    cardan_axes: np.ndarray  # (6, 3) unit first-hinge axes x0, world
    home_directions: np.ndarray  # (6, 3) unit strut directions at the home pose, world
    home_pose: np.ndarray  # (6,) m and rad
    gravity: np.ndarray  # (3,) m/s^2, e.g. (0, 0, -9.81)
    platform_mass: float  # kg
    platform_com: np.ndarray  # (3,) m, platform frame
    platform_inertia: np.ndarray  # (3, 3) kg m^2 about the COM, platform frame
    stator_mass: np.ndarray  # (6,) kg
    stator_com: np.ndarray  # (6,) m from the cardan centre along the strut
    stator_inertia: np.ndarray  # (6, 3, 3) kg m^2 about the COM, stator frame
    slider_mass: np.ndarray  # (6,) kg
    slider_com: np.ndarray  # (6,) m back from the platform joint along the strut
    slider_inertia: np.ndarray  # (6, 3, 3) kg m^2 about the COM, stator frame
    viscous: np.ndarray  # (6,) N s/m actuator viscous friction
    coulomb: np.ndarray  # (6,) N actuator Coulomb friction

    def with_leg_spread(self, fraction: float, rng: np.random.Generator) -> "MachineModel":
        """Each leg's masses, COM offsets and inertia tensors scaled by factors in [1-f, 1+f].

        An inertia tensor is scaled as a whole, so it stays physical (docs/machine-model.md,
        Truth plant).
        """
        def spread(shape: tuple[int, ...]) -> np.ndarray:
            return 1.0 + rng.uniform(-fraction, fraction, size=shape)

        return replace(
            self,
            stator_mass=self.stator_mass * spread((6,)),
            stator_com=self.stator_com * spread((6,)),
            stator_inertia=self.stator_inertia * spread((6,))[:, None, None],
            slider_mass=self.slider_mass * spread((6,)),
            slider_com=self.slider_com * spread((6,)),
            slider_inertia=self.slider_inertia * spread((6,))[:, None, None],
        )


def cardan_axes(base_points: np.ndarray, platform_points: np.ndarray,
                home_pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-hinge axes x0_i = normalise(e_z x u_home_i) and home directions u_home_i, each (6, 3)."""
    from pkmctl.machine.kinematics import rotation_matrix

    rot = rotation_matrix(home_pose[None, 3:])[0]
    tips = home_pose[:3] + platform_points @ rot.T
    u_home = tips - base_points
    u_home /= np.linalg.norm(u_home, axis=1, keepdims=True)
    axes = np.cross(np.array([0.0, 0.0, 1.0]), u_home)
    return axes / np.linalg.norm(axes, axis=1, keepdims=True), u_home
