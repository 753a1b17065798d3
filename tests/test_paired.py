"""Paired bootstrap over routes and seeds: exact cases, coverage, and the record plumbing."""

from __future__ import annotations

import numpy as np
import pytest

from scppl.paired import compare, paired_bootstrap, route_matrix


def test_a_constant_gap_on_every_route_gives_a_zero_width_interval() -> None:
    # Routes differ wildly in difficulty, but A is B + 0.2 on each: pairing removes the routes'
    # spread, and with no seed-to-seed spread nothing is left to be unsure about.
    route_difficulty = np.linspace(0.0, 0.7, 40)
    b = np.tile(route_difficulty, (3, 1))
    a = np.tile(route_difficulty + 0.2, (5, 1))
    mean, lo, hi = paired_bootstrap(a, b, resamples=2000)
    assert mean == pytest.approx(0.2)
    assert lo == pytest.approx(0.2) and hi == pytest.approx(0.2)


def test_an_interval_that_touches_zero_is_no_decision_despite_rounding() -> None:
    # B is A + 0.1 on route 0 alone, so every replicate's exact A − B is -0.1 × (times route 0
    # was drawn) <= 0, and it is exactly 0 in the ~37 % of replicates that miss route 0: the
    # upper bound is exactly 0, an interval that holds 0. Unrounded, the seed weights' float
    # sums put it at ±1e-16, and a -1e-16 would call "B wins".
    for seed in range(20):
        row = np.random.default_rng(seed).integers(0, 10, 100) / 10
        a, b = np.tile(row, (3, 1)), np.tile(row, (4, 1))
        b[:, 0] += 0.1
        mean, lo, hi = paired_bootstrap(a, b, resamples=2000, seed=seed)
        assert hi == 0.0 and lo < 0.0
        assert mean == pytest.approx(-0.001)
        diff = compare(
            {"a": [_by_route(r) for r in a], "b": [_by_route(r) for r in b]},
            [f"r{j}" for j in range(100)],
            pairs=[("a", "b")],
            metrics=["success"],
            resamples=2000,
            seed=seed,
        )[0]
        assert diff.verdict == "no decision"


def test_pairing_is_narrower_than_resampling_routes_independently() -> None:
    rng = np.random.default_rng(1)
    hard = rng.random(50)
    a = hard + 0.05 + 0.02 * rng.standard_normal((4, 50))
    b = hard + 0.02 * rng.standard_normal((4, 50))
    _, lo, hi = paired_bootstrap(a, b, resamples=4000)
    # An unpaired interval: A's and B's routes drawn independently.
    idx_a = rng.integers(0, 50, (4000, 50))
    idx_b = rng.integers(0, 50, (4000, 50))
    unpaired = a.mean(0)[idx_a].mean(1) - b.mean(0)[idx_b].mean(1)
    u_lo, u_hi = np.quantile(unpaired, [0.025, 0.975])
    assert lo > 0  # the paired test sees the gap ...
    assert u_lo < 0  # ... the unpaired one cannot
    assert (hi - lo) < 0.3 * (u_hi - u_lo)


def test_seed_spread_widens_the_interval() -> None:
    routes = np.linspace(0, 1, 30)
    b = np.tile(routes, (5, 1))
    a = b + np.array([[-0.3], [0.3], [-0.2], [0.2], [0.0]])  # mean gap 0, seeds disagree
    mean, lo, hi = paired_bootstrap(a, b, resamples=4000)
    assert mean == pytest.approx(0.0, abs=1e-12)
    assert lo < -0.05 and hi > 0.05


def test_the_interval_covers_the_true_gap_about_95_percent_of_the_time() -> None:
    # Synthetic study: route difficulty, a per-seed training effect and per-episode noise;
    # the true gap of A over B is 0.1. Count how often a 95 % interval contains it.
    rng = np.random.default_rng(7)
    hits, trials = 0, 300
    for t in range(trials):
        difficulty = rng.standard_normal(60)
        a = difficulty + 0.1 + 0.3 * rng.standard_normal((8, 1)) + rng.standard_normal((8, 60))
        b = difficulty + 0.3 * rng.standard_normal((8, 1)) + rng.standard_normal((8, 60))
        _, lo, hi = paired_bootstrap(a, b, resamples=1000, seed=t)
        hits += lo <= 0.1 <= hi
    assert 0.88 <= hits / trials <= 0.99


