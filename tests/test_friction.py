"""Coulomb friction under the exact (set-valued) model (issue 9): the NLP's envelope, the audit
at rest and at velocity reversals, the motor table's [friction] section, and plans that keep
their limits with the full breakaway friction counted.

Independent figures: closed forms on a double integrator (unit inertia, K = 1 N·m/A), and
``tests/exact_model.py`` (numeric Pinocchio, sign(q̇) friction, both extremes at rest).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from exact_model import exact_ratios, solution_exact_ratios
from problems import double_integrator

import emtraj
from emtraj.errors import MotorTableError, TaskError
from emtraj.model.friction import FrictionModel, smoothstep

# -- the NLP's envelope -------------------------------------------------------------------------


@pytest.mark.parametrize("delta", [0.01, 0.001])
def test_the_nlp_envelope_contains_the_exact_friction_and_is_c2(delta):
    v = ca.SX.sym("v")
    envelope = FrictionModel("exact", rest_band=delta).envelope(v)
    functions = []
    for s in (envelope.low, envelope.high):
        first = ca.jacobian(s, v)
        functions.append(ca.Function("s", [v], [s, first, ca.jacobian(first, v)]))
    speeds = np.concatenate([np.linspace(-3 * delta, 3 * delta, 601), [0.0, delta, -delta]])
    for x in speeds:
        low, high = (float(f(x)[0]) for f in functions)
        # [s_lo, s_hi] ⊇ Sign(v): the sign moving, all of [-1, 1] at rest
        assert low <= -1.0 + 1e-15 if x == 0 else low <= np.sign(x) + 1e-15, (x, low)
        assert high >= 1.0 - 1e-15 if x == 0 else high >= np.sign(x) - 1e-15, (x, high)
        if abs(x) >= delta:
            assert low == high == np.sign(x), (x, low, high)
    # C² where the pieces join (v = -δ, 0, δ): value, slope and curvature agree on both sides
    h = 1e-9 * delta
    for f in functions:
        for join in (-delta, 0.0, delta):
            left, right = (np.array([float(y) for y in f(join + side)]) for side in (-h, h))
            np.testing.assert_allclose(left, right, atol=1e-5 / delta**2, err_msg=str(join))
    # the smoothstep's own closed form
    np.testing.assert_allclose(smoothstep(np.array([0.0, 0.5, 1.0, 2.0])), [0.0, 0.5, 1.0, 1.0])


def test_the_exact_envelope_at_numbers():
    envelope = FrictionModel().envelope(np.array([-2.0, -1e-12, 0.0, 3e-10, 1e-6]))
    np.testing.assert_array_equal(envelope.low, [-1.0, -1.0, -1.0, -1.0, 1.0])
    np.testing.assert_array_equal(envelope.high, [-1.0, 1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(envelope.nominal, [-1.0, 0.0, 0.0, 0.0, 1.0])


def test_friction_model_refuses_bad_values():
    for kwargs, match in (({"kind": "stribeck"}, "unknown friction model"),
                          ({"rest_band": 0.0}, "rest_band"), ({"smoothing": -1.0}, "smoothing"),
                          ({"flip": "transient"}, "flip")):
        with pytest.raises(TaskError, match=match):
            FrictionModel(**kwargs)


# -- the motor table and the API ------------------------------------------------------------------


def test_the_motor_table_selects_the_friction_model(tmp_path):
    smooth = double_integrator(tmp_path / "smooth", 4.0, coulomb=1.0,
                               friction='[friction]\nmodel = "smooth"\nsmoothing = 0.02\n')
    assert emtraj.load_robot(smooth).friction == FrictionModel("smooth", smoothing=0.02)
    band = double_integrator(tmp_path / "band", 4.0, friction="[friction]\nrest_band = 0.002\n")
    assert emtraj.load_robot(band).friction == FrictionModel("exact", rest_band=0.002)
    plain = double_integrator(tmp_path / "plain", 4.0)
    assert emtraj.load_robot(plain).friction == FrictionModel()
    # the API overrides the table: friction= and the former friction_smoothing=
    assert emtraj.load_robot(smooth, friction=FrictionModel()).friction.exact
    assert emtraj.load_robot(band, friction_smoothing=0.1).friction == FrictionModel(
        "smooth", smoothing=0.1)
    with pytest.raises(TaskError, match="not both"):
        emtraj.load_robot(band, friction=FrictionModel(), friction_smoothing=0.1)
    robot = emtraj.load_robot(plain)
    assert robot.with_friction_smoothing(0.3).friction == FrictionModel("smooth", smoothing=0.3)
    assert robot.with_friction(FrictionModel(rest_band=0.05)).friction.rest_band == 0.05


@pytest.mark.parametrize(
    ("section", "field", "problem"),
    [
        ('[friction]\nmodel = "stribeck"\n', "friction.model", "'exact' or 'smooth'"),
        ("[friction]\nrest_band = -0.01\n", "friction.rest_band", "> 0"),
        ('[friction]\nsmoothing = "wide"\n', "friction.smoothing", "> 0"),
        ("[friction]\nepsilon = 0.05\n", "friction.epsilon", "unknown field"),
        ("friction = 3\n", "friction", "expected a [friction] section"),
    ],
)
def test_a_bad_friction_section_is_named(tmp_path, section, field, problem):
    # a top-level key must come before the first table
    folder = double_integrator(tmp_path / "bad", 4.0)
    table = folder / "motors.toml"
    text = table.read_text()
    table.write_text(section + text if not section.startswith("[") else text + section)
    with pytest.raises(MotorTableError) as raised:
        emtraj.load_robot(folder)
    message = str(raised.value)
    assert str(table) in message and f"field '{field}'" in message and problem in message, message


# -- the audit at rest and at reversals ---------------------------------------------------------


def _falling_acceleration(t, peak, t1):
    """q̈ = peak·(1 − t/t1) from rest: the largest acceleration at t = 0⁺, where q̇ ≈ 0."""
    qdd = peak * (1.0 - t / t1)
    qd = peak * (t - t**2 / (2 * t1))
    q = peak * (t**2 / 2 - t**3 / (6 * t1))
    qddd = np.full_like(t, -peak / t1)
    return {"t": t, "q": q[:, None], "qd": qd[:, None], "qdd": qdd[:, None],
            "qddd": qddd[:, None]}


def test_a_trajectory_at_the_limit_with_smoothed_friction_fails_the_exact_audit(tmp_path):
    """I = q̈ + F_c·tanh(q̇/ε) peaks at exactly Ī (at t = 0); the exact model adds the full F_c
    as soon as the joint moves: Ī + F_c at t → 0⁺."""
    current, coulomb = 4.0, 1.0
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", current, coulomb=coulomb))
    samples = _falling_acceleration(np.linspace(0.0, 0.01, 2001), current, 0.01)
    smooth = emtraj.evaluate_signals(
        robot, robot.motor_parameters, samples["t"], samples["q"], samples["qd"],
        samples["qdd"], samples["qddd"], friction=FrictionModel("smooth", smoothing=0.05),
    )
    assert np.max(np.abs(smooth.current)) / current == pytest.approx(1.0, abs=1e-12)
    audit = emtraj.audit_trajectory(robot, samples)
    worst = audit.worst("current")
    assert not audit.feasible and worst.violated
    # at t = 0 the joint is at rest (any friction up to F_c): (Ī + F_c)/Ī; just after, moving
    assert worst.ratio == pytest.approx((current + coulomb) / current, rel=1e-12)
    assert worst.time == 0.0
    independent = exact_ratios(robot, robot.motor_parameters, *(
        samples[k] for k in ("t", "q", "qd", "qdd", "qddd")))
    assert independent["current"] == pytest.approx(worst.ratio, rel=1e-12)
    assert samples["qd"][1, 0] > 0 and (samples["qdd"][1, 0] + coulomb) / current > 1.24


@pytest.mark.parametrize("points", [401, 400])  # reversal samples at rest / straddled
def test_a_velocity_reversal_is_what_the_audit_reports(tmp_path, points):
    """q = A sin(ωt): q̇ reverses at t = 0.25 s and 0.75 s. The flips are excluded from dI/dt
    (eq. 14e) and from L·dI/dt (eq. 14d) and listed with ΔI = 2·F_c/K and
    t_flip = max(L·ΔI / headroom, ΔI / dĪ_A)."""
    fc, fv, ell, limit_u, limit_rate, limit_i = 1.0, 0.2, 0.01, 10.0, 1e12, 25.0
    robot = emtraj.load_robot(double_integrator(
        tmp_path / "di", limit_i, coulomb=fc, viscous=fv, inductance=ell, voltage=limit_u,
        current_rate=limit_rate))
    amplitude, omega = 0.5, 2 * np.pi
    t = np.linspace(0.0, 1.0, points)
    q = amplitude * np.sin(omega * t)
    qd = amplitude * omega * np.cos(omega * t)
    qdd = -amplitude * omega**2 * np.sin(omega * t)
    qddd = -amplitude * omega**3 * np.cos(omega * t)
    samples = {"t": t, "q": q[:, None], "qd": qd[:, None], "qdd": qdd[:, None],
               "qddd": qddd[:, None]}
    audit = emtraj.audit_trajectory(robot, samples)

    # the smooth part only: dI/dt = (J q⃛ + F_v q̈)/K, J = 1, K = 1
    rate = qddd + fv * qdd
    assert audit.worst("current_rate").ratio == pytest.approx(
        np.max(np.abs(rate)) / limit_rate, rel=1e-12)
    # the current: sign(q̇) moving, both extremes at rest
    rigid = qdd + fv * qd
    at_rest = np.abs(qd) <= 1e-9
    current = np.where(at_rest, np.abs(rigid) + fc, np.abs(rigid + fc * np.sign(qd)))
    assert audit.worst("current").ratio == pytest.approx(np.max(current) / limit_i, rel=1e-12)
    assert at_rest.sum() == (2 if points == 401 else 0)
    # the voltage: U = L dI/dt + R I + K q̇ at either friction extreme, R = 1e-3 Ω
    u = [ell * rate + 1e-3 * (rigid + fc * s) + qd
         for s in (np.where(at_rest, -1.0, np.sign(qd)), np.where(at_rest, 1.0, np.sign(qd)))]
    assert audit.worst("voltage").ratio == pytest.approx(
        np.max(np.maximum(np.abs(u[0]), np.abs(u[1]))) / limit_u, rel=1e-12)

    # the flips: + → − at 0.25 s (the current falls by ΔI), − → + at 0.75 s (it rises)
    assert [f.joint for f in audit.flips] == ["axis", "axis"]
    delta = 2 * fc
    for flip, root, rising in zip(audit.flips, (0.25, 0.75), (False, True), strict=True):
        assert flip.time == pytest.approx(root, abs=1e-6), flip
        assert flip.delta_current == pytest.approx(delta, rel=1e-15)
        near = np.flatnonzero(np.abs(t - root) <= 1.0 / (points - 1) + 1e-12)
        span = np.concatenate([u[0][near], u[1][near]])
        headroom = limit_u - span.max() if rising else limit_u + span.min()
        assert flip.voltage_headroom == pytest.approx(headroom, rel=1e-12)
        assert flip.flip_time == pytest.approx(
            max(ell * delta / headroom, delta / limit_rate), rel=1e-12)
    # the same under the independent exact-model checker (numeric Pinocchio)
    independent = exact_ratios(robot, robot.motor_parameters, t, *(
        samples[k] for k in ("q", "qd", "qdd", "qddd")))
    for name, check in audit.worst_by_constraint().items():
        # the RMS current: sign(0) = 0 at the two samples at rest here, sign(1e-16) = 1 there
        tolerance = 1e-3 if name == "rms_current" else 1e-9
        if name != "position":
            assert independent[name] == pytest.approx(check.ratio, rel=tolerance), name


# -- plans ---------------------------------------------------------------------------------------


def test_a_plan_from_rest_counts_the_full_breakaway_friction(tmp_path):
    """A double integrator (J = 1, K = 1) with F_c = 1 N·m and Ī = 4 A: while moving forward
    the friction is +F_c, so the fastest rest-to-rest move of d accelerates at (Ī·K − F_c)/J and
    brakes at (Ī·K + F_c)/J: T* = sqrt(2 d (1/a₁ + 1/a₂)). The plan stays above it, within 10 %
    with 8 segments, and its current at t → 0⁺ stays within Ī with the full F_c counted."""
    current, coulomb, distance = 4.0, 1.0, 1.0
    robot = emtraj.load_robot(double_integrator(tmp_path / "di", current, coulomb=coulomb))
    accelerate, brake = current - coulomb, current + coulomb
    optimum = math.sqrt(2 * distance * (1 / accelerate + 1 / brake))
    solution = emtraj.plan(robot, [0.0], [distance], mu=1.0, segments=8)
    assert solution.feasible, solution.audit.violations
    assert optimum * (1 - 5e-4) <= solution.duration <= 1.10 * optimum, solution.duration
    # t → 0⁺: J q̈ + F_c <= Ī K (within the audit's tolerance)
    early = solution.evaluate(np.geomspace(1e-7, 1e-2, 50) * solution.duration)
    assert np.all(early.qd[:, 0] > 0)
    assert np.max(early.qdd[:, 0] + coulomb) <= current * (1 + 1e-3), early.qdd[:, 0].max()
    independent = solution_exact_ratios(solution)
    assert independent["current"] <= 1 + 1e-3, independent
    assert independent["current"] == pytest.approx(solution.audit.worst("current").ratio,
                                                   abs=2e-3)


def test_the_smooth_model_is_still_audited_under_the_exact_model(tmp_path):
    """A plan made with tanh(q̇/ε) friction is feasible only if it holds under the exact model."""
    robot = emtraj.load_robot(
        double_integrator(tmp_path / "di", 4.0, coulomb=1.0), friction_smoothing=0.05)
    try:
        solution = emtraj.plan(robot, [0.0], [1.0], mu=1.0, segments=4)
    except emtraj.InfeasibleTrajectoryError as exc:
        assert exc.best_audit is not None and not exc.best_audit.feasible
        return
    assert solution.feasible
    assert solution_exact_ratios(solution)["current"] <= 1 + 1e-3
