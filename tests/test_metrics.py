"""Metric functions against hand-computed trajectories (issue 7)."""

from __future__ import annotations

import numpy as np
import pytest

from scppl import metrics


def _straight_path() -> np.ndarray:
    x = np.linspace(0.0, 10.0, 6)
    return np.c_[x, np.zeros_like(x), np.zeros_like(x)]


def test_cte_of_a_constant_half_metre_offset_is_half():
    x = np.linspace(0.5, 9.5, 37)
    robot = np.c_[x, np.full_like(x, 0.5), np.zeros_like(x)]
    assert metrics.mean_cross_track_error(robot, _straight_path()) == pytest.approx(0.5)


def test_cte_is_three_dimensional_and_uses_segments_not_vertices():
    path = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])  # two vertices only
    robot = np.array([[5.0, 0.3, 0.4]])  # mid-segment, 0.5 m away in y-z
    assert metrics.point_to_polyline_distance(robot, path)[0] == pytest.approx(0.5)
    # past the end: distance to the end vertex, not to the infinite line
    assert metrics.point_to_polyline_distance(np.array([[13.0, 4.0, 0.0]]), path)[0] == (
        pytest.approx(5.0)
    )


def test_cte_on_a_corner_takes_the_nearest_segment():
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    pts = np.array([[2.0, 1.0], [3.0, 2.0], [5.0, -1.0]])
    np.testing.assert_allclose(
        metrics.point_to_polyline_distance(pts, path), [1.0, 1.0, np.sqrt(2.0)]
    )


def test_cte_handles_repeated_vertices_and_single_point_paths():
    path = np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    assert metrics.point_to_polyline_distance(np.array([[1.0, 2.0]]), path)[0] == pytest.approx(2)
    assert metrics.point_to_polyline_distance(np.array([[3.0, 4.0]]), path[:1])[0] == (
        pytest.approx(5.0)
    )


def test_cte_matches_brute_force_on_random_data():
    rng = np.random.default_rng(0)
    path = np.cumsum(rng.normal(size=(30, 3)), axis=0)
    pts = rng.normal(size=(50, 3)) * 4
    dense = np.concatenate(
        [np.linspace(a, b, 2001) for a, b in zip(path[:-1], path[1:], strict=True)]
    )
    brute = np.linalg.norm(pts[:, None] - dense[None], axis=2).min(axis=1)
    np.testing.assert_allclose(metrics.point_to_polyline_distance(pts, path), brute, atol=2e-3)


def test_attitude_rms_of_constant_roll():
    roll = np.full(40, 0.1)
    assert metrics.attitude_rms(roll, np.zeros(40)) == pytest.approx(0.1)
    # roll 0.3 and pitch 0.4 on every step: sqrt(0.09 + 0.16) = 0.5
    assert metrics.attitude_rms(np.full(5, 0.3), np.full(5, -0.4)) == pytest.approx(0.5)


def test_max_roll_and_pitch_are_absolute():
    assert metrics.max_abs(np.array([0.1, -0.7, 0.3])) == pytest.approx(0.7)


def test_jitter_of_a_known_sequence():
    actions = np.array([[0.0, 0.0], [1.0, 0.5], [1.0, -0.5], [0.5, -0.5]])
    v, w = metrics.jitter(actions, dt=0.1)
    # |dv| = 1, 0, 0.5 -> mean 0.5 / 0.1 = 5 ; |dw| = 0.5, 1, 0 -> mean 0.5 / 0.1 = 5
    assert v == pytest.approx(5.0)
    assert w == pytest.approx(5.0)
    assert metrics.jitter(np.array([[1.0, 1.0]])) == (0.0, 0.0)
    assert metrics.jitter(np.tile([[0.7, -0.2]], (10, 1))) == (0.0, 0.0)


def test_route_completion_two_of_four_is_half():
    assert metrics.route_completion(2, 4) == 0.5
    assert metrics.route_completion(7, 4) == 1.0
    with pytest.raises(ValueError):
        metrics.route_completion(0, 0)


def test_distance_travelled_is_3d_path_length():
    pos = np.array([[0.0, 0, 0], [3.0, 4.0, 0], [3.0, 4.0, 2.0]])
    assert metrics.distance_travelled(pos) == pytest.approx(7.0)
    assert metrics.distance_travelled(pos[:1]) == 0.0


def test_episode_metrics_bundle():
    t = np.arange(11) * 0.1
    pos = np.c_[t * 10, np.full_like(t, 0.5), np.zeros_like(t)]
    rpy = np.c_[np.full_like(t, 0.1), np.zeros_like(t), np.zeros_like(t)]
    acts = np.c_[np.ones_like(t), np.zeros_like(t)]
    m = metrics.episode_metrics(
        positions=pos,
        rpy=rpy,
        actions=acts,
        path=_straight_path(),
        goalpoints_reached=2,
        num_goalpoints=4,
        success=False,
    )
    assert set(m) == set(metrics.EPISODE_METRICS)
    assert m["mean_cte"] == pytest.approx(0.5)
    assert m["attitude_rms"] == pytest.approx(0.1)
    assert m["route_completion"] == 0.5 and m["success"] == 0.0
    assert m["distance"] == pytest.approx(10.0)
    assert m["max_roll"] == pytest.approx(0.1) and m["v_jitter"] == 0.0


def test_aggregate_mean_and_sample_std_over_seeds():
    per_seed = [
        {"success": 0.6, "mean_cte": 1.0},
        {"success": 0.8, "mean_cte": 3.0},
        {"success": 1.0, "mean_cte": np.nan},
    ]
    agg = metrics.aggregate(per_seed)
    assert agg["success"][0] == pytest.approx(0.8)
    assert agg["success"][1] == pytest.approx(0.2)  # ddof = 1
    assert agg["mean_cte"] == pytest.approx((2.0, np.sqrt(2.0)))  # NaN seed ignored
    assert metrics.aggregate([{"success": 0.5}])["success"] == (0.5, 0.0)
    assert metrics.format_mean_std(0.5, 0.1) == "0.500 ± 0.100"


def test_mean_over_episodes():
    eps = [{"success": 1.0, "mean_cte": 0.2}, {"success": 0.0, "mean_cte": 0.4}]
    assert metrics.mean_over_episodes(eps) == pytest.approx({"success": 0.5, "mean_cte": 0.3})
