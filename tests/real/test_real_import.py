"""The importers on the real data of ../shared/data (used by path, never copied).

The 7-Scenes kitchen is imported once for the module (about 25 s): its frame count, trajectory,
SO(3) correction, gravity alignment and depth registration are checked against measurements.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
import pytest
from click.testing import CliRunner, Result
from scipy.spatial.transform import Rotation

from pipelines.core.plane_ransac import ransac_plane
from pipelines.core.se3 import invert_T, make_T, project_to_so3, transform_points
from pipelines.io.images import read_depth_raw
from pipelines.io.scan_reader import Scan
from semmap_cli.main import cli

pytestmark = pytest.mark.real_data

KITCHEN = "7scenes_redkitchen_1000"
EDGE_FRAMES = (0, 150, 300, 450, 600, 750, 900)


def semmap(*args: str | Path) -> Result:
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def R_zup(scan: Scan) -> np.ndarray:
    return np.asarray(scan.meta.source["R_zup_from_source"]).reshape(3, 3)


@pytest.fixture(scope="module")
def kitchen(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Scan, dict]:
    out = tmp_path_factory.mktemp("kitchen") / "scan"
    result = semmap("import", "7scenes", shared_data / KITCHEN, out, "--link", "--json")
    return Scan.open(out), json.loads(result.stdout)


def test_kitchen_imports_whole_and_valid(shared_data: Path, kitchen: tuple[Scan, dict]) -> None:
    scan, summary = kitchen
    report = json.loads(semmap("validate", scan.root, "--json").stdout)
    assert report["valid"], report["problems"]
    assert report["frames"] == report["frames_valid"] == 1000
    assert (report["width"], report["height"], report["fx"], report["cx"]) == (640, 480, 528.0, 320.0)
    assert 7.0 < report["trajectory_length_m"] < 7.8  # measured 7.42 m (SOURCE.md: ~7.4 m)
    assert 0 < summary["so3_max_correction"] < 1e-3  # measured 1.9e-4: singular values about 0.9999
    assert summary["skipped"] == 0


def test_kitchen_poses_are_the_colour_cameras(shared_data: Path, kitchen: tuple[Scan, dict]) -> None:
    scan, _ = kitchen
    T_colour_depth = np.asarray(scan.meta.source["T_colour_depth"])
    R = make_T(R_zup(scan), np.zeros(3))
    for i in (0, 499, 999):
        T = np.loadtxt(shared_data / KITCHEN / f"frame-{i:06d}.pose.txt")
        T[:3, :3] = project_to_so3(T[:3, :3])
        # 1e-5: the importer composes before projecting, so the 0.9999 scale of the source rotation
        # also scales the 2.5 cm depth-to-colour offset (2.5 µm).
        np.testing.assert_allclose(scan.poses[i], R @ T @ invert_T(T_colour_depth), atol=1e-5)


def _floor_normal(points: np.ndarray) -> np.ndarray:
    """Normal of the lowest large horizontal plane: RANSAC in the bottom 15 cm, then least squares."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).voxel_down_sample(0.03)
    z = np.asarray(pcd.points)[:, 2]
    low = np.asarray(pcd.points)[z < np.percentile(z, 1) + 0.15]
    plane, inliers = ransac_plane(low, 0.02, iterations=1000)
    assert len(inliers) > 1000
    normal, centre = np.asarray(plane[:3]) / np.linalg.norm(plane[:3]), low[inliers].mean(axis=0)
    for _ in range(3):
        near = low[np.abs((low - centre) @ normal) < 0.01]
        centre = near.mean(axis=0)
        normal = np.linalg.svd(near - centre, full_matrices=False)[2][2]
    return normal if normal[2] > 0 else -normal


def _world_points(scan: Scan, indices: range) -> np.ndarray:
    clouds = []
    for f in scan.iter_frames(rgb=False, indices=indices):
        pts, _ = scan.camera.depth_to_points(f.depth, stride=4)
        clouds.append(transform_points(f.T_world_cam, pts))
    return np.concatenate(clouds)


