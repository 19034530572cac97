"""The trajectory a simulated robot is asked to follow: q_d(t), q̇_d(t), q̈_d(t) at any time.

It comes from an emtraj plan (evaluated exactly from its spline, as the paper's controller did,
sec. V), or from any time-indexed joint trajectory: arrays, or a CSV file with a ``t`` column and
``<joint>.q`` columns (optionally ``<joint>.qd`` and ``<joint>.qdd``), e.g. a TOPP-RA result or a
robot controller's log. Missing derivatives come from an interpolating spline of the samples:

- ``q``, ``qd`` and ``qdd`` given: the quintic Hermite interpolant through all three
  (:meth:`scipy.interpolate.BPoly.from_derivatives`), exact at every sample;
- ``q`` and ``qd``: the cubic Hermite interpolant (:class:`scipy.interpolate.CubicHermiteSpline`);
- ``q`` only: the quintic not-a-knot interpolating spline
  (:func:`scipy.interpolate.make_interp_spline`, degree 5), whose derivatives are taken exactly.

Before its first sample the trajectory is at its first position; after its last (the transfer
time T_f) it holds its last position at rest, as a plan holds its goal.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.interpolate import BPoly, CubicHermiteSpline, make_interp_spline

from ..io.sampled import read_trajectory_columns
from ..support.parsing import check_number
from .errors import SimulationInputError

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..planning.solution import Solution

#: Kinematics at times t: (q, q̇, q̈), each (len(t), n_joints) [rad, rad/s, rad/s² or m, m/s, m/s²].
Kinematics = tuple[np.ndarray, np.ndarray, np.ndarray]

#: Positions-only trajectories need this many samples for the degree-5 interpolating spline.
MIN_SAMPLES_FOR_QUINTIC = 6


@dataclass(frozen=True, eq=False)
class DesiredTrajectory:
    """q_d, q̇_d, q̈_d of every joint at any time t [s] in [0, ∞)."""

    joint_names: tuple[str, ...]
    duration: float
    """T_f [s]: the time of the last sample (the plan's transfer time); held at rest after it."""
    source: str
    """What it was made from, for reports (a plan, a file, arrays)."""
    derivatives: str
    """How q̇_d and q̈_d were obtained, for reports."""
    evaluator: Callable[[np.ndarray], Kinematics]
    """t [s] in [0, T_f] (1-D array) -> (q, q̇, q̈)."""
    solution: Solution | None = None
    """The emtraj plan it evaluates, if it is one (its planned currents and voltages are
    plotted beside the simulated ones)."""
    speed: float = 1.0
    """Time-scaling factor s: q_d(t) = q_plan(s·t) (1: as planned)."""

    def evaluate(self, t) -> Kinematics:
        """(q, q̇, q̈) at times t [s] (scalar or 1-D array), each (len(t), n_joints)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        inside = np.clip(t, 0.0, self.duration)
        q, qd, qdd = (np.array(x, dtype=float) for x in self.evaluator(inside))
        after = t > self.duration
        qd[after] = 0.0
        qdd[after] = 0.0
        return q, qd, qdd

    def time_scaled(self, speed: float) -> DesiredTrajectory:
        """The same path played ``speed`` times as fast: q(t) = q_d(s t), q̇ = s q̇_d(s t),
        q̈ = s² q̈_d(s t), over T_f / s. ``speed`` > 1 is faster.
        """
        speed = check_number(speed, "time scaling: speed", SimulationInputError, low=0.0,
                             low_open=True, expected="a speed factor")
        inner = self.evaluator

        def scaled(t: np.ndarray) -> Kinematics:
            q, qd, qdd = inner(np.clip(t * speed, 0.0, self.duration))
            return q, np.asarray(qd) * speed, np.asarray(qdd) * speed**2

        return dataclasses.replace(
            self, duration=self.duration / speed, evaluator=scaled,
            speed=self.speed * speed, source=f"{self.source}, played {speed:g}x as fast",
        )

    @classmethod
    def from_solution(cls, solution: Solution) -> DesiredTrajectory:
        """An emtraj plan, evaluated exactly from its spline (eq. 15) at any time."""

        def evaluate(t: np.ndarray) -> Kinematics:
            samples = solution.evaluate(t)
            return samples.q, samples.qd, samples.qdd

        return cls(
            joint_names=tuple(solution.robot.joint_names), duration=float(solution.duration),
            source=(f"emtraj plan ({solution.spline_kind} spline, {solution.segments} segments, "
                    f"mu = {solution.mu:g}, T_f = {solution.duration:.4f} s)"),
            derivatives="exact, from the plan's spline",
            evaluator=evaluate, solution=solution,
        )

    @classmethod
    def from_arrays(
        cls,
        t,
        q,
        qd=None,
        qdd=None,
        *,
        joint_names: Sequence[str],
        source: str = "arrays",
    ) -> DesiredTrajectory:
        """A sampled trajectory: ``t`` [s] (n_samples,), strictly increasing, and ``q``
        (n_samples, n_joints) [rad or m]; ``qd`` [rad/s or m/s] and ``qdd`` [rad/s² or m/s²]
        optional (see the module docstring for the interpolation). Times are shifted so that the
        first sample is at t = 0.
        """
        names = tuple(joint_names)
        t = _finite_array(t, "t", source, names, (None,))
        if t.size < 2:
            raise SimulationInputError(
                f"{source}: the trajectory has {t.size} sample(s); expected at least 2"
            )
        steps = np.diff(t)
        if not np.all(steps > 0):
            i = int(np.flatnonzero(steps <= 0)[0])
            raise SimulationInputError(
                f"{source}: column 't' is not strictly increasing: sample {i + 1} at "
                f"{t[i + 1]!r} s follows sample {i} at {t[i]!r} s; sort the rows by time and "
                "remove duplicate times"
            )
        shape = (t.size, len(names))
        q = _finite_array(q, "q", source, names, shape)
        qd = None if qd is None else _finite_array(qd, "qd", source, names, shape)
        qdd = None if qdd is None else _finite_array(qdd, "qdd", source, names, shape)
        if qdd is not None and qd is None:
            raise SimulationInputError(
                f"{source}: accelerations (qdd) are given without velocities (qd); give both or "
                "only positions"
            )
        shift = float(t[0])
        t = t - shift
        evaluate, how = _interpolant(t, q, qd, qdd, source)
        if shift != 0.0:
            how += f"; times shifted by {-shift:g} s to start at 0"
        return cls(joint_names=names, duration=float(t[-1]), source=source, derivatives=how,
                   evaluator=evaluate)


def _interpolant(t, q, qd, qdd, source: str) -> tuple[Callable[[np.ndarray], Kinematics], str]:
    if qd is not None and qdd is not None:
        polys = [BPoly.from_derivatives(t, np.column_stack([q[:, j], qd[:, j], qdd[:, j]]))
                 for j in range(q.shape[1])]
        rates = [(p, p.derivative(1), p.derivative(2)) for p in polys]

        def hermite5(x: np.ndarray) -> Kinematics:
            return tuple(np.column_stack([r[k](x) for r in rates]) for k in range(3))  # type: ignore[return-value]

        return hermite5, "q, qd and qdd given; quintic Hermite interpolation between samples"
    if qd is not None:
        spline = CubicHermiteSpline(t, q, qd, axis=0)
        velocity, acceleration = spline.derivative(1), spline.derivative(2)

        def hermite3(x: np.ndarray) -> Kinematics:
            return spline(x), velocity(x), acceleration(x)

        return hermite3, "q and qd given; qdd from the cubic Hermite interpolant"
    if t.size < MIN_SAMPLES_FOR_QUINTIC:
        raise SimulationInputError(
            f"{source}: {t.size} samples of positions only; the degree-5 interpolating spline "
            f"that gives velocities and accelerations needs at least {MIN_SAMPLES_FOR_QUINTIC} "
            "(or give qd and qdd)"
        )
    bspline = make_interp_spline(t, q, k=5, axis=0)
    velocity_b, acceleration_b = bspline.derivative(1), bspline.derivative(2)

    def quintic(x: np.ndarray) -> Kinematics:
        return bspline(x), velocity_b(x), acceleration_b(x)

    return quintic, "q only; qd and qdd from the quintic (not-a-knot) interpolating spline"


def _finite_array(values, column: str, source: str, names: tuple[str, ...],
                  shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise SimulationInputError(f"{source}: '{column}' is not an array of numbers") from None
    if array.ndim == 1 and len(shape) == 2 and shape[1] == 1:
        array = array[:, None]
    if array.ndim != len(shape) or any(s is not None and a != s
                                       for a, s in zip(array.shape, shape, strict=True)):
        expected = "(n_samples,)" if len(shape) == 1 else f"(n_samples, {shape[1]})"
        raise SimulationInputError(
            f"{source}: '{column}' has shape {array.shape}, expected {expected} for the joints "
            f"({', '.join(names)})"
        )
    bad = ~np.isfinite(array)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        where = column
        if array.ndim == 2:
            where = f"{names[int(np.argwhere(bad)[0][1])]}.{column}"
        raise SimulationInputError(
            f"{source}: column '{where}' has the non-finite value {array[bad][0]!r} at sample "
            f"{row}; expected finite numbers in SI units"
        )
    return array


def read_trajectory_csv(path: str | Path, robot: Robot) -> DesiredTrajectory:
    """A trajectory CSV (:func:`read_trajectory_columns`) as a :class:`DesiredTrajectory`."""
    t, given = read_trajectory_columns(path, robot)
    return DesiredTrajectory.from_arrays(
        t, given["q"], given.get("qd"), given.get("qdd"),
        joint_names=robot.joint_names, source=str(path),
    )
