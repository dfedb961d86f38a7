"""Matchers and pose on synthetic correspondences with exact truth: CoplaMatch recovers a plane's
correspondences through its homography where descriptors are too weak for the ratio test; the pose
solver and the group-level verification."""

from __future__ import annotations

import numpy as np

from pipelines.core.camera import PinholeCamera
from pipelines.core.homography import apply_homography
from pipelines.core.se3 import invert_T, make_T, so3_exp
from pipelines.localize.localize_config import QUERY_CONFIG
from pipelines.localize.matchers import Candidates, Similarity, match_coplamatch, match_nn
from pipelines.localize.pose import estimate_pose, reprojection_error, select_pose
from pipelines.localize.retrieval import rank, train_vocabulary, vlad

CONFIG = {k: p.default for k, p in QUERY_CONFIG.items()}


def _unit(x: np.ndarray) -> np.ndarray:
    return (x / np.linalg.norm(x, axis=1, keepdims=True)).astype(np.float32)


def _scene(noise: float, seed: int = 0):
    """300 plane points in a keyframe, their query pixels by a homography (+1.5 px, as another
    detector's keypoints), 300 distractor keypoints; query descriptors = map descriptors + noise."""
    rng = np.random.default_rng(seed)
    kf_xy = rng.uniform([20, 20], [620, 460], (300, 2)).astype(np.float32)
    H = np.array([[0.95, 0.05, 30.0], [-0.04, 1.02, -12.0], [2e-5, -1e-5, 1.0]])
    true_q = apply_homography(H, kf_xy) + rng.normal(0, 1.5, (300, 2))
    q_xy = np.concatenate([true_q, rng.uniform([0, 0], [640, 480], (300, 2))]).astype(np.float32)
    desc_m = _unit(rng.normal(size=(300, 64)))
    desc_q = _unit(
        np.concatenate([desc_m + noise * rng.normal(size=(300, 64)) / 8, rng.normal(size=(300, 64))])
    )
    cand = Candidates(np.arange(300), np.zeros(300, int), np.zeros(300, int), kf_xy, desc_m)
    return Similarity(desc_q @ desc_m.T), q_xy, cand


def _correct(m) -> float:
    return float(np.mean(m.query == m.cand)) if len(m.query) else 0.0


def test_coplamatch_recovers_correspondences_descriptors_miss() -> None:
    sim, q_xy, cand = _scene(noise=2.5)  # true pairs: cosine ≈ 0.37, random pairs ≈ 0 ± 0.12
    ratio = match_nn(sim, cand, 0.8)
    # the similarity floor is a weak one on this scale too (RootSIFT's random pairs sit near 0.5)
    copla = match_coplamatch(sim, q_xy, cand, {**CONFIG, "guided_min_similarity": 0.2})
    n_ratio = int(np.sum(ratio.query == ratio.cand))
    n_copla = int(np.sum(copla.query == copla.cand))
    assert copla.hypotheses == 1
    assert n_copla >= 0.9 * 300 and _correct(copla) > 0.95
    assert n_ratio < 0.7 * n_copla


def test_query_plane_regions_find_a_plane_the_whole_query_hides() -> None:
    # at this noise the ratio test among all 600 query keypoints passes too few seeds for a homography;
    # among the keypoints of the query plane that holds the true ones, enough pass
    sim, q_xy, cand = _scene(noise=3.5)
    config = {**CONFIG, "guided_min_similarity": 0.2}
    region = np.full(len(q_xy), -1)
    region[:300] = 0  # the depth-segmented query plane: the true keypoints, no distractor
    whole = match_coplamatch(sim, q_xy, cand, config)
    planes = match_coplamatch(sim, q_xy, cand, config, region)
    assert whole.hypotheses == 0
    assert planes.hypotheses == 1
    guided = planes.group >= 0
    assert np.sum(planes.query[guided] == planes.cand[guided]) >= 0.7 * 300
    assert np.all(planes.query[guided] < 300)  # guided matches stay inside the query plane