def test_kitchen_default_z_up_levels_the_floor(shared_data: Path, kitchen: tuple[Scan, dict]) -> None:
    scan, summary = kitchen
    assert summary["up_method"] == "dominant horizontal plane"
    normal = _floor_normal(_world_points(scan, range(0, 1000, 50)))
    assert np.degrees(np.arccos(normal[2])) < 0.5


def test_kitchen_shipped_gravity_vector_is_tilted(shared_data: Path, tmp_path: Path) -> None:
    """Why the floor is the default: the shipped gravity vector is about 1.7° off the floor."""
    out = tmp_path / "scan"
    semmap(
        "import",
        "7scenes",
        shared_data / KITCHEN,
        out,
        "--link",
        "--stride",
        "20",
        "--set",
        "up_from=gravity",
    )
    scan = Scan.open(out)
    assert scan.meta.source["up_method"] == "gravity vector (gravity-direction.txt)"
    normal = _floor_normal(_world_points(scan, range(len(scan))))
    # Measured 1.7° (1.7–2.0° with other plane fits), and the table tops agree with the floor.
    assert 1.0 < np.degrees(np.arccos(normal[2])) < 2.5


def _depth_edges(depth: np.ndarray) -> np.ndarray:
    """Depth discontinuities: neighbours both valid and more than 5% apart."""
    edges = np.zeros(depth.shape, bool)
    for a, b, at in (
        (depth[:, :-1], depth[:, 1:], (slice(None), slice(None, -1))),
        (depth[:-1], depth[1:], (slice(None, -1), slice(None))),
    ):
        edges[at] |= (a > 0) & (b > 0) & (np.abs(a - b) > 0.05 * np.minimum(a, b))
    return edges


def _alignment(depth: np.ndarray, colour_edges: np.ndarray) -> tuple[float, float]:
    """(correlation of the blurred edge maps, median distance in px of depth edges to colour edges)."""
    de = _depth_edges(depth)
    blur = [cv2.GaussianBlur(e.astype(np.float32), (0, 0), 2.0).ravel() for e in (de, colour_edges)]
    dist = cv2.distanceTransform((~colour_edges).astype(np.uint8), cv2.DIST_L2, 3)
    return float(np.corrcoef(*blur)[0, 1]), float(np.median(dist[de]))


def test_kitchen_registration_aligns_depth_edges_with_colour_edges(
    shared_data: Path, kitchen: tuple[Scan, dict]
) -> None:
    scan, _ = kitchen
    raw_corr, reg_corr, raw_dist, reg_dist = [], [], [], []
    for i in EDGE_FRAMES:
        f = scan.load_frame(i)
        gray = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY)
        colour_edges = cv2.Canny(cv2.GaussianBlur(gray, (5, 5), 1.0), 50, 150) > 0
        raw = read_depth_raw(shared_data / KITCHEN / f"frame-{i:06d}.depth.png")
        unregistered = np.where(raw == 65535, 0, raw).astype(np.float32) / 1000.0
        for depth, corr, dist in ((unregistered, raw_corr, raw_dist), (f.depth, reg_corr, reg_dist)):
            c, d = _alignment(depth, colour_edges)
            corr.append(c)
            dist.append(d)
    print(f"edge correlation raw {np.round(raw_corr, 3)} registered {np.round(reg_corr, 3)}")
    print(f"edge distance (px) raw {np.round(raw_dist, 2)} registered {np.round(reg_dist, 2)}")
    # Measured: correlation 0.03 → 0.12 on average, distance 7.2 → 2.7 px; better on every frame.
    assert all(r > u for r, u in zip(reg_corr, raw_corr, strict=True))
    assert all(r < u for r, u in zip(reg_dist, raw_dist, strict=True))
    assert np.mean(reg_corr) > np.mean(raw_corr) + 0.05
    assert np.mean(reg_dist) < np.mean(raw_dist) - 2.0


def _tum_folder(shared_data: Path, root: Path) -> Path:
    """A TUM sequence folder of the 17 shared RGB frames (linked), their rgb.txt and the official GT."""
    src = root / "rgbd_dataset_freiburg3_long_office_household"
    (src / "rgb").mkdir(parents=True)
    lines = ["# color images", "# timestamp filename"]
    for png in sorted((shared_data / "tum_fr3_long_office_rgb17").glob("*.png")):
        (src / "rgb" / png.name).symlink_to(png)
        lines.append(f"{png.stem} rgb/{png.name}")
    (src / "rgb.txt").write_text("\n".join(lines) + "\n")
    (src / "groundtruth.txt").symlink_to(shared_data / "tum_fr3_long_office_yolo" / "groundtruth.txt")
    return src


