"""Starting points of the fine-mesh reference: first guesses and mesh-to-mesh warm starts.

A mesh starts from a minimum-jerk profile, from a spline plan, or from the previous (coarser)
mesh's solution: its primal values, which the finer mesh represents exactly (every old interval
is two new ones with the same jerk), and its multipliers, interpolated.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import TaskError
from ..model.motors import MotorParameters
from ..ocp import Task, estimate_duration
from ..transcription import MeshTranscription, evaluate_piecewise

#: Normalised node states: T [s], Z (3n, N + 1) and W (n, N).
MeshGuess = tuple[float, np.ndarray, np.ndarray]


def guess_from_samples(
    nodes: np.ndarray, duration: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> MeshGuess:
    """Normalised node states from physical samples at the nodes; each interval's jerk takes the
    acceleration from one node to the next (so q̈ is continuous, and q, q̇ nearly).
    """
    p, dp, ddp = q, qd * duration, qdd * duration**2
    w = np.diff(ddp, axis=0) / np.diff(nodes)[:, None]
    return duration, np.hstack([p, dp, ddp]).T, w.T


def minimum_jerk_guess(mesh: MeshTranscription, task: Task, motors: MotorParameters) -> MeshGuess:
    """The minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ with the kinematic estimate of T_f."""
    nodes = mesh.nodes
    duration = estimate_duration(mesh.robot, task, motors)
    s = nodes[:, None]
    delta = (task.goal - task.start)[None, :]
    q = task.start[None, :] + (10 * s**3 - 15 * s**4 + 6 * s**5) * delta
    qd = (30 * s**2 - 60 * s**3 + 30 * s**4) * delta / duration
    qdd = (60 * s - 180 * s**2 + 120 * s**3) * delta / duration**2
    return guess_from_samples(nodes, duration, q, qd, qdd)


def trajectory_guess(mesh: MeshTranscription, initial: Any) -> MeshGuess:
    """The node states of a time-indexed trajectory (an :class:`emtraj.Solution`: ``duration``
    [s] and ``evaluate(t)``) at the mesh's nodes.
    """
    if not (hasattr(initial, "duration") and hasattr(initial, "evaluate")):
        raise TaskError(
            "initial must be an emtraj.Solution (or a ReferenceSolution), got "
            f"{type(initial).__name__}"
        )
    duration = float(initial.duration)
    samples = initial.evaluate(mesh.nodes * duration)
    return guess_from_samples(mesh.nodes, duration, samples.q, samples.qd, samples.qdd)


def resample(
    old_nodes: np.ndarray, duration: float, states: tuple[np.ndarray, ...], nodes: np.ndarray
) -> MeshGuess:
    """A mesh solution on other nodes: exact when every old node is a new node (N doubled).

    ``states`` are the old normalised node states p, p', p'' (N + 1, n) and jerks (N, n).
    """
    p, dp, ddp, w = states
    new = evaluate_piecewise(old_nodes, p, dp, ddp, w, nodes)
    midpoints = (nodes[:-1] + nodes[1:]) / 2
    jerk = evaluate_piecewise(old_nodes, p, dp, ddp, w, midpoints)[3]
    return duration, np.hstack(new[:3]).T, jerk.T


def transfer_multipliers(
    mesh: MeshTranscription, other: MeshTranscription, lam_x: np.ndarray, lam_g: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Multipliers of ``other``'s solution, carried to ``mesh``.

    The continuity multipliers approximate the costate and the running sums' a constant: both
    are interpolated as they are. A path constraint's multiplier at a node is a density times
    the node's quadrature weight, so the density is interpolated. The bound multipliers of the
    fixed end states (eq. 13) and of T are kept; the rest start at 0.
    """
    new_lam_g = np.zeros(mesh.blocks[-1].last)
    old_mid = (other.nodes[:-1] + other.nodes[1:]) / 2
    new_mid = (mesh.nodes[:-1] + mesh.nodes[1:]) / 2
    for mine, theirs in zip(mesh.blocks, other.blocks, strict=True):
        old = lam_g[theirs.first:theirs.last]
        if mine.kind == "interval":
            old = old.reshape((theirs.width, other.intervals), order="F")
            new = np.array([np.interp(new_mid, old_mid, row) for row in old]).ravel(order="F")
        elif mine.kind == "node":
            new = np.interp(mesh.nodes, other.nodes, old / other.weights) * mesh.weights
        elif mine.kind == "inner":  # inner nodes, each of weight Δ
            new = np.interp(mesh.nodes[1:-1], other.nodes[1:-1], old * other.intervals)
            new = new / mesh.intervals
        elif mine.kind == "move":
            new = old
        else:  # running sums
            old = old.reshape((theirs.width, other.intervals + 1), order="F")
            new = np.array([np.interp(mesh.nodes, other.nodes, row) for row in old])
            new = new.ravel(order="F")
        new_lam_g[mine.first:mine.last] = new
    new_lam_x = np.zeros(mesh.n_variables)
    states = 3 * mesh.robot.dof
    new_lam_x[0] = lam_x[0]
    new_lam_x[1:1 + states] = lam_x[1:1 + states]
    new_lam_x[mesh.last_node:mesh.last_node + states] = (
        lam_x[other.last_node:other.last_node + states]
    )
    return new_lam_x, new_lam_g
