"""The public audit of any trajectory (emtraj.audit_trajectory), a user's own constraint through
plan, audit and figure, solver options passed through, and what an infeasible plan reports."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from problems import SCARA_TASK3

import emtraj
from emtraj.constraints import Constraint, Samples
from emtraj.planning.planner import DEFAULT_STARTS


class JointTorque(Constraint):
    """|Γ| / Γ_max <= 1: a user's constraint on the joint torque, 3 N·m on every joint."""

    name = "joint_torque"
    equation = "user"
    description = "joint torque Γ [N·m] over 3 N·m"
    label = "joint torque"
    formula = "|Γ| / 3 N·m"

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        return s.torque / 3.0


class AuditOnly(Constraint):
    """Zero on the optimiser's grid, 2 on the audit's: no plan can pass the audit."""

    name = "audit_only"
    equation = "test"
    lower, upper = -1.0, 1.0

    def ratio(self, s: Samples) -> Any:
        """See :meth:`Constraint.ratio`."""
        return 0.0 * s.current if s.symbolic else 2.0 + 0.0 * s.current


def test_the_public_audit_reproduces_a_plans_own(scara_task3_plan):
    plan = scara_task3_plan
    again = emtraj.audit_trajectory(plan.robot, plan)
    assert again == plan.audit


def test_audit_of_samples_reads_the_kinematics_only(scara_task3_plan):
    plan = scara_task3_plan
    t = np.linspace(0.0, plan.duration, 3001)
    signals = plan.evaluate(t)
    # the electrical signals of the samples are ignored: recomputed from q, q̇, q̈, q⃛
    tampered = dataclasses.replace(signals, current=signals.current * 0.0)
    audit = emtraj.audit_trajectory(plan.robot, tampered, mu=plan.mu)
    by_hand = np.max(np.abs(signals.current) / plan.motors.current_limit, axis=0)
    for j, joint in enumerate(plan.robot.joint_names):
        check = next(c for c in audit.checks if c.constraint == "current" and c.joint == joint)
        assert check.ratio == pytest.approx(by_hand[j], rel=1e-12)
    # the same samples as a mapping, and the trajectory itself on the same times
    mapping = {k: getattr(signals, k) for k in ("t", "q", "qd", "qdd", "qddd")}
    assert emtraj.audit_trajectory(plan.robot, mapping, mu=plan.mu) == audit
    assert emtraj.audit_trajectory(plan.robot, plan, times=t, refine=False) == audit
    assert audit.n_points == len(t)
    # on the trajectory itself the peaks between those times are refined: never lower
    refined = emtraj.audit_trajectory(plan.robot, plan, times=t)
    assert all(r.ratio >= c.ratio for r, c in zip(refined.checks, audit.checks, strict=True))


def test_bad_samples_are_task_errors(scara):
    with pytest.raises(emtraj.TaskError, match="no 'qddd'"):
        emtraj.audit_trajectory(scara, {"t": [0, 1], "q": np.zeros((2, 2)),
                                        "qd": np.zeros((2, 2)), "qdd": np.zeros((2, 2))})
    with pytest.raises(emtraj.TaskError, match="one row per time"):
        emtraj.audit_trajectory(scara, {"t": [0.0, 1.0], **{k: np.zeros((3, 2)) for k in
                                                             ("q", "qd", "qdd", "qddd")}})


@pytest.fixture(scope="module")
def torque_limited(scara):
    planner = emtraj.Planner(scara, constraints=(*emtraj.DEFAULT_CONSTRAINTS, JointTorque()))
    return planner.plan(*SCARA_TASK3, mu=1.0, segments=3)


def test_a_users_constraint_is_planned_audited_and_drawn(torque_limited):
    plan = torque_limited
    assert any(isinstance(c, JointTorque) for c in plan.constraints)
    torque = plan.audit.worst("joint_torque")
    assert torque.ratio <= 1.0 + 1e-3 and torque.equation == "user"
    assert emtraj.audit_trajectory(plan.robot, plan) == plan.audit
    pytest.importorskip("matplotlib")
    figure = plan.plot(kind="binding")
    titles = [ax.get_title(loc="left") for ax in figure.axes]
    assert "joint torque (user)" in titles, titles
    assert "|Γ| / 3 N·m" in [ax.get_title(loc="right") for ax in figure.axes]


def test_solver_options_pass_through_and_failures_carry_the_statuses(scara):
    with pytest.raises(emtraj.InfeasibleTrajectoryError) as caught:
        emtraj.plan(scara, *SCARA_TASK3, mu=1.0, segments=3,
                    solver_options={"ipopt": {"max_iter": 1}})
    error = caught.value
    assert error.best_audit is None
    assert len(error.statuses) == len(DEFAULT_STARTS)
    assert set(error.statuses) == {"Maximum_Iterations_Exceeded"}, error.statuses


def test_an_infeasible_audit_is_carried_by_the_error(scara):
    planner = emtraj.Planner(scara, constraints=(*emtraj.DEFAULT_CONSTRAINTS, AuditOnly()))
    with pytest.raises(emtraj.InfeasibleTrajectoryError) as caught:
        planner.plan(*SCARA_TASK3, mu=1.0, segments=3, max_refinements=0)
    audit = caught.value.best_audit
    assert audit is not None and not audit.feasible
    assert audit.violations[0].constraint == "audit_only"
    assert audit.violations[0].ratio == pytest.approx(2.0)
    assert "Solve_Succeeded" in caught.value.statuses


def test_bad_derivatives_and_solvers_are_task_errors(scara):
    with pytest.raises(emtraj.SolverOptionError, match="unknown derivatives"):
        emtraj.plan(scara, *SCARA_TASK3, segments=3, derivatives="symbolic")
    with pytest.raises(ValueError, match="unknown solver 'snopt'"):
        emtraj.plan(scara, *SCARA_TASK3, segments=3, solver="snopt")
