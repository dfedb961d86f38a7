"""Association and fusion of wall observations: circular azimuth, bins with wrap-around, correlated poses."""

from __future__ import annotations

import numpy as np

from pipelines.core.plane_space import azimuth_difference, pps_to_plane
from pipelines.floorplan.fusion import Observation, WallMap, has_wall_evidence
from tests.unit.test_floorplan_patches import defaults


def obs(
    phi: float,
    d: float,
    t: float,
    frame: int,
    along: tuple[float, float] = (-1.0, 1.0),
    fit_sd: float = 0.01,
    pose_sd: float = 0.0,
) -> Observation:
    """A wall observation (θ = π/2, φ, d; the offset from the world origin) with points on the plane
    between `along` (metres)."""
    pps = np.array([np.pi / 2, phi, d])
    n, _ = pps_to_plane(pps)
    u = np.array([-n[1], n[0], 0.0])
    s = np.linspace(*along, 50)
    pts = n * d + s[:, None] * u + np.array([0.0, 0.0, 1.0])
    cov_fit = np.diag([1e-4, np.radians(1.0) ** 2, fit_sd**2])
    cov_pose = np.diag([0.0, 0.0, pose_sd**2]) + np.diag([1e-8, 1e-8, 0.0]) * (pose_sd > 0)
    return Observation(pps, cov_fit, cov_pose, np.zeros(3), pts, t, frame)


def test_a_wall_seen_at_plus_and_minus_180_degrees_stays_one_wall() -> None:
    m = WallMap(defaults())
    for k in range(20):
        phi = np.pi - np.radians(0.5) if k % 2 else -np.pi + np.radians(0.5)
        m.integrate(obs(phi, -2.0, float(k), k))
    assert len(m.faces) == 1
    face = next(iter(m.faces.values()))
    assert abs(abs(face.mean[1]) - np.pi) < np.radians(0.3)
    assert face.frames == 20


def test_parallel_walls_and_opposite_faces_stay_apart() -> None:
    m = WallMap(defaults())
    for k in range(5):
        m.integrate(obs(0.3, -2.0, float(k), k))
        m.integrate(obs(0.3, -2.6, float(k), k))  # parallel, 60 cm further
        m.integrate(obs(0.3 + np.pi, 2.1, float(k), k))  # the other face of the first wall
        m.integrate(obs(0.3, -2.0, float(k), k, along=(5.0, 6.0)))  # coplanar, 4 m away along it
    assert len(m.faces) == 4


def test_fusion_shrinks_the_fit_part_but_keeps_a_correlated_pose_error() -> None:
    indep = WallMap(defaults(pose_correlation_s=0.0))
    corr = WallMap(defaults(pose_correlation_s=100.0))
    for k in range(50):
        for m in (indep, corr):
            m.integrate(obs(1.0, -3.0, 0.1 * k, k, fit_sd=0.01, pose_sd=0.05))
    sd_indep = np.sqrt(next(iter(indep.faces.values())).cov[2, 2])
    sd_corr = np.sqrt(next(iter(corr.faces.values())).cov[2, 2])
    assert sd_indep < 0.01  # ~ 0.051/√50
    assert 0.049 < sd_corr < 0.052  # one shared pose error: √(0.05² + 0.01²/50)


def test_candidates_come_from_the_bins_the_gate_reaches_only() -> None:
    m = WallMap(defaults())
    for k, phi in enumerate(np.linspace(-np.pi, np.pi, 24, endpoint=False)):
        m.integrate(obs(phi, -2.0, 0.0, k))
    assert len(m.faces) == 24
    sigma = np.radians(1.0)
    near = m.candidates(np.pi, sigma, np.array([2.0, 1.0]), np.array([2.0, -1.0]))  # the face x = 2 facing −x
    reach = np.sqrt(16.27) * np.hypot(sigma, np.radians(8.0))  # the gate's reach in azimuth, 32.5°
    gaps = [abs(azimuth_difference(f.local_mean[1], np.pi)) for f in near]
    bins = np.ceil(reach / np.radians(15.0)) + 1  # its bins and the one it starts in
    assert max(gaps) <= bins * np.radians(15.0) + 1e-9 < np.pi  # not every face: 60° at most
    assert sum(g <= reach for g in gaps) == 5  # and every face within it: 0°, ±15°, ±30°


def test_which_faces_are_compared_does_not_depend_on_the_bin_borders() -> None:
    """A short patch 22° off a wall (a bay wall's corner) with its 6° azimuth std passes the gate; it must be
    a candidate whichever side of a bin border the two fall in the world's yaw."""
    for yaw in np.radians(np.arange(0.0, 30.0, 1.0)):
        m = WallMap(defaults())
        wall = m.integrate(obs(yaw, -2.0, 0.0, 0))
        sigma = np.radians(6.0)
        near = m.candidates(yaw + np.radians(22.0), sigma, np.array([-0.5, 1.0]), np.array([0.5, 1.0]))
        assert wall.id in {f.id for f in near}


