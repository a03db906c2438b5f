"""Noise-augmented data collection (PvP Section III-C).

The place trajectory starts at the clearance pose and ends at the target. Perturbing the
first ``fraction`` (75 % in the paper) of its poses widens the states the demonstrations
cover, so the policy learns to recover from drift, while the last poses, where the object
enters the rack slot or touches the coaster, stay exact: the final placement must still be
a valid one, or the demonstration would teach the policy to miss.

Translation: ``t + dt`` with ``dt ~ N(0, sigma_t)`` per axis. Rotation vector ``theta * e``:
``(theta + N(0, sigma_theta)) * normalize(e + N(0, sigma_e) per component)``. The paper writes
``sigma_e`` = 0.5 cm for the unitless axis; we take it as 0.005.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pvp import se3
from pvp.errors import ArrayError, ConfigError

# Below this angle (radians) the rotation axis is undefined and any unit axis will do.
_MIN_ANGLE = 1e-9


def _check_nonneg(name: str, value: float, unit: str, upper: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ConfigError(f"{name} must be a number in [0, {upper}] {unit}, got {value!r}")
    if not (math.isfinite(value) and 0.0 <= value <= upper):
        raise ConfigError(f"{name} must be in [0, {upper}] {unit}, got {value}")


@dataclass(frozen=True)
class NoiseConfig:
    """Standard deviations of the pose noise and the share of poses it touches.

    Attributes:
        sigma_t: Translation noise per axis, metres, in [0, 0.1].
        sigma_theta_deg: Rotation-angle noise, degrees, in [0, 30].
        sigma_e: Noise per component of the unit rotation axis (unitless), in [0, 1].
        fraction: Share of the place poses perturbed, counted from the clearance pose, in
            [0, 1].
    """

    sigma_t: float = 0.005
    sigma_theta_deg: float = 0.5
    sigma_e: float = 0.005
    fraction: float = 0.75

    def __post_init__(self) -> None:
        _check_nonneg("sigma_t", self.sigma_t, "m", 0.1)
        _check_nonneg("sigma_theta_deg", self.sigma_theta_deg, "degrees", 30.0)
        _check_nonneg("sigma_e", self.sigma_e, "(unitless)", 1.0)
        _check_nonneg("fraction", self.fraction, "(share of poses)", 1.0)

    @property
    def sigma_theta(self) -> float:
        """Rotation-angle noise in radians."""
        return math.radians(self.sigma_theta_deg)


def num_perturbed(num_poses: int, cfg: NoiseConfig) -> int:
    """How many leading poses of a ``num_poses`` trajectory get noise: floor(fraction * K)."""
    # The small slack keeps 0.75 * 4 = 3 from rounding down through float error.
    return min(num_poses, math.floor(cfg.fraction * num_poses + 1e-9))


def _perturb_rotation(r: np.ndarray, rng: np.random.Generator, cfg: NoiseConfig) -> np.ndarray:
    rv = se3.matrix_to_rotvec(r)
    theta = float(np.linalg.norm(rv))
    axis = rv / theta if theta > _MIN_ANGLE else np.array([1.0, 0.0, 0.0])
    new_theta = theta + rng.normal(0.0, cfg.sigma_theta)
    new_axis = axis + rng.normal(0.0, cfg.sigma_e, size=3)
    norm = float(np.linalg.norm(new_axis))
    if norm < _MIN_ANGLE:  # practically impossible for sane sigma_e; keep the old axis
        new_axis, norm = axis, 1.0
    return se3.rotvec_to_matrix(new_theta * new_axis / norm)


def augment_poses(poses: np.ndarray, rng: np.random.Generator, cfg: NoiseConfig) -> np.ndarray:
    """Perturb the leading poses of a place trajectory.

    Args:
        poses: Place poses (K, 4, 4), clearance pose first, target last. Not modified.
        rng: Source of the noise; the same seed gives the same output.
        cfg: Noise settings.

    Returns:
        A new array (K, 4, 4): the first ``floor(cfg.fraction * K)`` poses perturbed, the
        rest bit-identical copies of the input.
    """
    poses = np.asarray(poses, dtype=float)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ArrayError(f"poses must have shape (K, 4, 4), got {poses.shape}")
    out = poses.copy()
    for k in range(num_perturbed(poses.shape[0], cfg)):
        out[k, :3, 3] = poses[k, :3, 3] + rng.normal(0.0, cfg.sigma_t, size=3)
        out[k, :3, :3] = _perturb_rotation(poses[k, :3, :3], rng, cfg)
    return out
