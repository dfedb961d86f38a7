"""`semmap floorplan` configuration: every key with its default (the value that works on real data) and
what it does, and the named presets. docs/floorplan.md lists the same keys."""

from __future__ import annotations

from pipelines.io.config import AT_LEAST_ONE, NON_NEGATIVE, POSITIVE, SHARE, Param, Range
from pipelines.io.frame_config import READ_CONFIG

CONFIG: dict[str, Param] = {
    # wall pixels (issue item 1)
    "sample_width": Param(
        160,
        "depth is sampled on a grid about this many samples wide (stride = image width // it; 4 at 640×480)",
        bounds=AT_LEAST_ONE,
    ),
    "min_depth_m": Param(0.3, "nearest depth used (m)", bounds=NON_NEGATIVE),
    "max_depth_m": Param(
        4.5, "farthest depth used (m): beyond it Kinect-class noise swamps wall planes", bounds=POSITIVE
    ),
    "normal_smooth": Param(
        3, "box filter (samples) over the point grid before differencing for normals", bounds=AT_LEAST_ONE
    ),
    "horizontal_tol_deg": Param(
        12.0,
        "a point is a wall candidate when its normal is this close to horizontal",
        bounds=Range(0, 90, lo_open=True),
    ),
    "wall_mask": Param(
        "auto",
        "auto: use the `wall` stuff masks of detections.parquet when present; off: geometry only",
        ("auto", "off"),
    ),
    # per-frame patches (item 2)
    "azimuth_bin_deg": Param(
        2.0, "azimuth histogram bin of the per-frame clustering (deg, circular)", bounds=POSITIVE
    ),
    "azimuth_window_deg": Param(
        8.0, "points within this azimuth of a histogram peak join its cluster (deg)", bounds=POSITIVE
    ),
    "offset_bin_m": Param(0.02, "offset histogram bin within one azimuth cluster (m)", bounds=POSITIVE),
    "inlier_m": Param(0.05, "point-to-plane distance of a patch's inliers (m)", bounds=POSITIVE),
    "min_patch_fraction": Param(
        0.006, "fewest inlier samples of a patch, as a share of the frame's samples", bounds=SHARE
    ),
    "min_patch_width_m": Param(0.4, "narrowest patch along the wall (geometry only; m)", bounds=NON_NEGATIVE),
    "min_patch_height_m": Param(
        0.8, "lowest patch (geometry only; m): furniture sides are shorter", bounds=NON_NEGATIVE
    ),
    "mask_min_width_m": Param(
        0.25, "narrowest patch when a wall mask selects the pixels (m)", bounds=NON_NEGATIVE
    ),
    "mask_min_height_m": Param(
        0.3, "lowest patch when a wall mask selects the pixels (m)", bounds=NON_NEGATIVE
    ),
    "split_gap_m": Param(
        0.5, "a gap this wide along a patch splits it into two patches (m)", bounds=POSITIVE
    ),
    "jamb_min_width_m": Param(
        0.08,
        "narrowest piece of a split patch kept as a door jamb: beside a gap of door width (`split_gap_m` to"
        " `bridge_gap_m`) that the frame sees through (m)",
        bounds=NON_NEGATIVE,
    ),
    "vertical_tol_deg": Param(
        3.0,
        "patches whose fitted normal is further from horizontal are rejected",
        bounds=Range(0, 90, lo_open=True),
    ),
    # uncertainty (item 3)
    "pose_uncertainty": Param(
        True, "propagate the 6×6 pose covariance into the patches (false: exact poses)"
    ),
    "weighting": Param(
        "covariance",
        "covariance: fuse by information; equal: every observation weighs the same",
        ("covariance", "equal"),
    ),
    "pose_errors": Param(
        "auto",
        "how pose errors of two frames relate, for the association gate: stationary (a localizer against a"
        " map, AMCL-like: independent), accumulating (odometry that drifts: they share the earlier error),"
        " auto (accumulating when the trajectory's pose covariance only grows, ≥ 4× over the scan)",
        ("auto", "stationary", "accumulating"),
    ),
    "pose_sigma": Param(
        [0.02, 1.0], "[m, deg] isotropic pose noise for frames without pose_cov", bounds=NON_NEGATIVE
    ),
    "fit_sigma_floor_m": Param(
        0.004,
        "floor on the point-to-plane noise of a fit (m): depth errors are spatially correlated",
        bounds=NON_NEGATIVE,
    ),
    "depth_step_per_m2": Param(
        0.0,
        "depth quantization step of a disparity sensor, Δz = k·z² (1/m; ≈ 0.0029 for a Kinect v1); the"
        " fit noise adds Δ²/12, Δ the larger of it and the stored step 1/depth_scale (0: stored step only)",
        bounds=NON_NEGATIVE,
    ),
    "max_sigma_azimuth_deg": Param(
        8.0, "observations with a larger azimuth std are dropped (deg)", bounds=POSITIVE
    ),
    "max_sigma_offset_m": Param(
        0.3,
        "observations whose wall position at the patch's own centre has a larger std are dropped (m;"
        " measured there, not from the world origin)",
        bounds=POSITIVE,
    ),
    "pose_correlation_s": Param(
        4.0,
        "pose errors are treated as fully correlated within this time and independent across it (s; 0:"
        " every frame independent, the original Sigma-FP fusion)",
        bounds=NON_NEGATIVE,
    ),
    # association and fusion (item 4)
    "gate_chi2": Param(16.27, "Mahalanobis gate of a patch against a wall (χ²₃, 99.9 %)", bounds=POSITIVE),
    "bin_azimuth_deg": Param(15.0, "azimuth bin of the wall index (deg, wraps around)", bounds=POSITIVE),
    "index_cell_m": Param(
        1.0,
        "xy cell of the wall index (m): a patch is compared with the faces indexed in the cells next to it",
        bounds=POSITIVE,
    ),
    "overlap_gap_m": Param(
        0.6, "a patch joins a wall only if they overlap or leave at most this gap (m)", bounds=NON_NEGATIVE
    ),
    "min_observations": Param(
        3,
        "faces seen in fewer frames are walls only between two walls (refine.bounded_glimpses)",
        bounds=AT_LEAST_ONE,
    ),
    "min_wall_area_m2": Param(
        0.3, "faces seen over less wall (extent along it × height) are dropped (m²)", bounds=NON_NEGATIVE
    ),
    "max_wall_sigma_m": Param(
        0.15,
        "faces whose offset std where they were seen, from their fits alone (pose errors left out), is larger"
        " are dropped (m)",
        bounds=POSITIVE,
    ),
    # thickness (item 5)
    "thickness_min_m": Param(
        0.04, "thinnest wall paired from two antiparallel faces (m)", bounds=NON_NEGATIVE
    ),
    "thickness_max_m": Param(0.45, "thickest wall paired from two antiparallel faces (m)", bounds=POSITIVE),
    "parallel_tol_deg": Param(
        5.0,
        "faces or walls this close in direction count as parallel (deg)",
        bounds=Range(0, 90, lo_open=True),
    ),
    "default_thickness_m": Param(
        0.15, "thickness of walls seen from one side only (flagged unobserved)", bounds=POSITIVE
    ),
    # openings (item 6)
    "opening_cell_m": Param(0.05, "cell of the per-wall opening grid (m)", bounds=POSITIVE),
    "opening_margin_m": Param(
        0.15, "depth this far behind a wall plane counts as seen through it (m)", bounds=NON_NEGATIVE
    ),
    "opening_pose_sigmas": Param(
        2.0,
        "depth counts as seen through a wall only beyond opening_margin_m plus this many σ of where the"
        " point lies across it (the frame's pose error at the point's range, the wall's offset σ)",
        bounds=NON_NEGATIVE,
    ),
    "opening_max_incidence_deg": Param(
        70.0, "invalid depth counts as a hole only at smaller incidence (deg)", bounds=Range(0, 90)
    ),
    "opening_hole_ratio": Param(0.6, "share of see-through votes that makes a cell a hole", bounds=SHARE),
    "opening_min_votes": Param(3, "fewest votes of a cell to decide it", bounds=AT_LEAST_ONE),
    "opening_reach_m": Param(
        1.2,
        "votes are cast this far beyond a face's seen ends (a door splits a face in two; m)",
        bounds=NON_NEGATIVE,
    ),
    "opening_min_width_m": Param(0.4, "narrowest opening (m)", bounds=NON_NEGATIVE),
    "opening_min_height_m": Param(0.4, "lowest opening (m)", bounds=NON_NEGATIVE),
    "door_floor_k": Param(
        3.0,
        "an opening whose bottom lies within this many σ of the floor (σ: the floor height's spread and the"
        " grid cell) and that shows free space at floor level is a door (extended to it), else a window",
        bounds=POSITIVE,
    ),
    "door_free_height_m": Param(
        0.5,
        "depth seen through an opening beyond its wall at most this high above the floor is free space at"
        " floor level (the next room's floor or things on it; m)",
        bounds=POSITIVE,
    ),
    "level_band_m": Param(
        0.1,
        "depth seen this close to the floor or ceiling height casts no surface vote (it is the floor"
        " behind a doorway as often as the wall)",
        bounds=POSITIVE,
    ),
    # refinement (item 7)
    "merge_offset_m": Param(
        0.08, "parallel centrelines closer than this are one wall (m)", bounds=NON_NEGATIVE
    ),
    "merge_sigmas": Param(
        2.0,
        "... or closer than this many σ of their offsets' difference (each centreline's σ: its face's"
        " offset σ and half its thickness's σ)",
        bounds=NON_NEGATIVE,
    ),
    "bridge_gap_m": Param(
        1.3,
        "collinear centrelines with a gap up to this wide are one wall (doorways; m)",
        bounds=NON_NEGATIVE,
    ),
    "snap_m": Param(
        0.5, "an endpoint moves to a wall–wall intersection at most this far back (m)", bounds=NON_NEGATIVE
    ),
    "corner_patch_margin_m": Param(
        0.2,
        "a glimpse whose middle lies within half its length plus this of the corner its two bounding walls"
        " make straddles that corner: no wall (m)",
        bounds=NON_NEGATIVE,
    ),
    "glimpse_full_height_tol_m": Param(
        0.3,
        "a glimpse seen to within this of floor and ceiling runs full height and may end on another such"
        " glimpse (a bay's front between its sides; m)",
        bounds=NON_NEGATIVE,
    ),
    "extend_m": Param(
        1.5, "an endpoint extends to a wall–wall intersection at most this far (m)", bounds=NON_NEGATIVE
    ),
    "min_wall_length_m": Param(0.25, "shorter wall pieces are dropped (m)", bounds=NON_NEGATIVE),
    "min_room_area_m2": Param(
        0.5,
        "smaller polygons of the wall graph are not rooms (closets and pantries are; m²)",
        bounds=NON_NEGATIVE,
    ),
    "min_room_width_m": Param(
        0.4,
        "a room holds a disc this wide: slivers between walls or inside a wall's thickness do not (m)",
        bounds=NON_NEGATIVE,
    ),
    "min_room_wall_share": Param(
        0.5,
        "share of a room's perimeter on wall pieces, the rest on graph-only connectors (evidence that"
        " observed walls bound it)",
        bounds=SHARE,
    ),
    "room_bridge_m": Param(
        3.0,
        "the room graph (not the walls) closes a free wall end to a collinear wall or to the wall its line"
        " runs into within this gap, and to another wall's end within `snap_m` (m)",
        bounds=NON_NEGATIVE,
    ),
    **READ_CONFIG,
}

PRESETS: dict[str, dict] = {
    "default": {},
    "fast": {"sample_width": 80},
    "fine": {"sample_width": 320},
    # ablations (benchmarks/bench_floorplan.py)
    "exact-poses": {"pose_uncertainty": False},
    "equal-weights": {"weighting": "equal"},
    "independent-frames": {"pose_correlation_s": 0.0},
}
