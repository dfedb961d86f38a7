"""`semmap synth` configuration: every key with its default and meaning, and the named presets.

docs/synth.md holds keys_table() (a test keeps them equal); `semmap synth --set help=1` prints the keys.
"""

from __future__ import annotations

from pipelines.io.config import Param, Range

POSE_MODELS = ("exact", "amcl-like", "drifting")
DETECTORS = ("clean", "realistic", "harsh", "none")

SPEC: dict[str, Param] = {
    "seed": Param(0, "random seed of the layout, trajectory and every noise source"),
    "layout": Param("", "layout file to render (docs/layout-format.md); empty: a procedural layout"),
    # layout
    "building": Param(
        "home",
        "what to build: home or office (a partition of rooms_min–rooms_max rooms), or home-large "
        "(a 150–210 m² home of 13–15 rooms composed from zones; ignores the room count and size keys)",
        ("home", "office", "home-large"),
    ),
    "rooms_min": Param(3, "fewest rooms (2 to 8)"),
    "rooms_max": Param(4, "most rooms (2 to 8)"),
    "corridor": Param(False, "split off a corridor strip first; every other room opens onto it"),
    "free_angle_fraction": Param(0.33, "share of walls at free (non-right) angles: 0 Manhattan, 1 all free"),
    "room_area_m2": Param(16.0, "mean floor area per room (m²)"),
    "room_min_width": Param(2.2, "narrowest room allowed (m)"),
    "ceiling_height": Param([2.5, 2.8], "range of the ceiling (and wall) height (m)"),
    "exterior_thickness": Param([0.2, 0.3], "range of exterior wall thickness (m)"),
    "interior_thickness": Param([0.08, 0.15], "range of interior wall thickness (m)"),
    "door_width": Param([0.85, 1.0], "range of door (open passage) width (m)"),
    "extra_door_probability": Param(
        0.3, "chance that two adjacent rooms get a door beyond the spanning tree"
    ),
    "window_probability": Param(
        0.6, "chance that an exterior wall gets a window (a hole; depth sees through)"
    ),
    "ood_rate": Param(1.0, "keep rate (0 to 1) of furniture rows outside the COCO label set"),
    "distractor_fraction": Param(
        0.1, "objects added per room from other rooms' tables (share of its objects)"
    ),
    # camera and trajectory
    "width": Param(640, "image width (px); intrinsics are the Kinect's (fx=fy=525 at 640×480) scaled"),
    "height": Param(480, "image height (px)"),
    "fps": Param(5.0, "frame rate along the trajectory (frames/s) when frames = 0"),
    "frames": Param(0, "number of frames spread evenly over the whole trajectory (0: use fps)"),
    "speed": Param(0.35, "robot speed along its path (m/s)"),
    "spin_rate_deg": Param(40.0, "turn rate when rotating in place (deg/s)"),
    "spin_probability": Param(
        0.7, "chance of a 360° turn in place at a room's viewpoint (always in the first)"
    ),
    "camera_height": Param(1.1, "camera height above the floor (m, 0.8 to 1.5)"),
    "camera_forward": Param(
        0.1, "camera offset ahead of the robot's centre (m): the lever arm of yaw errors"
    ),
    "camera_pitch_deg": Param(-5.0, "mean camera tilt (deg, negative looks down)"),
    "tilt_deg": Param(
        15.0, "amplitude of the slow tilt sweep about camera_pitch_deg (deg): floor and ceiling in view"
    ),
    "sweep_deg": Param(35.0, "amplitude of the pan sweeps that look at the walls while driving (deg)"),
    "robot_radius": Param(0.25, "robot radius (m): the path keeps this far from walls and furniture"),
    # sensor
    "depth_noise": Param(True, "Kinect-like depth errors (noise ∝ z², disparity quantization, dropouts)"),
    "depth_min_m": Param(0.45, "nearest valid depth (m)"),
    "depth_max_m": Param(5.0, "farthest valid depth (m)"),
    "depth_sigma_m": Param(0.0012, "axial noise at 0.4 m (m); grows as 0.0019·(z − 0.4)² beyond"),
    "disparity_step": Param(0.125, "disparity quantization step (px, Kinect: 1/8)"),
    "edge_dropout": Param(0.5, "chance a pixel at a depth discontinuity is invalid"),
    "grazing_deg": Param(78.0, "incidence angle beyond which depth drops out (deg)"),
    "speckle_dropout": Param(0.002, "chance any pixel is invalid"),
    # poses
    "poses": Param("amcl-like", "pose quality: exact, amcl-like or drifting", POSE_MODELS),
    "amcl_sigma_xy": Param(0.05, "AMCL position standard deviation (m, per axis, typical)"),
    "amcl_sigma_yaw_deg": Param(2.0, "AMCL heading standard deviation (deg, typical)"),
    "amcl_correlation_s": Param(2.0, "time constant of the AMCL error (s): errors are smooth, not white"),
    "drift_xy_per_sqrt_s": Param(0.01, "drifting: position random walk (m/√s, per axis)"),
    "drift_yaw_deg_per_sqrt_s": Param(0.3, "drifting: heading random walk (deg/√s)"),
    "tilt_sigma_deg": Param(0.3, "camera roll/pitch error of the mount (deg); keeps the 6×6 invertible"),
    "z_sigma_m": Param(0.005, "camera height error (m); keeps the 6×6 invertible"),
    # detector, sessions, output
    "detector": Param("realistic", "simulated detector preset (none: no detections.parquet)", DETECTORS),
    "sessions": Param(1, "1: OUT is the scan; 2: OUT/session1 and OUT/session2 (objects changed)", (1, 2)),
    "change": Param(0.2, "share of objects moved, removed or added between the two sessions"),
    "texture_size": Param(
        1024,
        "side of the periodic surface texture (texels of 1 cm, a power of 2): 4096 repeats its pattern "
        "across surfaces far less (visual localization), at ~0.3 GB and a few seconds more per session",
    ),
    "distinct_faces": Param(
        False, "each side of a wall or box gets its own texture offset (false: both sides look the same)"
    ),
    "appearance_seed": Param(
        -1,
        "seed of surface colours and texture offsets; -1: each session's own seed (repainted), "
        "≥ 0: this seed in every session (the same look: re-localization across sessions)",
    ),
    "gt_points_per_m2": Param(150.0, "density of gt/instances.ply surface samples (objects get ≥ 200 each)"),
    "world_offset_m": Param(
        [0.0, 0.0],
        "world frame: x, y (m) added after the turn by world_yaw_deg; poses, covariances and gt/ are "
        "written in it, the images do not change",
        bounds=Range(-1e4, 1e4),
    ),
    "world_yaw_deg": Param(
        0.0,
        "world frame: turn (deg) about z of the layout's frame before world_offset_m",
        bounds=Range(-360, 360),
    ),
}

