"""derivatives="structured" and "pointwise": emtraj's Lagrangian Hessian and constraint Jacobian
of the spline NLP (the paper's quintic and the adaptive B-spline) and of the fine-mesh NLP equal
CasADi's own derivatives of the same NLP, at random primal, parameter and multiplier values
(every drive field, gear ratio and rotor inertia included, varied), on the UR5 (6 joints;
robots/ur5) and the SCARA."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import emtraj
import emtraj.support.threads
from emtraj.constraints import DEFAULT_CONSTRAINTS
from emtraj.design.study import _worker_setup
from emtraj.ocp import Task
from emtraj.ocp.options import derivative_mode
from emtraj.splines.bspline import BSplineFamily
from emtraj.support.threads import (
    DEFAULT_THREADS,
    MAX_POINT_THREADS,
    POINT_THREADS_ENV,
    THREADS_ENV,
    blas_threads,
    point_threads,
)

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
UR5 = ROBOTS / "ur5"

#: The constraints of eq. (14) without the limits over the whole move (the RMS current): the
#: adaptive levels' NLP until the audit finds the RMS current near its bound.
INSTANT = tuple(c for c in DEFAULT_CONSTRAINTS if not c.over_the_move)

#: Both are exact derivatives, evaluated in another order: rounding of sums over the grid points
#: of entries up to ~1e4 in size, so 1e-8 relative to the largest entry.
TOL_RELATIVE = 1e-8


@pytest.fixture(scope="module")
def transcription():
    with warnings.catch_warnings():  # the URDF's placeholder transmissions
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(UR5)
    ocp = emtraj.OptimalControlProblem(robot)
    return emtraj.SplineTranscription(ocp, emtraj.make_spline("quintic", 3), 4)


def random_point(transcription, seed: int):
    rng = np.random.default_rng(seed)
    robot = transcription.robot
    n_x = 1 + transcription.n_free
    x = np.concatenate([[rng.uniform(0.5, 2.0)], rng.uniform(-1.5, 1.5, n_x - 1)])
    start, goal = rng.uniform(-1.5, 1.5, (2, robot.dof))
    nominal = robot.motor_parameters
    # every drive field is a parameter, the gear ratio and rotor inertia too: vary them all
    fields = {f: np.asarray(getattr(nominal, f)) * rng.uniform(0.5, 1.5, robot.dof)
              for f in nominal.names()}
    # so that J_m·N² varies (the SCARA's table has its rotors in the links: J_m = 0)
    fields["rotor_inertia"] = fields["rotor_inertia"] + rng.uniform(1e-5, 1e-4, robot.dof)
    motors = emtraj.MotorParameters(**fields)
    p = transcription.parameters(Task(start, goal, rng.uniform(0.0, 1.0)), motors)
    lam_f = rng.uniform(0.1, 2.0)
    lam_g = rng.normal(size=transcription.nlp["g"].shape[0])
    return x, p, lam_f, lam_g


@pytest.fixture(scope="module")
def mesh(transcription):
    return emtraj.MeshTranscription(transcription.ocp, 6)


def casadi_derivatives(transcription):
    nlp = transcription.nlp
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    hessian = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
    return (ca.Function("casadi_jac_g", [x, p], [g, ca.jacobian(g, x)]),
            ca.Function("casadi_hess_l", [x, p, lam_f, lam_g], [hessian]))


def assert_equal_to_casadis(mine, nlp_owner, x, p, lam_f, lam_g):
    """``mine`` (``jac_g``, ``hess_lag``) equal CasADi's own derivatives of the same NLP."""
    jac, hess = casadi_derivatives(nlp_owner)
    g_mine, jac_mine = (np.asarray(ca.DM(v)) for v in mine["jac_g"](x, p))
    g_ref, jac_ref = (np.asarray(ca.DM(v)) for v in jac(x, p))
    np.testing.assert_allclose(g_mine, g_ref, rtol=0, atol=TOL_RELATIVE * np.max(np.abs(g_ref)))
    np.testing.assert_allclose(jac_mine, jac_ref, rtol=0,
                               atol=TOL_RELATIVE * np.max(np.abs(jac_ref)))
    hess_mine = np.asarray(ca.DM(mine["hess_lag"](x, p, lam_f, lam_g)))
    hess_ref = np.asarray(ca.DM(hess(x, p, lam_f, lam_g)))
    assert np.max(np.abs(hess_ref)) > 0
    np.testing.assert_allclose(hess_mine, hess_ref, rtol=0,
                               atol=TOL_RELATIVE * np.max(np.abs(hess_ref)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_structured_jacobian_and_hessian_equal_casadis(transcription, seed):
    x, p, lam_f, lam_g = random_point(transcription, seed)
    assert_equal_to_casadis(transcription.derivative_functions(), transcription, x, p, lam_f,
                            lam_g)


@pytest.mark.parametrize("seed", [0, 1])
def test_structured_mesh_derivatives_equal_casadis(mesh, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, mesh.n_variables)
    x[0] = rng.uniform(0.5, 2.0)  # T
    x[mesh.n_base:] = rng.uniform(0.1, 2.0, mesh.n_lifted)  # running sums of I² > 0
    p = mesh.parameters(rng.uniform(0.0, 1.0), mesh.robot.motor_parameters)
    lam_f = rng.uniform(0.1, 2.0)
    lam_g = rng.normal(size=mesh.blocks[-1].last)
    assert_equal_to_casadis(mesh.derivative_functions(), mesh, x, p, lam_f, lam_g)


def pointwise_case(robot_folder: str, breakpoints, extra=()):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(ROBOTS / robot_folder)
    ocp = emtraj.OptimalControlProblem(robot, INSTANT)
    family = BSplineFamily(5, np.asarray(breakpoints, float), 2)
    return emtraj.SplineTranscription(ocp, family, 4, extra)


@pytest.mark.parametrize("robot_folder, breakpoints, extra, seed", [
    # uneven spans, as the refinement makes them, and two audit points with zero weight
    ("scara_irccyn", [0.0, 0.1, 0.15, 0.4, 0.42, 0.7, 1.0], (0.123, 0.801), 0),
    ("scara_irccyn", [0.0, 0.5, 1.0], (), 1),
    ("ur5", [0.0, 0.2, 0.25, 0.6, 1.0], (0.33,), 2),
])
def test_pointwise_jacobian_and_hessian_equal_casadis(robot_folder, breakpoints, extra, seed):
    transcription = pointwise_case(robot_folder, breakpoints, extra)
    assert transcription.pointwise_available
    x, p, lam_f, lam_g = random_point(transcription, seed)
    assert_equal_to_casadis(transcription.pointwise_functions(), transcription, x, p, lam_f,
                            lam_g)


class RootMeanSpeed(emtraj.Constraint):
    """A user's limit over the whole move stated as a root of a mean (not a mean itself): its
    row couples every grid point through the square root."""

    name = "root_mean_speed"
    over_the_move = True
    lower = 0.0

    def ratio(self, s):
        return s.sqrt(s.mean(s.qd * s.qd)) / s.per_joint_row(s.motors.max_motor_speed)


def test_pointwise_derivatives_apply_to_local_rows_only(transcription):
    # the paper's quintic: every segment depends on every waypoint
    assert not transcription.pointwise_available
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(ROBOTS / "scara_irccyn")
    family = BSplineFamily.uniform(4, 5, 2)
    # the RMS current is a mean (squared, eq. 14f); a root of a mean over the move is not
    with_rms = emtraj.SplineTranscription(emtraj.OptimalControlProblem(robot), family, 4)
    assert with_rms.pointwise_available
    rooted = emtraj.SplineTranscription(
        emtraj.OptimalControlProblem(robot, INSTANT + (RootMeanSpeed(),)), family, 4)
    assert not rooted.pointwise_available
    with pytest.raises(emtraj.SolverOptionError, match="derivatives='pointwise' needs a B-spline"):
        rooted.solver("ipopt", derivatives="pointwise")


class NeighbourSpeed(emtraj.Constraint):
    """A user's constraint whose row at a grid point reads the next point too (the mean speed
    of two neighbours): one row per point, yet not one point's."""

    name = "neighbour_speed"

    def ratio(self, s):
        qd = s.qd
        following = ca.vertcat(qd[1:, :], qd[-1, :]) if s.symbolic else np.vstack(
            [qd[1:], qd[-1:]])
        return 0.5 * (qd + following) / s.per_joint(s.motors.max_motor_speed)


def test_rows_that_read_other_points_fall_back_to_casadis_derivatives():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(ROBOTS / "scara_irccyn")
    ocp = emtraj.OptimalControlProblem(robot, (*INSTANT, NeighbourSpeed()))
    transcription = emtraj.SplineTranscription(ocp, BSplineFamily.uniform(4, 5, 2), 4)
    assert transcription.pointwise_available  # one row per point: only evaluating tells
    with pytest.raises(emtraj.SolverOptionError, match="read other grid points"):
        transcription.pointwise_functions()
    with pytest.raises(emtraj.SolverOptionError, match="read other grid points"):
        transcription.solver("ipopt", derivatives="pointwise")
    # "auto" falls back to CasADi's own derivatives: the same run as asking for them
    task = Task(np.zeros(2), np.array([0.5, 0.3]), 1.0)
    guess = np.linspace(task.start, task.goal, transcription.spline.n_free + 2)[1:-1]
    runs = [transcription.solve(task, 1.0, guess, derivatives=d) for d in ("auto", "casadi")]
    assert all(r.success for r in runs), [r.status for r in runs]
    assert runs[0].iterations == runs[1].iterations
    assert runs[0].duration == pytest.approx(runs[1].duration, rel=1e-12)


def test_a_plan_takes_pointwise_derivatives_through_auto():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(ROBOTS / "scara_irccyn")
    with pytest.raises(emtraj.SolverOptionError, match="with derivatives='auto'"):
        emtraj.plan(robot, [0.0, 0.5], [0.7, 0.0], mu=0.6, derivatives="pointwise")


def test_the_solvers_blas_runs_one_thread_by_default(transcription):
    transcription.solver("ipopt", derivatives="casadi")
    threads = blas_threads()
    if threads is None:
        pytest.skip("this CasADi build bundles no OpenBLAS")
    expected = int(os.environ.get(THREADS_ENV) or DEFAULT_THREADS)
    assert threads == expected


@pytest.mark.parametrize("threads", ["1", "3"])
def test_point_threads_give_the_serial_derivatives_to_the_bit(monkeypatch, threads):
    # the per-point functions mapped over threads do each point's arithmetic as one thread
    # does: the same Hessian and Jacobian bit for bit (so the same IPOPT iterates), both equal
    # to CasADi's own
    monkeypatch.setattr(emtraj.support.threads, "MIN_THREADED_NONZEROS", 0)  # this small NLP too
    monkeypatch.setenv(POINT_THREADS_ENV, "1")
    serial = pointwise_case("ur5", [0.0, 0.3, 0.5, 1.0], (0.41,))
    monkeypatch.setenv(POINT_THREADS_ENV, threads)
    assert point_threads() == int(threads)
    mapped = pointwise_case("ur5", [0.0, 0.3, 0.5, 1.0], (0.41,))
    x, p, lam_f, lam_g = random_point(serial, 3)
    one, many = serial.pointwise_functions(), mapped.pointwise_functions()
    for name, args in (("hess_lag", (x, p, lam_f, lam_g)), ("jac_g", (x, p))):
        for a, b in zip(one[name].call(list(args)), many[name].call(list(args)), strict=True):
            assert np.array_equal(np.asarray(ca.DM(a)), np.asarray(ca.DM(b))), name
    assert_equal_to_casadis(many, mapped, x, p, lam_f, lam_g)


def test_point_maps_take_threads_only_for_enough_work(monkeypatch):
    x = ca.SX.sym("x", 3)
    point = ca.Function("point", [x], [ca.densify(ca.hessian(ca.sumsqr(ca.sin(x)), x)[0])])
    monkeypatch.setenv(POINT_THREADS_ENV, "2")
    small = emtraj.support.threads.point_map(point, 10)  # 90 non-zeros
    large = emtraj.support.threads.point_map(point, -(-emtraj.support.threads.MIN_THREADED_NONZEROS
    // 9))
    assert small.class_name() != "ThreadMap" and large.class_name() == "ThreadMap"
    monkeypatch.setenv(POINT_THREADS_ENV, "1")
    assert emtraj.support.threads.point_map(point, 10**5).class_name() != "ThreadMap"
    values = np.random.default_rng(0).normal(size=(3, 10))
    assert np.array_equal(np.asarray(small(values)), np.asarray(
        ca.Function.map(point, 10, "thread", 2)(values)))


def test_point_threads_default_to_the_cores_and_read_the_environment(monkeypatch):
    monkeypatch.delenv(POINT_THREADS_ENV, raising=False)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert point_threads() == max(1, min(cores or 1, MAX_POINT_THREADS))
    monkeypatch.setenv(POINT_THREADS_ENV, "2")
    assert point_threads() == 2
    monkeypatch.setenv(POINT_THREADS_ENV, "none")  # not a count: a warning, the default
    assert point_threads() == max(1, min(cores or 1, MAX_POINT_THREADS))


def test_a_design_studys_workers_take_one_point_thread_each(monkeypatch):
    # the workers fill the cores; a count the user set stands
    monkeypatch.delenv(POINT_THREADS_ENV, raising=False)
    _worker_setup()
    assert os.environ[POINT_THREADS_ENV] == "1" and point_threads() == 1
    monkeypatch.setenv(POINT_THREADS_ENV, "3")
    _worker_setup()
    assert point_threads() == 3


def test_the_derivative_modes_and_their_rule():
    assert derivative_mode("auto", "ipopt", 6, pointwise=True) == "pointwise"
    assert derivative_mode("auto", "ipopt", 2, pointwise=True) == "pointwise"
    assert derivative_mode("auto", "sqp", 2, pointwise=True) == "casadi"
    with pytest.raises(emtraj.SolverOptionError, match="needs solver='ipopt'"):
        derivative_mode("pointwise", "sqp", 2, pointwise=True)
    assert derivative_mode("auto", "ipopt", 6) == "structured"
    assert derivative_mode("auto", "ipopt", 2) == "casadi"
    assert derivative_mode("auto", "sqp", 6) == "casadi"
    assert derivative_mode("casadi", "ipopt", 6) == "casadi"
    with pytest.raises(emtraj.SolverOptionError, match="needs solver='ipopt'"):
        derivative_mode("structured", "sqp", 6)
    with pytest.raises(ValueError, match="unknown derivatives 'exact'; use 'auto', 'pointwise'"):
        derivative_mode("exact", "ipopt", 6)


def test_movable_rows_from_the_pointwise_jacobian_agree_with_a_difference():
    """The rows a decision variable moves (for the binding spans): one pointwise Jacobian
    evaluation against a one-sided difference in every variable. They agree but at the last
    grid point, where the rest-to-rest end (eq. 13) fixes the speed and the rows differ by
    round-off only: the difference sees its 1e-17 changes, the Jacobian's threshold not."""
    nlp = pointwise_case("scara_irccyn", [0.0, 0.1, 0.15, 0.4, 0.42, 0.7, 1.0])
    nlp.pointwise_functions()
    x, p, _, _ = random_point(nlp, 5)
    task = Task(np.zeros(2), np.ones(2), 1.0)
    mine = nlp.movable_rows(task, None, x)
    reference = nlp.movable_rows(task, None, x, difference=True)
    differ = np.flatnonzero(mine != reference)
    last = {b.last - 1 for b in nlp.blocks if b.last - b.first == nlp.n_points}
    assert set(differ.tolist()) <= last
    # the position rows at both ends are fixed by eq. (13): unmovable for both
    position = next(b for b in nlp.blocks if b.constraint == "position" and b.joint == 0)
    assert not mine[position.first] and not mine[position.last - 1]
    assert not reference[position.first] and not reference[position.last - 1]
    assert mine.sum() > 0.9 * mine.size


@pytest.mark.parametrize("robot_folder, seed", [("scara_irccyn", 8), ("ur5", 9)])
def test_pointwise_derivatives_take_the_rms_rows_as_sums(robot_folder, seed):
    """With the RMS current (eq. 14f) in the NLP, as mean(I²)/Ī_c² <= 1: its rows are the
    quadrature sums of one value per point, and the pointwise Jacobian and Hessian stay equal
    to CasADi's (uneven spans, an audit point of zero weight)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        robot = emtraj.load_robot(ROBOTS / robot_folder)
    ocp = emtraj.OptimalControlProblem(robot)  # every default constraint, the RMS current too
    family = BSplineFamily(5, np.array([0.0, 0.1, 0.15, 0.4, 0.42, 0.7, 1.0]), 2)
    nlp = emtraj.SplineTranscription(ocp, family, 4, (0.3,))
    rms = [b for b in nlp.blocks if b.constraint == "rms_current"]
    assert len(rms) == robot.dof and all(b.last - b.first == 1 for b in rms)
    assert nlp.pointwise_available
    assert derivative_mode("auto", "ipopt", robot.dof, pointwise=True) == "pointwise"
    x, p, lam_f, lam_g = random_point(nlp, seed)
    assert_equal_to_casadis(nlp.pointwise_functions(), nlp, x, p, lam_f, lam_g)
