"""The localization map on disk (MAP/localize_map/, schemas in docs/artifacts.md) and in memory.

map.json records the format, detector, descriptor and camera (image size); keyframes.parquet the
keyframes' poses and VLAD vectors; points.parquet one row per map point (its keyframe keypoint, world
position, plane, descriptor); planes.parquet the planes; vocabulary.parquet the VLAD words. colmap/ is
the same map as a COLMAP binary model (one image per keyframe, one single-observation track per point).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from pipelines.core.camera import PinholeCamera
from pipelines.core.colmap import cam_from_world, colmap_camera
from pipelines.core.pycolmap_safe import pycolmap
from pipelines.errors import BadInputError
from pipelines.io.tables.localize import KEYFRAMES, MAP_DIR, MAP_FORMAT, MAP_JSON, PLANES, POINTS, VOCABULARY
from pipelines.localize.features import unit
from pipelines.localize.planes import Plane

STAGE, FORMAT = MAP_DIR, MAP_FORMAT


@dataclass
class LocalMap:
    """Everything a query needs; points are sorted by keyframe (`kf_start` indexes them)."""

    detector: str
    descriptor: str
    camera: PinholeCamera
    kf_frame: np.ndarray  # (K,) int64 scan frame ids
    kf_pose: np.ndarray  # (K, 4, 4) T_world_cam
    kf_vlad: np.ndarray  # (K, V) float32
    vocabulary: np.ndarray  # (W, D) float32
    pt_keyframe: np.ndarray  # (N,) int32
    pt_xy: np.ndarray  # (N, 2) float32
    pt_size: np.ndarray  # (N,) float32
    pt_angle: np.ndarray  # (N,) float32
    pt_xyz: np.ndarray  # (N, 3) float64
    pt_plane: np.ndarray  # (N,) int32, −1 none
    pt_desc: np.ndarray  # (N, B) uint8
    planes: list[Plane] = field(default_factory=list)
    # per other query detector: keyframe VLADs from that detector's keypoints (build.query_vlads)
    kf_vlad_query: dict[str, np.ndarray] = field(default_factory=dict)
    _unit: np.ndarray | None = None

    @property
    def kf_start(self) -> np.ndarray:
        """Row of each keyframe's first point, and N at the end: points of k are kf_start[k]:kf_start[k+1]."""
        return np.searchsorted(self.pt_keyframe, np.arange(len(self.kf_frame) + 1))

    @property
    def unit_desc(self) -> np.ndarray:
        if self._unit is None:
            self._unit = unit(self.pt_desc, self.descriptor)
        return self._unit


def _fixed(values: np.ndarray, pa_type: pa.DataType) -> pa.FixedSizeListArray:
    v = np.ascontiguousarray(values)
    return pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1), pa_type), v.shape[1])


def write_map(m: LocalMap, out: Path, colmap: bool) -> None:
    """All the map's files into `out` (a stage folder being written)."""
    meta = {
        "format": FORMAT,
        "detector": m.detector,
        "descriptor": m.descriptor,
        "descriptor_bytes": int(m.pt_desc.shape[1]),
        "camera": m.camera.to_dict(),
        "image_size": [m.camera.width, m.camera.height],
        "keyframes": len(m.kf_frame),
        "points": len(m.pt_xyz),
        "planes": len(m.planes),
        "retrieval_detectors": sorted(m.kf_vlad_query),
    }
    MAP_JSON.write(meta, out)
    KEYFRAMES.write(pa.table({
        "keyframe": pa.array(np.arange(len(m.kf_frame)), pa.int32()),
        "frame": pa.array(m.kf_frame, pa.int64()),
        "T_world_cam": _fixed(m.kf_pose.reshape(-1, 16), pa.float64()),
        "vlad": _fixed(m.kf_vlad, pa.float32()),
        **{f"vlad_{name}": _fixed(v, pa.float32()) for name, v in m.kf_vlad_query.items()},
    }), out)  # fmt: skip
    POINTS.write(pa.table({
        "point": pa.array(np.arange(len(m.pt_xyz)), pa.int32()),
        "keyframe": pa.array(m.pt_keyframe, pa.int32()),
        "u": pa.array(m.pt_xy[:, 0], pa.float32()), "v": pa.array(m.pt_xy[:, 1], pa.float32()),
        "size": pa.array(m.pt_size, pa.float32()), "angle": pa.array(m.pt_angle, pa.float32()),
        "xyz": _fixed(m.pt_xyz, pa.float64()),
        "plane": pa.array(m.pt_plane, pa.int32()),
        "descriptor": _fixed(m.pt_desc, pa.uint8()),
    }), out)  # fmt: skip
    PLANES.write(pa.table({
        "plane": pa.array(np.arange(len(m.planes)), pa.int32()),
        "normal": _fixed(np.array([p.normal for p in m.planes]).reshape(-1, 3), pa.float64()),
        "d": pa.array([p.d for p in m.planes], pa.float64()),
        "source": pa.array([p.source for p in m.planes], pa.string()),
        "wall": pa.array([p.wall for p in m.planes], pa.int32()),
        "points": pa.array([p.points for p in m.planes], pa.int32()),
    }), out)  # fmt: skip
    VOCABULARY.write(pa.table({
        "word": pa.array(np.arange(len(m.vocabulary)), pa.int32()),
        "centre": _fixed(m.vocabulary, pa.float32()),
    }), out)  # fmt: skip
    if colmap:
        export_colmap(m, out / "colmap")


