"""Every importer end to end on a tiny dataset written in that format's exact layout.

The scene: a camera walking at 1.2 m over an infinite floor (z = 0 of a z-up world), yawing as it
goes and pitched 15° down, so every depth image sees the floor. Each dataset stores it in a tilted
world (R_TILT), as real datasets do, and the importer must bring it back to z-up.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner, Result
from scipy.spatial.transform import Rotation

from pipelines.core.camera import PinholeCamera
from pipelines.core.se3 import invert_T, make_T, so3_exp, transform_points
from pipelines.io.scan_reader import Scan
from semmap_cli.main import cli

CAM = PinholeCamera(160, 120, 125.0, 125.0, 79.5, 59.5)
R_TILT = so3_exp([0.3, -0.2, 0.1])  # dataset world from z-up world
UP_SRC = R_TILT @ np.array([0.0, 0.0, 1.0])
_R_BASE = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # camera looking along +y, upright
_PITCH = so3_exp([-np.radians(15.0), 0.0, 0.0])  # about the camera x axis: look down
YAW_RATE = 2.0  # rad/s
RNG = np.random.default_rng(7)


def pose_zup(t: float) -> np.ndarray:
    """The camera at time t (s) in the z-up world: walking along x at 0.5 m/s, yawing at YAW_RATE."""
    return make_T(so3_exp([0.0, 0.0, YAW_RATE * t]) @ _R_BASE @ _PITCH, [0.5 * t, 0.0, 1.2])


def to_source(T_zup: np.ndarray) -> np.ndarray:
    """The same pose in the dataset's tilted world."""
    return make_T(R_TILT, np.zeros(3)) @ T_zup


def floor_depth(cam: PinholeCamera, T_zup: np.ndarray, max_depth: float = 6.0) -> np.ndarray:
    """Z-depth (m) of the floor plane z = 0 seen by a camera with pose T_zup; 0 where it is not seen."""
    dirs = cam.rays() @ T_zup[:3, :3].T  # world directions of z = 1 rays
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -T_zup[2, 3] / dirs[..., 2]
    return np.where((s > 0) & (s < max_depth), s, 0.0).astype(np.float32)


def write_depth_png(path: Path, depth_m: np.ndarray, scale: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), np.rint(depth_m * scale).astype(np.uint16))


def write_rgb(path: Path, width: int = CAM.width, height: int = CAM.height) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), RNG.integers(0, 255, (height, width, 3), dtype=np.uint8))


def write_matrix(path: Path, M: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, M, fmt="%.12f")


