"""Paired comparisons of two methods on the same held-out routes.

Every method is evaluated on the same routes, so the fair question is not "how far apart are
two means with their own spreads" but "how large is the per-route gap, and how sure are we
of it". A route that every method finds hard cancels out of a paired difference; it does not
in two separate standard deviations.

:func:`paired_bootstrap` resamples both sources of chance at once (a two-stage bootstrap):
the routes, shared by the two methods (the pairing), and each method's training seeds,
drawn independently (seed *i* of one method has nothing to do with seed *i* of another).
A gap is a **win** only where its interval excludes 0 (:attr:`PairedDiff.verdict`). The
two-stage bootstrap is conservative: where seeds do not differ beyond their episodes' own
noise, that noise is counted by both stages and the interval is up to √2 too wide.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_PAIRS: tuple[tuple[str, str], ...] = (
    ("sc-ppl", "ppl"),
    ("ppl", "bc"),
    ("sc-ppl", "bc"),
    ("sc-ppl", "ensemble-dagger"),
    ("sc-ppl", "moe"),
    ("ppl", "hg-dagger"),
    ("sc-ppl", "hg-dagger"),
    ("sc-ppl", "thrifty-dagger"),
    ("sc-ppl", "pvp"),
)
"""The comparisons the study's claims rest on, as (A, B) for A − B; then the optional
baselines' (PPL − HG-DAgger isolates the preference term: the same takeover rule and D_h).
Pairs whose methods were not both evaluated are skipped."""


@dataclass(frozen=True)
class PairedDiff:
    """``A − B`` of one metric over the same routes, with its bootstrap interval."""

    a: str
    b: str
    metric: str
    mean: float
    lo: float
    hi: float
    level: float
    routes: int
    seeds_a: int
    seeds_b: int

    @property
    def sign(self) -> int:
        """+1 where the interval lies above 0, −1 where below, 0 where it holds 0."""
        return 1 if self.lo > 0 else -1 if self.hi < 0 else 0

    @property
    def verdict(self) -> str:
        """``"A wins"`` / ``"B wins"`` where the interval excludes 0, else ``"no decision"``."""
        return {1: f"{self.a} wins", -1: f"{self.b} wins", 0: "no decision"}[self.sign]


def route_matrix(
    runs: Sequence[Sequence[Mapping[str, object]]], metric: str, routes: Sequence[str]
) -> np.ndarray:
    """``(seeds, routes)`` values of ``metric`` from each run's evaluated episodes.

    Args:
        runs: one list of episode records (``eval.json``'s ``episodes``) per training seed.
        metric: the episode field, e.g. ``"success"``.
        routes: route names in column order; every run must have evaluated each exactly once.

    Raises:
        ValueError: naming the run and the route that is missing or evaluated twice.
    """
    out = np.empty((len(runs), len(routes)), dtype=np.float64)
    col = {name: j for j, name in enumerate(routes)}
    for i, episodes in enumerate(runs):
        seen = np.zeros(len(routes), dtype=bool)
        for ep in episodes:
            j = col.get(str(ep["route"]))
            if j is None:
                continue
            if seen[j]:
                raise ValueError(f"run {i}: route {ep['route']!r} evaluated more than once")
            seen[j] = True
            out[i, j] = float(ep[metric])  # type: ignore[arg-type]
        if not seen.all():
            missing = [r for r, s in zip(routes, seen, strict=True) if not s]
            raise ValueError(f"run {i}: routes {missing[:3]} not evaluated ({len(missing)} in all)")
    return out


def paired_bootstrap(
    a: np.ndarray,
    b: np.ndarray,
    *,
    resamples: int = 10_000,
    level: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """Mean of ``A − B`` and its percentile interval from a two-stage bootstrap.

    Args:
        a: ``(seeds_a, routes)`` per-route values of method A.
        b: ``(seeds_b, routes)`` of method B on the same routes, in the same column order.
        resamples: bootstrap replicates.
        level: interval coverage, in (0, 1).
        seed: seed of the resampling (the same inputs give the same interval).

    Each replicate draws the routes with replacement (the same draw for A and B) and each
    method's seeds with replacement, and takes the difference of the two weighted means.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or 0 in a.shape or 0 in b.shape:
        raise ValueError(
            f"a and b must be non-empty (seeds, routes) arrays over the same routes, "
            f"got shapes {a.shape} and {b.shape}"
        )
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    rng = np.random.default_rng(seed)
    w_route = _weights(rng, a.shape[1], resamples)
    w_a, w_b = _weights(rng, a.shape[0], resamples), _weights(rng, b.shape[0], resamples)
    diff = np.einsum("ks,sr,kr->k", w_a, a, w_route) - np.einsum("ks,sr,kr->k", w_b, b, w_route)
    lo, hi = _percentiles(diff, level)
    return float(a.mean() - b.mean()), lo, hi


def bootstrap_mean(
    a: np.ndarray, *, resamples: int = 10_000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Mean of one method's ``(seeds, routes)`` values and its two-stage bootstrap interval."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or 0 in a.shape:
        raise ValueError(f"a must be a non-empty (seeds, routes) array, got shape {a.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    w_route = _weights(rng, a.shape[1], resamples)
    means = np.einsum("ks,sr,kr->k", _weights(rng, a.shape[0], resamples), a, w_route)
    lo, hi = _percentiles(means, level)
    return float(a.mean()), lo, hi


def _weights(rng: np.random.Generator, n: int, resamples: int) -> np.ndarray:
    """Multinomial counts / n: the weight each of n items gets in each resample."""
    return rng.multinomial(n, np.full(n, 1.0 / n), size=resamples) / n


ROUNDING = 12
"""Decimals the replicates are rounded to before their percentiles are taken. A weighted mean
in floating point is off by ~1e-16, so a replicate whose exact difference is 0 could come
out as -3e-16 and turn an interval that touches 0 into a "win"; 1e-12 is far below any
difference worth reporting (success moves in steps of 1/(routes × seeds), ~1e-3)."""


def _percentiles(values: np.ndarray, level: float) -> tuple[float, float]:
    tail = 0.5 * (1.0 - level)
    lo, hi = np.quantile(np.round(values, ROUNDING), [tail, 1.0 - tail])
    return float(lo), float(hi)


def compare(
    episodes: Mapping[str, Sequence[Sequence[Mapping[str, object]]]],
    routes: Sequence[str],
    pairs: Sequence[tuple[str, str]] = DEFAULT_PAIRS,
    metrics: Sequence[str] = ("success", "route_completion"),
    **bootstrap: float,
) -> list[PairedDiff]:
    """Every pair × metric whose two methods were both evaluated (others are skipped).

    Args:
        episodes: ``{method: [episodes of seed 0, episodes of seed 1, …]}``.
        routes: the route names every run was evaluated on.
        pairs: (A, B) for A − B.
        metrics: episode fields to compare.
        **bootstrap: passed to :func:`paired_bootstrap` (``resamples``, ``level``, ``seed``).
    """
    out = []
    level = float(bootstrap.get("level", 0.95))
    for a, b in pairs:
        if not episodes.get(a) or not episodes.get(b):
            continue
        for metric in metrics:
            ma = route_matrix(episodes[a], metric, routes)
            mb = route_matrix(episodes[b], metric, routes)
            mean, lo, hi = paired_bootstrap(ma, mb, **bootstrap)  # type: ignore[arg-type]
            out.append(PairedDiff(a, b, metric, mean, lo, hi, level, len(routes), len(ma), len(mb)))
    return out