_HOME = {"building": "home", "corridor": False}
_LARGE = {"building": "home-large", "corridor": False, "exterior_thickness": [0.2, 0.35]}
PRESETS: dict[str, dict] = {
    "home3": {**_HOME, "rooms_min": 3, "rooms_max": 4, "free_angle_fraction": 0.33},
    "home-manhattan": {**_HOME, "rooms_min": 3, "rooms_max": 5, "free_angle_fraction": 0.0},
    "home-free": {**_HOME, "rooms_min": 3, "rooms_max": 5, "free_angle_fraction": 1.0},
    "office8": {
        "building": "office",
        "rooms_min": 8,
        "rooms_max": 8,
        "corridor": True,
        "free_angle_fraction": 0.15,
        "room_area_m2": 14.0,
    },
    "home-large": {**_LARGE, "free_angle_fraction": 0.0},
    "home-large-free": {**_LARGE, "free_angle_fraction": 1.0},
    "home-large-corridor": {**_LARGE, "corridor": True, "free_angle_fraction": 0.33},
    "tiny": {
        **_HOME,
        "rooms_min": 2,
        "rooms_max": 2,
        "room_area_m2": 11.0,
        "free_angle_fraction": 0.33,
        "width": 160,
        "height": 120,
        "fps": 2.0,
        "spin_probability": 0.0,
    },
}
DEFAULT_PRESET = "home3"


def _toml(value: object) -> str:
    """A default as it is written in a TOML file or after --set."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    return str(value).replace("'", '"')


def keys_table() -> str:
    """The Markdown table of every key: name, default, choices and meaning (docs/synth.md)."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for key, p in SPEC.items():
        choices = f" ({', '.join(map(str, p.choices))})" if p.choices else ""
        doc = p.doc.replace("|", r"\|")
        rows.append(f"| `{key}` | `{_toml(p.default)}` | {doc}{choices} |")
    return "\n".join(rows) + "\n"