def semmap(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def import_ok(*args: str | Path) -> tuple[Scan, dict]:
    """Run `semmap import ... --json`, check it succeeded, and open the scan."""
    result = semmap("import", *args, "--json")
    assert result.exit_code == 0, result.output
    return Scan.open(Path(args[2])), json.loads(result.stdout)


def R_zup(scan: Scan) -> np.ndarray:
    return np.asarray(scan.meta.source["R_zup_from_source"]).reshape(3, 3)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def assert_poses(scan: Scan, expected_source: list[np.ndarray], atol: float = 1e-9) -> None:
    """Stored poses are the dataset's poses rotated by the recorded z-up rotation."""
    R = make_T(R_zup(scan), np.zeros(3))
    assert len(scan) == len(expected_source)
    for T, T_src in zip(scan.poses, expected_source, strict=True):
        np.testing.assert_allclose(T, R @ T_src, atol=atol)


def assert_floor_is_z_up(scan: Scan, max_deg: float = 0.5) -> None:
    """The recorded rotation takes the true floor normal to +z, and the imported depth agrees."""
    assert angle_deg(R_zup(scan) @ UP_SRC, np.array([0.0, 0.0, 1.0])) < max_deg
    f = scan.load_frame(len(scan) // 2)
    pts, _ = scan.camera.depth_to_points(f.depth, stride=2)
    world = transform_points(f.T_world_cam, pts)
    centred = world - world.mean(axis=0)
    normal = np.linalg.svd(centred, full_matrices=False)[2][2]
    assert angle_deg(np.abs(normal), np.array([0.0, 0.0, 1.0])) < max_deg
    assert np.ptp(world[:, 2]) < 0.05  # the floor is one flat level


# --- TUM -------------------------------------------------------------------------------------------

T0 = 1341847980.0
N_TUM = 20
GT_RATE = 20.0
GT_HOLE = (0.35, 0.55)  # no ground truth strictly inside: a 0.2 s gap
NO_DEPTH = 5  # this rgb frame's depth image is missing from depth.txt


def _tum_dataset(root: Path, *, depth: bool = True) -> Path:
    """rgb at 30 Hz from T0; ground truth at 20 Hz from T0 + 0.05 with a hole; depth jittered by ±5 ms."""
    t_rgb = [round(T0 + i / 30.0, 6) for i in range(N_TUM)]
    lines = ["# color images", "# timestamp filename"]
    for t in t_rgb:
        write_rgb(root / "rgb" / f"{t:.6f}.png")
        lines.append(f"{t:.6f} rgb/{t:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(lines) + "\n")
    if depth:
        lines = ["# depth maps"]
        for i, t in enumerate(t_rgb):
            if i == NO_DEPTH:
                continue
            td = round(t + (0.004 if i % 2 else -0.006), 6)
            write_depth_png(root / "depth" / f"{td:.6f}.png", floor_depth(CAM, pose_zup(t - T0)), 5000.0)
            lines.append(f"{td:.6f} depth/{td:.6f}.png")
        (root / "depth.txt").write_text("\n".join(lines) + "\n")
    gt = ["# ground truth trajectory", "# timestamp tx ty tz qx qy qz qw"]
    for k in range(int(0.9 * GT_RATE)):
        rel = 0.05 + k / GT_RATE
        if GT_HOLE[0] + 1e-6 < rel < GT_HOLE[1] - 1e-6:
            continue
        T = to_source(pose_zup(rel))
        q = Rotation.from_matrix(T[:3, :3]).as_quat() * (-1 if k % 2 else 1)  # q and −q: same rotation
        gt.append(f"{T0 + rel:.4f} " + " ".join(f"{x:.12f}" for x in (*T[:3, 3], *q)))
    (root / "groundtruth.txt").write_text("\n".join(gt) + "\n")
    return root


def _tum_expected(root: Path, depth: bool) -> tuple[list[float], dict[str, int]]:
    """Which rgb frames survive, computed directly from the files (plain loops, no searchsorted)."""
    rgb = [float(ln.split()[0]) for ln in (root / "rgb.txt").read_text().splitlines() if ln[0] != "#"]
    gt = [float(ln.split()[0]) for ln in (root / "groundtruth.txt").read_text().splitlines() if ln[0] != "#"]
    dts = []
    if depth:
        dts = [float(ln.split()[0]) for ln in (root / "depth.txt").read_text().splitlines() if ln[0] != "#"]
    kept, dropped = [], {"no_depth": 0, "outside": 0, "gap": 0}
    for t in rgb:
        if depth and min(abs(t - d) for d in dts) > 0.02:
            dropped["no_depth"] += 1
        elif not gt[0] <= t <= gt[-1]:
            dropped["outside"] += 1
        elif min(g for g in gt if g >= t) - max(g for g in gt if g <= t) > 0.1:
            dropped["gap"] += 1
        else:
            kept.append(t)
    return kept, dropped


def test_tum_association_interpolation_and_z_up(tmp_path: Path) -> None:
    src = _tum_dataset(tmp_path / "rgbd_dataset_freiburg3_synthetic")
    kept, dropped = _tum_expected(src, depth=True)
    assert dropped == {"no_depth": 1, "outside": 2, "gap": 6}  # the fixture does what it says
    scan, out = import_ok(
        "tum",
        src,
        tmp_path / "out",
        "--set",
        "fx=125",
        "--set",
        "fy=125",
        "--set",
        "cx=79.5",
        "--set",
        "cy=59.5",
    )
    assert out["frames"] == len(kept) == len(scan)
    np.testing.assert_allclose(scan.timestamps, kept, atol=1e-6)
    s = scan.meta.source
    assert (s["dropped_no_depth"], s["dropped_outside_groundtruth"], s["dropped_groundtruth_gap"]) == (
        1,
        2,
        6,
    )
    assert s["rgb_frames"] == N_TUM and s["up_method"] == "dominant horizontal plane"
    # The motion is a rotation about one fixed axis at a constant rate and a constant velocity, so
    # slerp + linear interpolation between any two samples reproduce it exactly.
    assert_poses(scan, [to_source(pose_zup(t - T0)) for t in kept], atol=2e-6)
    assert_floor_is_z_up(scan)
    # Each kept frame got the depth image taken at its own time (nearest within 20 ms).
    for i in range(len(scan)):
        f = scan.load_frame(i)
        expected = floor_depth(CAM, pose_zup(scan.timestamps[i] - T0))
        ok = (expected > 0) & (f.depth > 0)
        assert ok.mean() > 0.4
        np.testing.assert_allclose(f.depth[ok], expected[ok], atol=2e-4)


def test_tum_rgb_only_uses_the_folder_calibration_and_the_camera_prior(tmp_path: Path) -> None:
    src = _tum_dataset(tmp_path / "rgbd_dataset_freiburg1_rgbonly", depth=False)
    kept, _ = _tum_expected(src, depth=False)
    scan, out = import_ok("tum", src, tmp_path / "out", "--link")
    assert len(scan) == len(kept) == N_TUM - 8 and not scan.has_depth
    cam = scan.camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.depth_scale) == (517.3, 516.5, 318.6, 255.3, 5000.0)
    assert scan.meta.source["calibration"] == "freiburg1"
    assert out["up_method"].startswith("camera up prior")
    # Without depth, up is the mean of the cameras' −y axes (they are pitched 15° down, so it is
    # about 14° off the floor normal here).
    prior = -sum(to_source(pose_zup(t - T0))[:3, 1] for t in kept)
    np.testing.assert_allclose(R_zup(scan) @ (prior / np.linalg.norm(prior)), [0, 0, 1], atol=1e-6)
    assert all((scan.root / p).is_symlink() for p in scan.rgb_paths)


# --- 7-Scenes --------------------------------------------------------------------------------------

K_DEPTH = PinholeCamera(160, 120, 146.25, 146.25, 80.0, 60.0, 1000.0)  # 585 / 4: a quarter-size Kinect
K_COLOUR = PinholeCamera(160, 120, 132.0, 132.0, 80.0, 60.0, 1000.0)  # 528 / 4
T_COLOUR_DEPTH = make_T(so3_exp(np.radians([0.5, -0.3, 0.2])), [-0.024, -0.006, 0.003])
ROTVEC_DEG = np.degrees(Rotation.from_matrix(T_COLOUR_DEPTH[:3, :3]).as_rotvec())
CALIBRATION = [
    f"depth_to_colour_t={T_COLOUR_DEPTH[:3, 3].tolist()}",
    f"depth_to_colour_rotvec_deg={ROTVEC_DEG.tolist()}",
    "colour_fx=132.0",
    "colour_fy=132.0",
    "colour_cx=80.0",
    "colour_cy=60.0",
]


def _sets(items: list[str]) -> list[str]:
    return [a for item in items for a in ("--set", item)]


def _seven_scenes_seq(folder: Path, n: int, t_offset: float, colour_ext: str = "png") -> list[np.ndarray]:
    """One sequence; returns the ground-truth (depth camera) poses in the dataset world."""
    poses = []
    for i in range(n):
        T_depth = pose_zup(t_offset + i / 10.0)
        write_rgb(folder / f"frame-{i:06d}.color.{colour_ext}")
        depth = floor_depth(K_DEPTH, T_depth)
        depth[:5] = 65535 / 1000.0  # the 65535 "invalid" code must not become 65.5 m
        write_depth_png(folder / f"frame-{i:06d}.depth.png", depth, 1000.0)
        poses.append(to_source(T_depth))
        # 7-Scenes rotations are not exactly orthonormal: scale them by 1 + 1e-4.
        write_matrix(folder / f"frame-{i:06d}.pose.txt", poses[-1] @ np.diag([1.0001, 1.0001, 1.0001, 1.0]))
    return poses


def _flat_seven_scenes(root: Path, n: int = 6) -> list[np.ndarray]:
    poses = _seven_scenes_seq(root, n, 0.0, colour_ext="jpg")
    write_matrix(root / "camera-intrinsics.txt", K_DEPTH.K)
    write_matrix(root / "gravity-direction.txt", -UP_SRC.reshape(3, 1))
    return poses


def test_seven_scenes_flat_registration_colour_poses_and_gravity(tmp_path: Path) -> None:
    src = tmp_path / "kitchen"
    depth_poses = _flat_seven_scenes(src)
    scan, out = import_ok("7scenes", src, tmp_path / "out", *_sets(CALIBRATION), "--set", "up_from=gravity")
    assert len(scan) == 6 and scan.has_depth
    cam = scan.camera
    assert (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) == (160, 120, 132.0, 132.0, 80.0, 60.0)
    # Gravity is exact: the recorded rotation takes −g to +z, whatever the depth says.
    assert out["up_method"] == "gravity vector (gravity-direction.txt)"
    np.testing.assert_allclose(R_zup(scan) @ UP_SRC, [0, 0, 1], atol=1e-9)
    # The ground truth is the depth camera's: the scan holds the colour camera's poses.
    assert 0.9e-4 < out["so3_max_correction"] < 1.1e-4
    T_depth_colour = invert_T(T_COLOUR_DEPTH)
    # (1e-5: the source rotations, 1 + 1e-4 too long, also scale the 2.5 cm offset by 1e-4.)
    assert_poses(scan, [T @ T_depth_colour for T in depth_poses], atol=1e-5)
    offset = scan.poses[0][:3, 3] - R_zup(scan) @ depth_poses[0][:3, 3]
    assert 0.024 < np.linalg.norm(offset) < 0.026  # the 2.5 cm baseline
    # Registered depth is the floor as the colour camera sees it, to within one pixel's footprint
    # (the z-buffer keeps the nearest point landing on a pixel, not the surface at its centre) plus
    # the millimetre steps of the PNG. Without the extrinsic, or with it inverted, most pixels fail.
    for i in range(len(scan)):
        f = scan.load_frame(i)
        expected = floor_depth(K_COLOUR, pose_zup(i / 10.0) @ T_depth_colour)
        gv, gu = np.gradient(expected)
        footprint = np.abs(gv) + np.abs(gu) + 1e-3
        ok = (f.depth > 0) & (expected > 0) & (np.roll(expected, 1, 0) > 0) & (np.roll(expected, -1, 0) > 0)
        assert ok.sum() > 0.4 * ok.size
        assert np.mean(np.abs(f.depth - expected)[ok] <= footprint[ok]) > 0.99
        assert f.depth.max() < 7.0  # no 65535 code survived
    assert_floor_is_z_up(scan)


def test_seven_scenes_sequences_in_order_and_floor_without_gravity(tmp_path: Path) -> None:
    scene = tmp_path / "scene"
    poses = _seven_scenes_seq(scene / "seq-01", 3, 0.0) + _seven_scenes_seq(scene / "seq-02", 4, 1.0)
    calib = [*CALIBRATION, "depth_fx=146.25", "depth_fy=146.25", "depth_cx=80.0", "depth_cy=60.0"]
    scan, out = import_ok("7scenes", scene, tmp_path / "all", *_sets(calib))
    assert scan.frame_ids.tolist() == list(range(7))
    assert np.all(np.diff(scan.timestamps) > 0)
    assert [s["folder"] for s in scan.meta.source["sequences"]] == ["seq-01", "seq-02"]
    assert out["up_method"] == "dominant horizontal plane"
    assert_poses(scan, [T @ invert_T(T_COLOUR_DEPTH) for T in poses], atol=1e-5)
    assert_floor_is_z_up(scan)
    only, _ = import_ok("7scenes", scene, tmp_path / "two", *_sets([*calib, 'sequences=["seq-02"]']))
    assert len(only) == 4


def test_seven_scenes_missing_pose_file_is_a_broken_frame(tmp_path: Path) -> None:
    src = tmp_path / "kitchen"
    _flat_seven_scenes(src, n=5)
    (src / "frame-000003.pose.txt").unlink()
    (src / "frame-000001.depth.png").unlink()
    result = semmap("import", "7scenes", src, tmp_path / "out", *_sets(CALIBRATION), "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["skipped"] == 2
    assert f"{src / 'frame-000003.pose.txt'}: missing pose file" in result.stderr
    assert f"{src / 'frame-000001.depth.png'}: missing" in result.stderr
    assert Scan.open(tmp_path / "out").frame_ids.tolist() == [0, 2, 4]
    strict = semmap("import", "7scenes", src, tmp_path / "strict", *_sets(CALIBRATION), "--strict")
    assert strict.exit_code == 2  # poses are checked before images: the pose file is the first problem
    assert f"error: {src / 'frame-000003.pose.txt'}: missing pose file" in strict.stderr
    assert not (tmp_path / "strict").exists()


def test_seven_scenes_common_options(tmp_path: Path) -> None:
    """--stride, --max-frames, --link and --pose-sigma."""
    src = tmp_path / "kitchen"
    _flat_seven_scenes(src, n=9)
    dst = tmp_path / "out"
    scan, _ = import_ok(
        "7scenes", src, dst, *_sets(CALIBRATION), "--stride", "2", "--max-frames", "3", "--link",
        "--pose-sigma", "0.02,1.0",
    )  # fmt: skip
    assert scan.frame_ids.tolist() == [0, 2, 4]
    for rel in scan.rgb_paths:  # colour needs no conversion: linked to the source
        assert (dst / rel).is_symlink() and (dst / rel).resolve().parent == src.resolve()
    for rel in scan.depth_paths:  # registered depth is written
        assert not (dst / rel).is_symlink()
    expected_cov = np.diag([0.02**2] * 3 + [np.radians(1.0) ** 2] * 3)
    for cov in scan.pose_covs:
        np.testing.assert_allclose(cov, expected_cov, atol=1e-15)


def test_seven_scenes_without_registration_keeps_the_depth_camera(tmp_path: Path) -> None:
    src = tmp_path / "kitchen"
    depth_poses = _flat_seven_scenes(src, n=4)
    scan, _ = import_ok("7scenes", src, tmp_path / "out", "--set", "register_depth=false")
    assert (scan.camera.fx, scan.camera.cx) == (146.25, 80.0)  # from camera-intrinsics.txt
    assert_poses(scan, depth_poses, atol=1e-9)
    f = scan.load_frame(1)
    expected = floor_depth(K_DEPTH, pose_zup(0.1))
    expected[:5] = 0
    np.testing.assert_allclose(f.depth, expected, atol=6e-4)


# --- ScanNet ---------------------------------------------------------------------------------------


def test_scannet_numeric_order_resized_colour_and_inf_pose(tmp_path: Path) -> None:
    src = tmp_path / "scene0000_00"
    write_matrix(src / "intrinsic" / "intrinsic_depth.txt", make_T(CAM.K, np.zeros(3)))
    write_matrix(src / "intrinsic" / "intrinsic_color.txt", make_T(2 * CAM.K, np.zeros(3)))
    poses = {}
    for i in range(12):
        write_rgb(src / "color" / f"{i}.jpg", 2 * CAM.width, 2 * CAM.height)
        write_depth_png(src / "depth" / f"{i}.png", floor_depth(CAM, pose_zup(i / 10.0)), 1000.0)
        poses[i] = to_source(pose_zup(i / 10.0))
        write_matrix(src / "pose" / f"{i}.txt", np.full((4, 4), -np.inf) if i == 7 else poses[i])
    result = semmap("import", "scannet", src, tmp_path / "out", "--json")
    assert result.exit_code == 0, result.output
    assert f"skipping frame 7: {src / 'pose' / '7.txt'}: pose has NaN or infinite values" in result.stderr
    scan = Scan.open(tmp_path / "out")
    keep = [i for i in range(12) if i != 7]
    assert scan.frame_ids.tolist() == keep  # 0, 1, 2, ..., 10, 11: not 0, 1, 10, 11, 2
    assert (scan.camera.width, scan.camera.height, scan.camera.fx, scan.camera.cx) == (160, 120, 125.0, 79.5)
    assert scan.load_frame(0).rgb.shape == (120, 160, 3)
    assert_poses(scan, [poses[i] for i in keep], atol=1e-9)
    assert_floor_is_z_up(scan)


# --- Replica ---------------------------------------------------------------------------------------


def test_replica_defaults_and_trajectory(tmp_path: Path) -> None:
    src = tmp_path / "room0"
    cam = PinholeCamera(1200, 680, 600.0, 600.0, 599.5, 339.5)
    poses = [to_source(pose_zup(i / 5.0)) for i in range(5)]
    for i in range(5):
        write_rgb(src / "results" / f"frame{i:06d}.jpg", cam.width, cam.height)
        write_depth_png(src / "results" / f"depth{i:06d}.png", floor_depth(cam, pose_zup(i / 5.0)), 6553.5)
    np.savetxt(src / "traj.txt", np.stack([T.reshape(16) for T in poses]), fmt="%.12f")
    scan, _ = import_ok("replica", src, tmp_path / "out", "--link")
    assert len(scan) == 5 and scan.camera == PinholeCamera(1200, 680, 600.0, 600.0, 599.5, 339.5, 6553.5)
    assert_poses(scan, poses, atol=1e-9)
    assert all((scan.root / p).is_symlink() for p in scan.depth_paths)
    assert_floor_is_z_up(scan)


# --- COLMAP ----------------------------------------------------------------------------------------


def _colmap_model(
    root: Path, model_dir: str, camera_line: str = "1 PINHOLE 160 120 125 125 79.5 59.5"
) -> dict:
    """A text model: image ids in another order than names, floor points; returns name → T_world_cam."""
    (root / model_dir).mkdir(parents=True)
    (root / model_dir / "cameras.txt").write_text(f"# cameras\n{camera_line}\n")
    expected, lines = {}, ["# images"]
    for image_id, name in ((3, "a.jpg"), (1, "b.jpg"), (2, "c.jpg")):
        T = to_source(pose_zup(0.3 * image_id))
        expected[name] = T
        cam_from_world = invert_T(T)
        qx, qy, qz, qw = Rotation.from_matrix(cam_from_world[:3, :3]).as_quat()
        t = cam_from_world[:3, 3]
        lines += [f"{image_id} {qw} {qx} {qy} {qz} {t[0]} {t[1]} {t[2]} 1 {name}", ""]
        write_rgb(root / "images" / name)
    (root / model_dir / "images.txt").write_text("\n".join(lines) + "\n")
    xy = RNG.uniform(-3, 3, (3000, 2))
    floor = np.column_stack([xy, np.zeros(len(xy))]) @ R_TILT.T
    pts = [f"{k + 1} {x} {y} {z} 128 128 128 0.5" for k, (x, y, z) in enumerate(floor)]
    (root / model_dir / "points3D.txt").write_text("# points\n" + "\n".join(pts) + "\n")
    return expected


def test_colmap_text_model_poses_in_name_order(tmp_path: Path) -> None:
    src = tmp_path / "project"
    expected = _colmap_model(src, "sparse/0")
    scan, out = import_ok("colmap", src, tmp_path / "out", "--link")
    assert scan.frame_ids.tolist() == [3, 1, 2] and scan.timestamps.tolist() == [0.0, 1.0, 2.0]
    assert not scan.has_depth
    assert (scan.camera.width, scan.camera.height, scan.camera.fx, scan.camera.cy) == (160, 120, 125.0, 59.5)
    assert_poses(scan, [expected[n] for n in ("a.jpg", "b.jpg", "c.jpg")], atol=1e-6)
    assert out["up_method"] == "dominant horizontal plane"  # from the model's 3D points
    assert angle_deg(R_zup(scan) @ UP_SRC, np.array([0.0, 0.0, 1.0])) < 0.5
    assert scan.meta.source["model"] == "sparse/0"


def test_colmap_binary_model(tmp_path: Path) -> None:
    import pycolmap

    src = tmp_path / "project"
    expected = _colmap_model(src, "text")
    (src / "sparse").mkdir()
    pycolmap.Reconstruction(str(src / "text")).write_binary(str(src / "sparse"))
    scan, _ = import_ok("colmap", src, tmp_path / "out")
    assert scan.meta.source["model"] == "sparse"
    assert_poses(scan, [expected[n] for n in ("a.jpg", "b.jpg", "c.jpg")], atol=1e-6)


@pytest.mark.parametrize(
    ("camera_line", "problem"),
    [
        (
            "1 OPENCV 160 120 125 125 79.5 59.5 0.1 0.01 0 0",
            "camera model OPENCV has lens distortion; undistort",
        ),
        (
            "1 PINHOLE 160 120 125 125 79.5 59.5\n2 PINHOLE 160 120 125 125 79.5 59.5",
            "2 cameras; only single",
        ),
    ],
    ids=["distorted", "two-cameras"],
)
def test_colmap_unsupported_cameras_are_bad_input(tmp_path: Path, camera_line: str, problem: str) -> None:
    src = tmp_path / "project"
    _colmap_model(src, "sparse/0", camera_line)
    result = semmap("import", "colmap", src, tmp_path / "out")
    assert result.exit_code == 2
    assert f"error: {src / 'sparse' / '0' / 'cameras.txt'}: {problem}" in result.stderr
    assert not (tmp_path / "out").exists()
