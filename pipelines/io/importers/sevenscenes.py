"""Microsoft 7-Scenes: `frame-XXXXXX.{color.png|color.jpg, depth.png, pose.txt}` per frame.

Layouts: one sequence folder (the official `seq-XX/`, or the flat export with `camera-intrinsics.txt`
and `gravity-direction.txt` beside the frames), or a scene folder holding `seq-XX/` folders, which
are imported one after the other (all of them, or those listed in `sequences`).

Kinect v1 depth (uint16 mm, 0 and 65535 invalid) is not registered to colour: by default each depth
image is registered into the colour camera (pipelines.core.depth_registration) and the scan carries
the colour intrinsics and colour-camera poses, T_world_colour = T_world_depth @ T_depth_colour (the
ground-truth poses are the depth camera's). The calibration defaults were measured on the redkitchen
(see docs/importers.md). `gravity-direction.txt` is gravity (pointing down) in the 7-Scenes world.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.depth_registration import register_depth
from pipelines.core.se3 import invert_T, make_T, so3_exp
from pipelines.errors import BadInputError
from pipelines.io.config import Param
from pipelines.io.images import read_depth_raw, read_rgb
from pipelines.io.importers.common import SourceFrame, SourceScan
from pipelines.io.importers.parsing import (
    config_number,
    config_vector,
    numbered_files,
    read_numbers,
    read_pose_file,
)

NAME = "7scenes"
SUMMARY = "Microsoft 7-Scenes: frame-XXXXXX.{color,depth,pose} files (one seq or seq-XX folders)"
CONFIG = {
    "sequences": Param([], "seq-XX folders of SRC to import, in this order (empty: all, sorted by name)"),
    "register_depth": Param(
        True,
        "register depth into the colour camera; false keeps the raw depth with the "
        "depth intrinsics and depth-camera poses (colour then misaligned)",
    ),
    "depth_fx": Param(None, "depth camera focal x (px); default camera-intrinsics.txt, else 585"),
    "depth_fy": Param(None, "depth camera focal y (px); default camera-intrinsics.txt, else 585"),
    "depth_cx": Param(None, "depth camera principal point x (px); default camera-intrinsics.txt, else 320"),
    "depth_cy": Param(None, "depth camera principal point y (px); default camera-intrinsics.txt, else 240"),
    "colour_fx": Param(528.0, "colour camera focal x (px), measured"),
    "colour_fy": Param(528.0, "colour camera focal y (px), measured"),
    "colour_cx": Param(320.0, "colour camera principal point x (px)"),
    "colour_cy": Param(240.0, "colour camera principal point y (px)"),
    "depth_to_colour_t": Param(
        [-0.024, -0.006, 0.0], "translation t (m) of p_colour = R p_depth + t, measured"
    ),
    "depth_to_colour_rotvec_deg": Param(
        [0.0, 0.0, 0.0],
        "rotation R of p_colour = R p_depth + t as a rotation vector (degrees); measured below 0.15°",
    ),
    "depth_scale": Param(1000.0, "depth PNG units per metre (7-Scenes: millimetres)"),
    "fps": Param(30.0, "frame rate that makes timestamps (frame index / fps)"),
    "up_from": Param(
        "floor",
        "z-up from the dominant horizontal plane ('floor'; default: the shipped gravity-direction.txt of "
        "the redkitchen is 1.7–2.0° off its floor and table tops) or from gravity-direction.txt ('gravity')",
        choices=("gravity", "floor"),
    ),
}

INTRINSICS_FILE = "camera-intrinsics.txt"
GRAVITY_FILE = "gravity-direction.txt"
_DEPTH_DEFAULT = (585.0, 585.0, 320.0, 240.0)
_INVALID_DEPTH = 65535
_COLOUR = r"frame-(\d+)\.color\.(?:png|jpg)"
_DEPTH = r"frame-(\d+)\.depth\.png"
_POSE = r"frame-(\d+)\.pose\.txt"


def open_source(src: Path, config: dict) -> SourceScan:
    seqs = _sequence_dirs(src, config["sequences"])
    K_depth = _depth_intrinsics(src, seqs, config)
    T_colour_depth = make_T(
        so3_exp(np.radians(config_vector(config, "depth_to_colour_rotvec_deg", 3))),
        config_vector(config, "depth_to_colour_t", 3),
    )
    register = config["register_depth"]
    T_cam_depth = T_colour_depth if register else np.eye(4)
    T_depth_cam = invert_T(T_cam_depth)

    frames: list[SourceFrame] = []
    sequences = []
    first_rgb = first_depth = None
    for seq in seqs:
        colour, depth, pose = (numbered_files(seq, p) for p in (_COLOUR, _DEPTH, _POSE))
        ids = sorted(colour.keys() | depth.keys() | pose.keys())
        if not ids:
            raise BadInputError(seq, "no 7-Scenes frames (frame-XXXXXX.color.png/jpg, .depth.png, .pose.txt)")
        first_rgb = first_rgb or next(iter(colour.values()), None)
        first_depth = first_depth or next(iter(depth.values()), None)
        colour_ext = next(iter(colour.values())).name.split(".", 1)[1] if colour else "color.png"
        offset = frames[-1].frame + 1 if frames else 0
        for i in ids:
            pose_path = pose.get(i, seq / f"frame-{i:06d}.pose.txt")
            T_world_depth, problem = read_pose_file(pose_path)
            k = offset + i
            frames.append(
                SourceFrame(
                    frame=k,
                    timestamp=k / config["fps"],
                    T_world_cam=T_world_depth @ T_depth_cam,
                    rgb=colour.get(i, seq / f"frame-{i:06d}.{colour_ext}"),
                    depth=depth.get(i, seq / f"frame-{i:06d}.depth.png"),
                    pose_source=str(pose_path),
                    broken=problem,
                )
            )
        sequences.append({"folder": seq.name, "first_frame": offset + ids[0], "frames": len(ids)})
    if first_rgb is None or first_depth is None:
        raise BadInputError(src, "no colour or no depth images")

    h, w = read_rgb(first_rgb).shape[:2]
    dh, dw = read_depth_raw(first_depth).shape
    K_colour = np.array(
        [
            [config["colour_fx"], 0.0, config["colour_cx"]],
            [0.0, config["colour_fy"], config["colour_cy"]],
            [0.0, 0.0, 1.0],
        ]
    )
    K_cam = K_colour if register else K_depth
    camera = PinholeCamera(w, h, K_cam[0, 0], K_cam[1, 1], K_cam[0, 2], K_cam[1, 2], config["depth_scale"])
    up = _up(src, seqs) if config["up_from"] == "gravity" else None
    return SourceScan(
        name=src.name,
        camera=camera,
        frames=frames,
        source={
            "format": NAME,
            "path": str(src.absolute()),
            "sequences": sequences,
            "depth_registered": register,
            "K_depth": K_depth.tolist(),
            "T_colour_depth": T_colour_depth.tolist() if register else None,
            "poses": "colour camera (T_world_depth @ T_depth_colour)" if register else "depth camera",
        },
        up=up,
        up_method=f"gravity vector ({GRAVITY_FILE})",
        depth_transform=_depth_transform(
            config["depth_scale"], (dw, dh), K_depth, K_colour, T_colour_depth, (w, h) if register else None
        ),
    )


def _sequence_dirs(src: Path, names: list[str]) -> list[Path]:
    """SRC itself when it holds frames, else its seq-XX folders (those named, in that order)."""
    if any(True for _ in src.glob("frame-*.*")):
        return [src]
    if names:
        seqs = [src / n for n in names]
        for s in seqs:
            if not s.is_dir():
                raise BadInputError(s, "missing sequence folder (from the 'sequences' key)")
        return seqs
    seqs = sorted(p for p in src.glob("seq-*") if p.is_dir())
    if not seqs:
        raise BadInputError(src, "no 7-Scenes frames (frame-XXXXXX.*) and no seq-XX folders")
    return seqs


def _depth_intrinsics(src: Path, seqs: list[Path], config: dict) -> np.ndarray:
    """Depth K: the config keys, else camera-intrinsics.txt (SRC or first sequence), else 585/320/240."""
    files = [p / INTRINSICS_FILE for p in (src, seqs[0]) if (p / INTRINSICS_FILE).is_file()]
    if files:
        K = read_numbers(files[0], (3, 3), "3×3 intrinsic matrix")
        base = (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    else:
        base = _DEPTH_DEFAULT
    fx, fy, cx, cy = (
        config_number(config, f"depth_{k}", b) for k, b in zip(("fx", "fy", "cx", "cy"), base, strict=True)
    )
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def _up(src: Path, seqs: list[Path]) -> np.ndarray | None:
    """−gravity from gravity-direction.txt (SRC or the first sequence), None when there is none."""
    for folder in (src, seqs[0]):
        path = folder / GRAVITY_FILE
        if path.is_file():
            g = read_numbers(path, (3,), "gravity vector")
            if not np.all(np.isfinite(g)) or np.linalg.norm(g) < 1e-6:
                raise BadInputError(path, f"gravity vector must be finite and non-zero, got {g.tolist()}")
            return -g / np.linalg.norm(g)
    return None


def _depth_transform(
    depth_scale: float,
    depth_size: tuple[int, int],
    K_depth: np.ndarray,
    K_colour: np.ndarray,
    T_colour_depth: np.ndarray,
    colour_size: tuple[int, int] | None,
) -> Callable[[np.ndarray], np.ndarray]:
    """uint16 mm → metres (0, 65535 invalid), registered into the colour camera unless colour_size is None."""

    def transform(raw: np.ndarray) -> np.ndarray:
        if raw.shape[::-1] != depth_size:
            raise BadInputError(
                None,
                f"depth is {raw.shape[1]}×{raw.shape[0]}, the first depth image is "
                f"{depth_size[0]}×{depth_size[1]}",
            )
        metres = np.where(raw == _INVALID_DEPTH, 0, raw).astype(np.float32) / np.float32(depth_scale)
        if colour_size is None:
            return metres
        return register_depth(metres, K_depth, K_colour, T_colour_depth, colour_size)

    return transform