def test_two_pieces_of_one_face_merge_once_they_grow_together() -> None:
    m = WallMap(defaults())
    m.integrate(obs(0.3, -2.0, 0.0, 0, along=(-3.0, -2.0)))
    m.integrate(obs(0.3, -2.0, 10.0, 1, along=(0.0, 1.0)))  # 2 m further along: a second face
    assert len(m.faces) == 2
    m.integrate(obs(0.3, -2.0, 20.0, 2, along=(-1.9, -0.2)))  # fills the gap: both are one face
    assert len(m.faces) == 1
    face = next(iter(m.faces.values()))
    assert face.frames == 3 and face.s_range[1] - face.s_range[0] > 3.9


def test_a_short_piece_between_two_junctions_keeps_the_rooms_closed() -> None:
    from pipelines.floorplan.refine import _Line, split_at_junctions

    main = _Line(np.array([1.0, 0.0]), 0.0, 0.0, 4.0, 1.0, [])
    a = _Line(np.array([0.0, 1.0]), -2.0, 0.0, 2.0, 1.0, [])  # x = 2, ends on the main line
    b = _Line(np.array([0.0, 1.0]), -2.1, 0.0, 2.0, 1.0, [])  # x = 2.1, 10 cm further along
    pieces = [(t0, t1) for ln, t0, t1 in split_at_junctions([main, a, b], defaults()) if ln is main]
    assert pieces == [(0.0, 2.0), (2.0, 2.1), (2.1, 4.0)]


def test_crossing_walls_split_each_other_but_an_overshooting_end_does_not() -> None:
    from pipelines.floorplan.refine import _Line, split_at_junctions

    main = _Line(np.array([1.0, 0.0]), 0.0, 0.0, 4.0, 1.0, [])  # y = 0, x 0 … 4
    cross = _Line(np.array([0.0, 1.0]), -2.0, -2.0, 2.0, 1.0, [])  # x = 2, y −2 … 2: four rooms meet
    over = _Line(np.array([0.0, 1.0]), -3.0, -0.3, 2.0, 1.0, [])  # x = 3, passes y = 0 by only 0.3 m
    pieces = split_at_junctions([main, cross, over], defaults())
    assert [(t0, t1) for ln, t0, t1 in pieces if ln is main] == [(0.0, 2.0), (2.0, 4.0)]
    assert [(t0, t1) for ln, t0, t1 in pieces if ln is cross] == [(-2.0, 0.0), (0.0, 2.0)]
    assert [(t0, t1) for ln, t0, t1 in pieces if ln is over] == [(-0.3, 2.0)]


def test_centrelines_merge_within_their_uncertainty_and_distinct_walls_stay_apart() -> None:
    from pipelines.floorplan.refine import _Line, merge_lines

    config = defaults()
    # The two faces of a 0.30 m wall, never paired (seen on stretches that overlap by 0.2 m), each moved
    # back by the default 0.15 m: their centrelines lie 0.15 m apart, beyond merge_offset_m. Unpaired,
    # each centre is uncertain by half the thickness prior's σ (≈ 6 cm): within 2σ they are one wall.
    prior = (config["thickness_max_m"] - config["thickness_min_m"]) / np.sqrt(12.0)
    sigma = float(np.hypot(0.01, prior / 2))
    a = _Line(np.array([1.0, 0.0]), 0.075, 0.0, 3.0, 3.0, [], sigma)
    b = _Line(np.array([1.0, 0.0]), -0.075, 2.8, 5.0, 2.2, [], sigma)
    assert config["merge_offset_m"] < 0.15
    assert len(merge_lines([a, b], config)) == 1
    # Both measured to 1 cm (their thickness paired elsewhere): 0.15 m apart are two walls.
    a.sigma = b.sigma = 0.01
    assert len(merge_lines([a, b], config)) == 2
    # A closet's front wall 0.6 m in front of the room's wall never merges with it, however uncertain.
    a.sigma, c = sigma, _Line(np.array([1.0, 0.0]), 0.675, 0.0, 3.0, 3.0, [], sigma)
    assert len(merge_lines([a, c], config)) == 2


def _two_walls_under_a_shared_pose_error(accumulating: bool) -> int:
    """Faces after a wall and its neighbour 0.3 m behind it (a closet's back wall) are seen, alternately,
    through one large pose error (σ 0.25 m, as late in a drifting run) that moved both together, within
    one `pose_correlation_s` window."""
    m = WallMap(defaults(), accumulating_pose_errors=accumulating)
    for k in range(6):
        m.integrate(obs(0.3, -2.0, 0.5 * k, 2 * k, pose_sd=0.25))
        m.integrate(obs(0.3, -2.3, 0.5 * k, 2 * k + 1, pose_sd=0.25))
    return len(m.faces)


def test_accumulating_pose_errors_keep_walls_one_drift_moved_together_apart() -> None:
    assert _two_walls_under_a_shared_pose_error(accumulating=True) == 2
    # counted as independent, the same errors open the gate to 4 × 0.35 m: the two walls become one
    assert _two_walls_under_a_shared_pose_error(accumulating=False) == 1


def test_a_face_with_fit_evidence_is_a_wall_however_uncertain_the_poses_left_it() -> None:
    m = WallMap(defaults())
    for k in range(5):
        m.integrate(obs(0.3, -2.0, 10.0 * k, k, pose_sd=0.4))
    face = next(iter(m.faces.values()))
    face.z_range = [0.0, 2.5]  # the test's points lie at one height
    assert np.sqrt(face.local_cov[2, 2]) > 0.15 > np.sqrt(face.fit_cov[2, 2])
    assert has_wall_evidence(face, defaults())