def test_same_inputs_and_seed_give_the_same_interval() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.random((3, 20)), rng.random((3, 20))
    assert paired_bootstrap(a, b, seed=4) == paired_bootstrap(a, b, seed=4)


@pytest.mark.parametrize(
    ("a", "b", "kwargs", "needle"),
    [
        (np.zeros((2, 3)), np.zeros((2, 4)), {}, "same routes"),
        (np.zeros(3), np.zeros((2, 3)), {}, "same routes"),
        (np.zeros((2, 3)), np.zeros((2, 3)), {"level": 1.0}, "level"),
        (np.zeros((2, 3)), np.zeros((2, 3)), {"resamples": 0}, "resamples"),
    ],
)
def test_bad_input_names_the_argument(a, b, kwargs, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        paired_bootstrap(a, b, **kwargs)


def _episodes(values: dict[str, float]) -> list[dict]:
    return [{"route": r, "success": v, "route_completion": v} for r, v in values.items()]


def _by_route(values: np.ndarray) -> list[dict]:
    return _episodes({f"r{j}": float(v) for j, v in enumerate(values)})


def test_route_matrix_aligns_by_route_name_and_names_missing_routes() -> None:
    runs = [_episodes({"r1": 1.0, "r0": 0.0}), _episodes({"r0": 1.0, "r1": 1.0, "x": 0.0})]
    np.testing.assert_array_equal(route_matrix(runs, "success", ["r0", "r1"]), [[0, 1], [1, 1]])
    with pytest.raises(ValueError, match="r2"):
        route_matrix(runs, "success", ["r0", "r1", "r2"])
    with pytest.raises(ValueError, match="more than once"):
        route_matrix([_episodes({"r0": 1.0}) * 2], "success", ["r0"])


def test_compare_reports_each_pair_present_and_calls_a_win_only_outside_zero() -> None:
    routes = [f"r{i}" for i in range(30)]
    good = [_episodes(dict.fromkeys(routes, 1.0))] * 3
    half = [_episodes({r: float(i % 2) for i, r in enumerate(routes)})] * 3
    diffs = compare({"sc-ppl": good, "ppl": half, "bc": half}, routes, resamples=2000)
    by = {(d.a, d.b, d.metric): d for d in diffs}
    assert set(by) == {
        (a, b, m)
        for a, b in (("sc-ppl", "ppl"), ("ppl", "bc"), ("sc-ppl", "bc"))
        for m in ("success", "route_completion")
    }
    assert by["sc-ppl", "ppl", "success"].mean == pytest.approx(0.5)
    assert by["sc-ppl", "ppl", "success"].verdict == "sc-ppl wins"
    assert by["ppl", "bc", "success"].verdict == "no decision"
    assert by["ppl", "bc", "success"].routes == 30 and by["ppl", "bc", "success"].seeds_a == 3
    # an optional baseline joins its pairs: PPL − HG-DAgger isolates the preference term
    pairs = {(d.a, d.b) for d in compare({"ppl": half, "hg-dagger": good}, routes)}
    assert pairs == {("ppl", "hg-dagger")}


def test_bootstrap_mean_of_one_method() -> None:
    from scppl.paired import bootstrap_mean

    flat = np.full((3, 40), 0.25)
    assert bootstrap_mean(flat, resamples=500) == pytest.approx((0.25, 0.25, 0.25))
    rng = np.random.default_rng(2)
    a = (rng.random((4, 60)) < 0.4).astype(float)
    mean, lo, hi = bootstrap_mean(a, resamples=4000)
    assert mean == pytest.approx(a.mean()) and lo < mean < hi
    # With no true seed effect, resampling seeds and routes both count the episodes' own
    # binomial noise: the variance is about twice p(1 − p)/240 (conservative by design).
    p = a.mean()
    expected = 2 * 1.96 * np.sqrt(2 * p * (1 - p) / a.size)
    assert 0.7 * expected < hi - lo < 1.3 * expected
    with pytest.raises(ValueError, match="seeds, routes"):
        bootstrap_mean(np.zeros(5))