def export_colmap(m: LocalMap, out: Path) -> None:
    """The map as a COLMAP binary model: PINHOLE camera, keyframes as images (name = scan frame id),
    every map point a 3D point observed once, by its keyframe keypoint."""
    out.mkdir(parents=True, exist_ok=True)
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(colmap_camera(m.camera, camera_id=1))
    start = m.kf_start
    for k in range(len(m.kf_frame)):
        rows = slice(start[k], start[k + 1])
        image = pycolmap.Image(
            name=f"{int(m.kf_frame[k]):06d}",
            keypoints=m.pt_xy[rows].astype(np.float64),
            camera_id=1,
            image_id=k + 1,
        )
        rec.add_image_with_trivial_frame(image, cam_from_world(m.kf_pose[k]))
        for j, xyz in enumerate(m.pt_xyz[rows]):
            track = pycolmap.Track()
            track.add_element(k + 1, j)
            rec.add_point3D(xyz, track)
    rec.write_binary(str(out))


def map_dir(path: Path) -> Path:
    """MAP/localize_map, or MAP itself when it is that folder."""
    path = Path(path)
    return path if MAP_JSON.path(path).is_file() or path.name == STAGE else path / STAGE


def load_map(path: Path) -> LocalMap:
    """Read a map folder (MAP or MAP/localize_map); BadInputError naming the file that is wrong."""
    d = map_dir(path)
    meta_path = MAP_JSON.path(d)
    meta = MAP_JSON.read(d, missing="missing (not a `semmap localize build-map` output)")
    if meta.get("format") != FORMAT:
        raise BadInputError(meta_path, f"unknown map format {meta.get('format')!r} (expected {FORMAT!r})")
    kf, pts, planes, voc = (t.read(d, columns=()) for t in (KEYFRAMES, POINTS, PLANES, VOCABULARY))
    try:
        m = LocalMap(
            detector=meta["detector"],
            descriptor=meta["descriptor"],
            camera=PinholeCamera(**meta["camera"]),
            kf_frame=kf.column("frame").to_numpy(),
            kf_pose=_matrix(kf, "T_world_cam", np.float64).reshape(-1, 4, 4),
            kf_vlad=_matrix(kf, "vlad", np.float32),
            kf_vlad_query={
                c[len("vlad_") :]: _matrix(kf, c, np.float32)
                for c in kf.column_names
                if c.startswith("vlad_")
            },
            vocabulary=_matrix(voc, "centre", np.float32),
            pt_keyframe=pts.column("keyframe").to_numpy().astype(np.int32),
            pt_xy=np.stack([pts.column("u").to_numpy(), pts.column("v").to_numpy()], 1).astype(np.float32),
            pt_size=pts.column("size").to_numpy().astype(np.float32),
            pt_angle=pts.column("angle").to_numpy().astype(np.float32),
            pt_xyz=_matrix(pts, "xyz", np.float64),
            pt_plane=pts.column("plane").to_numpy().astype(np.int32),
            pt_desc=_matrix(pts, "descriptor", np.uint8),
            planes=[
                Plane(np.asarray(n), d_, s, w, c)
                for n, d_, s, w, c in zip(
                    *(planes.column(k).to_pylist() for k in ("normal", "d", "source", "wall", "points")),
                    strict=True,
                )
            ],
        )
    except (KeyError, TypeError, pa.ArrowException) as exc:
        raise BadInputError(d, f"map tables do not match {FORMAT} ({type(exc).__name__}: {exc})") from None
    if np.any(np.diff(m.pt_keyframe) < 0):
        raise BadInputError(POINTS.path(d), "rows must be sorted by keyframe")
    return m


def _matrix(table: pa.Table, column: str, dtype: type) -> np.ndarray:
    col = table.column(column).combine_chunks()
    width = col.type.list_size
    return np.asarray(col.flatten().to_numpy(zero_copy_only=False), dtype=dtype).reshape(-1, width)
