"""The warm-start guard of emtraj.design.evaluate: a stored neighbour's path, time-scaled, that
passes the dense audit faster than the warm plan by more than GUARD_MARGIN proves the warm plan
a worse optimum; one that does not beat it by the margin proves nothing."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from emtraj.audit.dense import audit_trajectory
from emtraj.design.evaluate import GUARD_MARGIN, NeighbourStore, parameter_point
from emtraj.model.robot import load_robot
from emtraj.planning.paper import TASKS
from emtraj.planning.planner import Planner

SCARA_DIR = Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"


@pytest.fixture(scope="module")
def optimum():
    robot = load_robot(SCARA_DIR)
    return Planner(robot, duration_bounds=(0.01, 10.0)).plan(*TASKS[3], mu=1.0, segments=3)


def test_a_stretched_neighbour_proves_a_slow_warm_plan_worse(optimum):
    robot, params = optimum.robot, optimum.motors
    point = parameter_point(params)
    store = NeighbourStore()
    store.add(point, optimum)
    # a warm plan 10 % slower than the optimum on the same path: feasible (slower), worse
    slow = dataclasses.replace(optimum, duration=1.1 * optimum.duration)
    slow_audit = audit_trajectory(robot, slow, params, mu=1.0)
    assert slow_audit.feasible
    slow = dataclasses.replace(slow, audit=slow_audit, cost=slow_audit.cost)
    witness = store.witness(point, robot, params, 1.0, slow)
    assert witness is not None and witness.audit.feasible
    assert witness.duration == pytest.approx(slow.duration / (1 + GUARD_MARGIN), rel=1e-12)
    assert witness.cost <= slow.cost / (1 + GUARD_MARGIN)
    # the optimum itself: its own path at T_f / (1 + margin) breaks a limit (it is time-optimal)
    assert store.witness(point, robot, params, 1.0, optimum) is None
    assert NeighbourStore().witness(point, robot, params, 1.0, slow) is None
