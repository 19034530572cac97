"""Shared fixtures: the paper's SCARA and its task-3 plan, the UR5 and its folded move, made once
per session (a Robot and a Solution are immutable)."""

from __future__ import annotations

import pathlib
import warnings

import pytest
from problems import SCARA_TASK3

import emtraj
from emtraj.model.robot import load_robot
from emtraj.planning.planner import DEFAULT_STARTS

SCARA_DIR = pathlib.Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"
UR5_DIR = SCARA_DIR.parent / "ur5"

#: The UR5's folded move of the README (pan, lift and elbow by 0.5 rad) [rad].
UR5_START = (0.0, -1.4, 2.4, -1.57, -1.57, 0.0)
UR5_GOAL = (0.5, -0.9, 1.9, -1.57, -1.57, 0.0)


@pytest.fixture(scope="session")
def scara():
    """The IRCCyN SCARA of Chettibi & Lemoine (2007), from its robot folder."""
    return load_robot(SCARA_DIR)


@pytest.fixture(scope="session")
def scara_task3_plan(scara):
    """Task 3 at μ = 1, quintic spline with 5 segments (the paper's Fig. 8), planned once for
    the planner, plot and audit tests."""
    return emtraj.plan(scara, *SCARA_TASK3, mu=1.0, spline="quintic", segments=5)


@pytest.fixture(scope="session")
def ur5_folded_plan():
    """The UR5's folded move at μ = 1, quintic spline with 3 segments, planned once, from the
    first starting guess (all four took 22 s of the suite)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's placeholder transmissions (test_real_arms)
        robot = load_robot(UR5_DIR)
    return emtraj.plan(robot, UR5_START, UR5_GOAL, mu=1.0, spline="quintic", segments=3,
                       starts=DEFAULT_STARTS[:1])