def _interpolate_by_hand(gt: np.ndarray, t: float) -> np.ndarray:
    """Ground truth at t: the bracketing rows, linear translation, R0·Exp(τ·Log(R0ᵀR1))."""
    k = int(np.flatnonzero(gt[:, 0] <= t)[-1])
    (t0, *p0), (t1, *p1) = gt[k], gt[k + 1]
    tau = (t - t0) / (t1 - t0)
    R0, R1 = Rotation.from_quat(p0[3:]), Rotation.from_quat(p1[3:])
    R = R0 * Rotation.from_rotvec(tau * (R0.inv() * R1).as_rotvec())
    return make_T(R.as_matrix(), (1 - tau) * np.asarray(p0[:3]) + tau * np.asarray(p1[:3]))


def test_tum_office_rgb_only(shared_data: Path, tmp_path: Path) -> None:
    src = _tum_folder(shared_data, tmp_path)
    semmap("import", "tum", src, tmp_path / "out", "--link")
    scan = Scan.open(tmp_path / "out")
    # The first frame (…980.722988) precedes the ground truth (from …980.7900): dropped.
    assert len(scan) == 16 and scan.meta.source["dropped_outside_groundtruth"] == 1
    cam = scan.camera
    assert (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) == (640, 480, 535.4, 539.2, 320.1, 247.6)
    assert not scan.has_depth
    gt = np.loadtxt(shared_data / "tum_fr3_long_office_yolo" / "groundtruth.txt")
    R = make_T(R_zup(scan), np.zeros(3))
    for T, t in zip(scan.poses, scan.timestamps, strict=True):
        np.testing.assert_allclose(T, R @ _interpolate_by_hand(gt, t), atol=1e-9)


def test_redwood_open3d_testdata(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "open3d_rgbd_testdata"
    semmap("import", "redwood", src, tmp_path / "out")
    report = json.loads(semmap("validate", tmp_path / "out", "--json").stdout)
    assert report["valid"] and report["frames"] == 5 and report["has_depth"]
    scan = Scan.open(tmp_path / "out")
    # Each entry: a header line (three ids), then the 4×4 camera-to-world pose.
    rows = [
        [float(x) for x in ln.split()]
        for ln in (src / "trajectory.log").read_text().splitlines()
        if ln.strip()
    ]
    poses = [np.array(rows[5 * k + 1 : 5 * k + 5]) for k in range(5)]
    R = make_T(R_zup(scan), np.zeros(3))
    for T, T_src in zip(scan.poses, poses, strict=True):
        np.testing.assert_allclose(T, R @ T_src, atol=1e-6)


def test_colmap_maupertuis(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "colmap_maupertuis_outdoor"
    semmap("import", "colmap", src, tmp_path / "out", "--link")
    report = json.loads(semmap("validate", tmp_path / "out", "--json").stdout)
    assert report["valid"] and report["frames"] == 4 and not report["has_depth"]
    assert (report["width"], report["height"], report["fx"], report["cx"]) == (1919, 1079, 1847.53, 959.5)
    scan = Scan.open(tmp_path / "out")
    # images.txt: IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME (cam_from_world), then a points line.
    rows = [ln.split() for ln in (src / "reconstruction" / "images.txt").read_text().splitlines()]
    images = {r[9]: r for r in rows if len(r) == 10 and not r[0].startswith("#")}
    R = make_T(R_zup(scan), np.zeros(3))
    for T, name in zip(scan.poses, sorted(images), strict=True):
        qw, qx, qy, qz, tx, ty, tz = map(float, images[name][1:8])
        cam_from_world = make_T(Rotation.from_quat([qx, qy, qz, qw]).as_matrix(), [tx, ty, tz])
        np.testing.assert_allclose(T, R @ invert_T(cam_from_world), atol=1e-5)
