"""Peaks between the audit's samples: every local maximum of a ratio refined to its true peak.

A sampled audit sees a ratio only at its samples; a current-rate pulse of tens of µs (eq. 14e
at its bound, L·dI/dt in the voltage of eq. 7a) can peak between two of them. Where the
trajectory is known at every instant (a spline plan, any ``evaluate(t)``), each local maximum of
each pointwise ratio on the samples that comes within :data:`REFINE_FLOOR` of its limit is
refined on the analytic trajectory: its bracket (the two neighbouring samples, a knot ending it)
is cut into :data:`BRACKET_SAMPLES` uniform steps, and the best of their points narrowed by
:data:`GOLDEN_STEPS` golden-section steps. So are the maxima within :data:`REFINE_BAND` of
their joint's largest, whatever their height. A peak narrower than the samples' spacing whose
neighbouring samples both read far below the floor is not looked for: the audit grid's points
inside every segment make such a peak a local maximum of the samples where the benchmarks
have met them. All brackets of all constraints are refined together, one batch of
evaluations of the trajectory per step. The audit reports the largest ratio found, sampled or
refined.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["BRACKET_SAMPLES", "GOLDEN_STEPS", "REFINE_BAND", "REFINE_FLOOR", "refined_peaks"]

#: Local maxima whose sampled ratio is at least this [-] are refined ...
REFINE_FLOOR = 0.9

#: ... and those within this [-] of their joint's largest sampled ratio.
REFINE_BAND = 0.05

#: Uniform samples of a bracket before the golden-section search.
BRACKET_SAMPLES = 16

#: Golden-section steps after them: the bracket, two of its uniform steps wide, shrinks by
#: 0.618 a step (to about 6e-5 of the samples' spacing; near a smooth peak the ratio then
#: differs from the peak's by the square of that, in units of its curvature).
GOLDEN_STEPS = 16

#: Samples closer than this fraction of the span [-] are the two sides of a discontinuity.
PIECE_GAP = 1e-8

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0

#: The ratios of every constraint at times t (n,) -> one |ratio| (n, n_joints) per constraint.
RatiosAt = Callable[[np.ndarray], Sequence[np.ndarray]]


def refined_peaks(t: np.ndarray, ratios: Sequence[np.ndarray], ratios_at: RatiosAt,
                  floor: float = REFINE_FLOOR) -> list[tuple[np.ndarray, np.ndarray]]:
    """The largest ratio per constraint and joint and its time [s]: the samples' and every
    refined peak's.

    Args:
        t: The samples' times [s], sorted, (n,).
        ratios: Per constraint, |ratio| at them, (n, n_joints).
        ratios_at: Every constraint's |ratio| at any times in [t[0], t[-1]] on the analytic
            trajectory, in the order of ``ratios``.
        floor: Local maxima below this (and not near their joint's largest) are not refined.

    Returns:
        Per constraint, (ratio (n_joints,), time (n_joints,)).
    """
    found: list[tuple[np.ndarray, np.ndarray]] = []
    if not ratios:
        return found
    brackets = []
    for index, ratio in enumerate(ratios):
        best = np.argmax(ratio, axis=0)
        found.append((ratio[best, np.arange(ratio.shape[1])].copy(), t[best].copy()))
        low, high, joint = _brackets(t, ratio, floor)
        brackets.append((low, high, np.full(joint.shape, index), joint))
    low, high, family, joint = (np.concatenate(parts) for parts in zip(*brackets, strict=True))
    if low.size == 0:
        return found
    at = _Evaluator(family, joint, ratios_at)
    low, high, seen_x, seen = _best_subinterval(low, high, at)
    x, value = _golden(low, high, at)
    x, value = np.where(seen > value, seen_x, x), np.maximum(seen, value)
    for k in range(low.size):
        peak, when = found[family[k]]
        if value[k] > peak[joint[k]]:
            peak[joint[k]], when[joint[k]] = value[k], x[k]
    return found


class _Evaluator:
    """The ratio of each bracket's constraint and joint at times (n_brackets, m), one batch."""

    def __init__(self, family: np.ndarray, joint: np.ndarray, ratios_at: RatiosAt):
        self.family, self.joint, self.ratios_at = family, joint, ratios_at

    def __call__(self, x: np.ndarray) -> np.ndarray:
        ratios = np.stack([np.asarray(r) for r in self.ratios_at(x.ravel())])
        rows = np.arange(x.size)
        m = x.shape[1]
        return ratios[np.repeat(self.family, m), rows, np.repeat(self.joint, m)].reshape(x.shape)


def _brackets(t: np.ndarray, ratio: np.ndarray, floor: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples' brackets [t[k-1], t[k+1]] around every sample k that is a local maximum of
    its joint's ratio (the first of a plateau) at or above ``floor`` or within
    :data:`REFINE_BAND` of the joint's largest, with that joint. Two samples closer than
    :data:`PIECE_GAP` of the span are the two sides of a discontinuity (a spline knot, where
    the jerk, so the voltage, may jump): a bracket stops there, and the last sample before it
    (the first after it) is a local maximum when it exceeds its one neighbour in its piece.
    """
    gap = np.diff(t) <= PIECE_GAP * (t[-1] - t[0])
    before = np.concatenate([[True], gap])  # no neighbour in the same piece on the left
    after = np.concatenate([gap, [True]])
    low_inf = np.full((1, ratio.shape[1]), -np.inf)
    left = np.where(before[:, None], -np.inf, np.vstack([low_inf, ratio[:-1]]))
    right = np.where(after[:, None], -np.inf, np.vstack([ratio[1:], low_inf]))
    high = (ratio >= floor) | (ratio >= ratio.max(axis=0) - REFINE_BAND)
    # > on the left: a plateau of equal samples counts once, by its first sample
    local = (ratio > left) & (ratio >= right) & high
    k, joint = np.nonzero(local)
    last = len(t) - 1
    low = np.where(before[k], t[k], t[np.maximum(k - 1, 0)])
    up = np.where(after[k], t[k], t[np.minimum(k + 1, last)])
    keep = up > low
    return low[keep], up[keep], joint[keep]


def _best_subinterval(low: np.ndarray, high: np.ndarray, at: _Evaluator
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each bracket narrowed to the two uniform steps around its best uniform sample, with
    that sample's time and ratio (a peak the golden section must beat).
    """
    steps = np.linspace(0.0, 1.0, BRACKET_SAMPLES + 1)
    x = low[:, None] + (high - low)[:, None] * steps[None, :]
    values = at(x)
    best = np.argmax(values, axis=1)
    rows = np.arange(len(low))
    return (x[rows, np.maximum(best - 1, 0)], x[rows, np.minimum(best + 1, BRACKET_SAMPLES)],
            x[rows, best], values[rows, best])


def _golden(low: np.ndarray, high: np.ndarray, at: _Evaluator
            ) -> tuple[np.ndarray, np.ndarray]:
    """Golden-section maximisation in every bracket at once; the best point seen in each
    (the ends included) and its ratio.
    """
    a, b = low.copy(), high.copy()
    c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    ends = at(np.column_stack([a, b, c, d]))
    fc, fd = ends[:, 2], ends[:, 3]
    best_x = np.where(ends[:, 0] >= ends[:, 1], a, b)
    best_f = np.maximum(ends[:, 0], ends[:, 1])
    for _ in range(GOLDEN_STEPS):
        left = fc >= fd  # the maximum lies in [a, d]
        better = np.where(left, fc, fd)
        best_x = np.where(better > best_f, np.where(left, c, d), best_x)
        best_f = np.maximum(best_f, better)
        a, b = np.where(left, a, c), np.where(left, d, b)
        new = np.where(left, b - _GOLDEN * (b - a), a + _GOLDEN * (b - a))
        f_new = at(new[:, None])[:, 0]
        c, d, fc, fd = (np.where(left, new, d), np.where(left, c, new),
                        np.where(left, f_new, fd), np.where(left, fc, f_new))
    for x, f in ((c, fc), (d, fd)):
        best_x = np.where(f > best_f, x, best_x)
        best_f = np.maximum(best_f, f)
    return best_x, best_f
