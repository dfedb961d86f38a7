"""`semmap refine-poses` configuration: every key with its default and what it does (docs/poses.md)."""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, SHARE, Param, Range
from pipelines.io.frame_config import READ_CONFIG

CONFIG: dict[str, Param] = {
    # the frames' clouds
    "pixels_across": Param(
        80, "depth is sampled at a stride giving about this many pixels across the image", bounds=AT_LEAST_ONE
    ),
    "min_depth_m": Param(0.3, "nearest depth used (m)", bounds=NON_NEGATIVE),
    "max_depth_m": Param(5.0, "farthest depth used (m)", bounds=POSITIVE),
    "voxel_m": Param(
        0.05, "clouds are voxel-downsampled to this size (m) before registration", bounds=POSITIVE
    ),
    "normal_radius_m": Param(
        0.15, "radius of the normal estimation (m; point-to-plane ICP needs normals)", bounds=POSITIVE
    ),
    # which frames are registered to which
    "lags": Param(
        [1, 2, 3],
        "each frame is registered to the frames this many frames later (odometry)",
        bounds=AT_LEAST_ONE,
    ),
    "loop_radius_m": Param(
        1.0, "…and to later frames whose camera is this close (revisits, m)…", bounds=NON_NEGATIVE
    ),
    "loop_min_cos": Param(
        0.8, "…looking the same way (cosine of the angle between optical axes)…", bounds=Range(-1, 1)
    ),
    "loop_min_gap": Param(4, "…at least this many frames later…", bounds=AT_LEAST_ONE),
    "loop_max": Param(5, "…at most this many per frame, the nearest first", bounds=NON_NEGATIVE),
    # registration (Open3D point-to-plane ICP)
    "max_correspondence_m": Param(0.12, "ICP correspondence distance (m)", bounds=POSITIVE),
    "icp_iterations": Param(20, "ICP iterations", bounds=AT_LEAST_ONE),
    "min_fitness": Param(
        0.3, "a registration is kept when at least this share of points found a match", bounds=SHARE
    ),
    "max_rmse_m": Param(0.04, "…and their RMS distance is at most this (m)", bounds=POSITIVE),
    "point_sigma_m": Param(
        0.02, "depth noise per point: scales ICP's information matrix (m)", bounds=POSITIVE
    ),
    "floor_sigma": Param(
        [0.005, 0.2],
        "[m, deg] added to every registration's covariance (model errors ICP does not see); directions"
        " ICP cannot fix (along a corridor) keep about 1 m and 57°",
        bounds=NON_NEGATIVE,
    ),
    "gate_chi2": Param(
        22.5,
        "registrations that move a frame by more than this squared Mahalanobis distance under the given"
        " pose covariances are rejected (wrong convergence; χ² with 6 dof at 99.9 %)",
        bounds=POSITIVE,
    ),
    # priors
    "prior_correlation_s": Param(
        2.0,
        "correlation time of the localizer's error (s): neighbouring frames' poses are not independent"
        " evidence, so each prior covariance is inflated by 2 × this / the frame interval (at least 1)",
        bounds=NON_NEGATIVE,
    ),
    "pose_sigma": Param(
        [0.05, 2.0], "[m, deg] isotropic prior for scans without pose_cov", bounds=NON_NEGATIVE
    ),
    **READ_CONFIG,
}
PRESETS: dict[str, dict] = {"default": {}}
DEFAULT_PRESET = "default"