def test_coplamatch_finds_no_hypothesis_without_any_signal() -> None:
    sim, q_xy, cand = _scene(noise=1e3)
    copla = match_coplamatch(sim, q_xy, cand, CONFIG)
    assert copla.hypotheses == 0


def test_nn_is_mutual() -> None:
    sim, _, cand = _scene(noise=1.0)
    m = match_nn(sim, cand)
    assert np.all(sim.S[m.query].argmax(axis=1) == m.cand)
    assert np.all(sim.S[:, m.cand].argmax(axis=0) == m.query)


def _pnp_scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    cam = PinholeCamera(640, 480, 525.0, 525.0, 319.5, 239.5)
    T_world_cam = make_T(so3_exp([0.1, -0.2, 0.05]), [0.3, -0.1, 0.2])
    pc = np.column_stack([rng.uniform(-1.5, 1.5, 400), rng.uniform(-1, 1, 400), rng.uniform(1.5, 4, 400)])
    xy, _ = cam.project(pc)
    xyz = pc @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]
    return cam, T_world_cam, xy + rng.normal(0, 0.7, xy.shape), xyz, rng


def test_pose_with_outliers() -> None:
    cam, T, xy, xyz, rng = _pnp_scene()
    xy[:120] = rng.uniform([0, 0], [640, 480], (120, 2))  # 30 % outliers
    est = estimate_pose(xy, xyz, cam, 8.0)
    assert est is not None
    assert np.linalg.norm(est.T_world_cam[:3, 3] - T[:3, 3]) < 0.01
    assert est.inliers[120:].mean() > 0.98 and est.inliers[:120].mean() < 0.1
    assert np.median(reprojection_error(est.T_world_cam, cam, xy[120:], xyz[120:])) < 1.5


def test_select_pose_prefers_the_group_seeds_agree_with() -> None:
    cam, T, xy, xyz, _ = _pnp_scene(1)
    # a larger wrong group, self-consistent: the projections of other points under a wrong pose
    T_wrong = T @ make_T(so3_exp([0, 0.3, 0]), [0.5, 0, 0])
    wrong_xyz = xyz[:300]
    wrong_xy, _ = cam.project((wrong_xyz - T_wrong[:3, 3]) @ T_wrong[:3, :3])
    all_xy = np.concatenate([xy[300:], wrong_xy])
    all_xyz = np.concatenate([xyz[300:], wrong_xyz])
    query = np.arange(len(all_xy))
    seed = np.zeros(len(all_xy), bool)
    seed[:100] = True  # the 100 correct correspondences are descriptor-backed
    est, support = select_pose(all_xy, all_xyz, query, [~seed], seed, cam, 8.0, 12)
    assert est is not None and support >= 95
    assert np.linalg.norm(est.T_world_cam[:3, 3] - T[:3, 3]) < 0.02
    # plain RANSAC over the union takes the larger, wrong group
    plain = estimate_pose(all_xy, all_xyz, cam, 8.0)
    assert np.linalg.norm(plain.T_world_cam[:3, 3] - T_wrong[:3, 3]) < 0.02
    assert np.allclose(invert_T(invert_T(T)), T)


def test_vlad_retrieves_the_image_itself() -> None:
    rng = np.random.default_rng(2)
    words = _unit(rng.normal(size=(16, 32)))
    images = [_unit(words[rng.integers(0, 16, 300)] + 0.3 * rng.normal(size=(300, 32))) for _ in range(6)]
    vocab = train_vocabulary(np.concatenate(images), 16, 10_000)
    vecs = np.stack([vlad(d, vocab) for d in images])
    np.testing.assert_allclose(np.linalg.norm(vecs, axis=1), 1, atol=1e-5)
    for i, d in enumerate(images):
        noisy = _unit(d[:200] + 0.05 * rng.normal(size=(200, 32)))
        order, _ = rank(vlad(noisy, vocab), vecs, 3)
        assert order[0] == i
