"""Shared helpers of the optimisers: argument checks, seeding, initial populations."""

from __future__ import annotations

import numpy as np

__all__ = ["check_common", "initial_population", "make_rng", "stalled", "stalled_each"]


def make_rng(seed):
    """Return ``(Generator, seed_used)``. ``None`` draws fresh entropy and records it."""
    if isinstance(seed, np.random.Generator):
        return seed, None
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed={seed!r}: must be a non-negative integer or None")
    return np.random.default_rng(int(seed)), int(seed)


def check_common(lower, upper, seed):
    lower = np.asarray(lower, dtype=float).ravel()
    upper = np.asarray(upper, dtype=float).ravel()
    if lower.shape != upper.shape or lower.size == 0:
        raise ValueError(
            f"bounds: lower {lower.shape} and upper {upper.shape} must match and be non-empty"
        )
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ValueError("bounds: need finite lower < upper in every dimension")
    rng, seed_used = make_rng(seed)
    return lower, upper, rng, seed_used


def initial_population(
    init, n: int, lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """
    ``(n, d)`` starting positions inside ``[lower, upper]``.

    ``"uniform"``: independent uniform draws (paper Eq. 3). ``"lhs"``: a Latin
    hypercube (every dimension's range cut into ``n`` strata, one agent each),
    which spreads a small population better. An array is used as given (clipped).
    """
    d = lower.size
    if isinstance(init, str):
        if init == "uniform":
            u = rng.random((n, d))
        elif init == "lhs":
            u = (rng.permuted(np.tile(np.arange(n), (d, 1)), axis=1).T + rng.random((n, d))) / n
        else:
            raise ValueError(f"init={init!r}: must be 'uniform', 'lhs' or an array")
        return lower + u * (upper - lower)
    x = np.array(init, dtype=float)
    if x.shape != (n, d):
        raise ValueError(f"init: array of shape {x.shape}, expected {(n, d)}")
    return np.clip(x, lower, upper)


def stalled(history, it: int, stall: int | None, tol: float) -> bool:
    """
    Tell whether the best cost ``history[it]`` improved by at most ``tol`` of itself in ``stall``.

    ``stall`` None: never. While the best cost is not finite (every agent infeasible) it has not
    stalled: there is no progress to measure yet. ``history`` ``(T, S)``: the best costs of ``S``
    separate problems, stalled once every one of them is.
    """
    if stall is None or it < stall:
        return False
    return bool(np.all(stalled_each(history[it], history[it - stall], tol)))


def stalled_each(now, then, tol: float) -> np.ndarray:
    """
    Tell which best costs ``now`` improved on ``then`` by at most ``tol`` of themselves.

    Element by element (any equal shapes); a cost that is not finite has not stalled.
    """
    now, then = np.asarray(now, float), np.asarray(then, float)
    with np.errstate(invalid="ignore"):  # (inf - inf where a cost is still infeasible)
        return np.isfinite(now) & (then - now <= tol * np.abs(now))
