"""Tests of emtraj.splines.polynomial: quintic and Lin-Chang-Luh cubic splines (Chettibi & Lemoine
2007).

Tolerances are relative. In normalised time tau = t / T a spline whose waypoints are of size
``wscale`` has a k-th derivative of natural size ``wscale / h_min**k`` (``h_min``: the shortest
knot gap), so a k-th derivative error is compared with that scale (``deriv_scale``); in real time
the scale is further divided by ``T**k``.
"""

from __future__ import annotations

import zlib
from math import factorial

import casadi
import numpy as np
import pytest
from scipy.interpolate import CubicSpline as ScipyCubicSpline
from scipy.interpolate import make_interp_spline

from emtraj.splines.polynomial import (
    CubicSpline,
    QuinticSpline,
    Spline,
    make_spline,
)

#: Residuals of the defining linear system (interpolation, boundary, continuity): the solve is
#: backward stable, so they are a few eps (2.2e-16) times the entries; 1e-12 leaves a margin of
#: ~50 for the sums of up to 6 terms with binomial weights up to 10.
TOL_SYSTEM = 1e-12
#: Against SciPy's independent B-spline construction: both are exact up to the conditioning of
#: their systems (ours below 2e4, SciPy's collocation matrix similar), so ~1e-12 expected; 1e-9.
TOL_SCIPY = 1e-9
#: Identities that are the same floating-point operations in another order (time scaling).
TOL_SAME = 1e-13
#: CasADi symbolic paths against NumPy: CasADi's own QR on the symbolic system instead of LAPACK
#: LU, so differences of order cond * eps ~ 1e-12.
TOL_CASADI = 1e-10
#: Central differences with step FD_STEP * T. Their error is bounded by the truncation term
#: step**2 / 6 * max|q^(k+3)| plus the rounding term eps * max|q^(k)| / step, with the maxima
#: measured on a dense grid; the test allows FD_SAFETY times that bound.
FD_STEP = 1e-6
FD_SAFETY = 10.0

KINDS = {"quintic": QuinticSpline, "cubic": CubicSpline}
N_JOINTS = 3


def rng_for(case: str) -> np.random.Generator:
    """A generator seeded from the case name, so every case is reproducible on its own."""
    return np.random.default_rng(zlib.crc32(case.encode()))


def random_fractions(rng: np.random.Generator, segments: int) -> np.ndarray:
    """Strictly increasing knot fractions from exactly 0 to exactly 1, gaps within a factor 4."""
    gaps = rng.uniform(1.0, 4.0, segments)
    s = np.concatenate([[0.0], np.cumsum(gaps) / gaps.sum()])
    s[-1] = 1.0
    return s


def make_case(kind: str, segments: int, knots: str):
    case = f"{kind} l={segments} {knots} knots"
    rng = rng_for(case)
    fractions = None if knots == "uniform" else random_fractions(rng, segments)
    spline = KINDS[kind](segments, fractions)
    w = rng.uniform(-2.0, 2.0, (spline.n_waypoints, N_JOINTS))
    return case, rng, spline, w


def deriv_scale(spline: Spline, w: np.ndarray, k: int) -> float:
    return float(np.abs(w).max()) / float(np.diff(spline.knot_fractions).min()) ** k


def segment_derivative(c: np.ndarray, u: float, k: int) -> np.ndarray:
    """d^k/du^k of sum_j c[j] u^j (c: (degree+1, n_joints)) at local time u = tau - s_i."""
    return sum(factorial(j) / factorial(j - k) * u ** (j - k) * c[j] for j in range(k, c.shape[0]))


CASES = [
    (kind, segments, knots)
    for kind, first in (("quintic", 1), ("cubic", 3))
    for segments in range(first, 13)
    for knots in ("uniform", "random")
]


# --------------------------------------------------------------------------- the definition
@pytest.mark.parametrize("kind,segments,knots", CASES)
def test_interpolation_boundary_and_continuity(kind, segments, knots):
    case, _, spline, w = make_case(kind, segments, knots)
    s = spline.knot_fractions
    h = np.diff(s)
    c = spline.coefficients(w)
    m = spline.degree
    assert c.shape == (segments, m + 1, N_JOINTS), case
    wscale = float(np.abs(w).max())

    # Every waypoint is interpolated at its knot, from both neighbouring segments.
    knot_of = {float(f): i for i, f in enumerate(s)}
    for n, f in enumerate(spline.waypoint_fractions):
        k = knot_of[float(f)]
        if k < segments:
            err = np.abs(segment_derivative(c[k], 0.0, 0) - w[n]).max()
            assert err <= TOL_SYSTEM * wscale, f"{case}: waypoint {n} from the right: {err:.3g}"
        if k > 0:
            err = np.abs(segment_derivative(c[k - 1], h[k - 1], 0) - w[n]).max()
            assert err <= TOL_SYSTEM * wscale, f"{case}: waypoint {n} from the left: {err:.3g}"
    # ... and evaluate() agrees at the knot times.
    duration = 1.7
    at_knots = spline.evaluate(w, duration, spline.knots(duration)[spline_waypoint_knots(spline)])
    err = np.abs(at_knots - w).max()
    assert err <= TOL_SYSTEM * wscale, f"{case}: evaluate at waypoint knots: {err:.3g}"

    # Boundary conditions (13b, 13c): zero first and second derivatives at tau = 0 and 1.
    for k in (1, 2):
        tol = TOL_SYSTEM * deriv_scale(spline, w, k)
        start = np.abs(segment_derivative(c[0], 0.0, k)).max()
        end = np.abs(segment_derivative(c[-1], h[-1], k)).max()
        assert start <= tol, f"{case}: derivative {k} at the start is {start:.3g}"
        assert end <= tol, f"{case}: derivative {k} at the end is {end:.3g}"

    # Continuity C^(m-1) at every interior knot: derivatives 0..4 (quintic), 0..2 (cubic).
    for i in range(segments - 1):
        for k in range(m):
            left = segment_derivative(c[i], h[i], k)
            right = segment_derivative(c[i + 1], 0.0, k)
            jump = np.abs(left - right).max()
            assert jump <= TOL_SYSTEM * deriv_scale(spline, w, k), (
                f"{case}: derivative {k} jumps by {jump:.3g} at knot {i + 1}"
            )


def spline_waypoint_knots(spline: Spline) -> list[int]:
    return [int(np.flatnonzero(spline.knot_fractions == f)[0]) for f in spline.waypoint_fractions]


@pytest.mark.parametrize("kind", ["quintic", "cubic"])
def test_counts_and_layout(kind):
    for segments in range(KINDS[kind].min_segments, 13):
        spline = make_spline(kind, segments)
        case = f"{kind} l={segments}"
        m = spline.degree
        assert spline.kind == kind and spline.segments == segments, case
        if kind == "quintic":
            assert (m, spline.min_segments, spline.n_waypoints) == (5, 1, segments + 1), case
            np.testing.assert_array_equal(spline.waypoint_fractions, spline.knot_fractions, case)
            assert spline.extra_point_matrix.shape == (0, spline.n_waypoints), case
        else:
            assert (m, spline.min_segments, spline.n_waypoints) == (3, 3, segments - 1), case
            s = spline.knot_fractions
            np.testing.assert_array_equal(
                spline.waypoint_fractions, np.r_[s[0], s[2 : segments - 1], s[-1]], case
            )
            assert spline.extra_point_matrix.shape == (2, spline.n_waypoints), case
        assert spline.n_free == spline.n_waypoints - 2, case
        assert spline.knot_fractions[0] == 0.0 and spline.knot_fractions[-1] == 1.0, case
        assert spline.coefficient_matrix.shape == (segments * (m + 1), spline.n_waypoints), case
        assert spline.control_point_matrix.shape == (segments + 1, spline.n_waypoints), case
        np.testing.assert_allclose(spline.knots(2.5), 2.5 * spline.knot_fractions, err_msg=case)


def test_condition_numbers_are_modest_up_to_16_segments():
    """The measured values quoted in the module docstring (uniform knots)."""
    for kind, bound in (("quintic", 5e2), ("cubic", 5e1)):
        for segments in range(KINDS[kind].min_segments, 17):
            uniform = np.linspace(0.0, 1.0, segments + 1)
            cond = make_spline(kind, segments, uniform).condition_number
            assert cond < bound, f"{kind} l={segments}: condition number {cond:.3g}"
            # The cubic's default (Lin-Chang-Luh) knots halve the end segments: 60 at most.
            cond = make_spline(kind, segments).condition_number
            assert cond < 2 * bound, f"{kind} l={segments} default knots: {cond:.3g}"
    for kind, bound in (("quintic", 1e5), ("cubic", 1e3)):
        for segments in (5, 12, 16):
            case = f"{kind} l={segments} random knots"
            spline = KINDS[kind](segments, random_fractions(rng_for(case), segments))
            assert spline.condition_number < bound, f"{case}: {spline.condition_number:.3g}"


def test_cubic_default_knots_are_lin_chang_luh():
    """Waypoints equally spaced; the extra knots halve the first and last intervals."""
    spline = make_spline("cubic", 6)
    np.testing.assert_allclose(spline.waypoint_fractions, [0, 0.25, 0.5, 0.75, 1], atol=1e-15)
    np.testing.assert_allclose(
        spline.knot_fractions, [0, 0.125, 0.25, 0.5, 0.75, 0.875, 1], atol=1e-15
    )
    np.testing.assert_allclose(make_spline("cubic", 3).knot_fractions, [0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(make_spline("quintic", 4).knot_fractions, [0, 0.25, 0.5, 0.75, 1])


def test_quintic_control_points_are_the_waypoints_and_linearity():
    case, rng, spline, w = make_case("quintic", 6, "random")
    np.testing.assert_array_equal(spline.control_points(w), w, case)
    w2 = rng.uniform(-1, 1, w.shape)
    a, b = 0.3, -1.7
    lhs = spline.coefficients(a * w + b * w2)
    rhs = a * spline.coefficients(w) + b * spline.coefficients(w2)
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-9, err_msg=f"{case}: linearity")


def test_single_joint_waypoints_drop_the_joint_axis():
    case, _, spline, w = make_case("cubic", 5, "random")
    t = np.linspace(0.0, 2.0, 7)
    one = spline.evaluate(w[:, 1], 2.0, t, 1)
    assert one.shape == (7,), case
    np.testing.assert_allclose(
        one,
        spline.evaluate(w, 2.0, t, 1)[:, 1],
        rtol=0,
        atol=TOL_SAME * deriv_scale(spline, w, 1) / 2.0,
        err_msg=case,
    )
    assert spline.coefficients(w[:, 1]).shape == (5, 4), case


# ----------------------------------------------------------------------------- time scaling
@pytest.mark.parametrize(
    "kind,segments", [("quintic", 1), ("quintic", 7), ("cubic", 3), ("cubic", 9)]
)
def test_time_scaling(kind, segments):
    case, rng, spline, w = make_case(kind, segments, "random")
    for duration in (0.37, 1.0, 4.2):
        t = np.sort(np.r_[0.0, rng.uniform(0.0, duration, 200), spline.knots(duration), duration])
        for k in range(spline.degree + 2):
            got = spline.evaluate(w, duration, t, k)
            want = spline.basis(t / duration, k) @ w / duration**k
            scale = deriv_scale(spline, w, k) / duration**k
            err = np.abs(got - want).max()
            assert err <= TOL_SAME * scale, f"{case} T={duration} derivative {k}: {err:.3g}"
    assert not spline.basis(np.linspace(0, 1, 5), spline.degree + 1).any(), case


def test_basis_uses_the_right_segment_at_knots():
    """The cubic's third derivative jumps at knots: basis() must take the right-hand side."""
    case, _, spline, w = make_case("cubic", 6, "random")
    c = spline.coefficients(w)
    s = spline.knot_fractions
    third = spline.basis(s, 3) @ w
    for i in range(spline.segments):
        np.testing.assert_allclose(third[i], 6.0 * c[i, 3], rtol=1e-12, err_msg=f"{case} knot {i}")
    np.testing.assert_allclose(third[-1], 6.0 * c[-1, 3], rtol=1e-12, err_msg=f"{case} tau=1")


def test_evaluate_holds_start_and_goal_outside_the_motion():
    case, _, spline, w = make_case("quintic", 4, "random")
    duration = 2.0
    t = np.array([-5.0, -1e-9, 0.0, duration, duration + 1e-9, 10.0])
    q = spline.evaluate(w, duration, t)
    for row, want in zip(q, [w[0], w[0], w[0], w[-1], w[-1], w[-1]], strict=True):
        np.testing.assert_allclose(row, want, rtol=0, atol=1e-12, err_msg=case)
    for k in (1, 2, 3):
        dq = spline.evaluate(w, duration, t[[0, 1, 4, 5]], k)
        assert not dq.any(), f"{case}: derivative {k} outside [0, T] is not 0"


# ------------------------------------------------------------------ independent references
@pytest.mark.parametrize("segments", [1, 2, 3, 7, 12])
@pytest.mark.parametrize("knots", ["uniform", "random"])
def test_quintic_equals_scipy_interpolating_spline(segments, knots):
    """The quintic with q' = q'' = 0 at both ends is SciPy's k=5 interpolating spline.

    SciPy (with derivative end conditions) uses the knot vector ``x_0`` six times, the interior
    data sites once, ``x_l`` six times: simple interior knots, so the space is exactly the C4
    quintic splines with breakpoints at the data sites, of dimension l + 5 = (l + 1) data + 4
    end conditions. Both construct the unique member satisfying the same l + 5 conditions
    (uniqueness: our square system is nonsingular, see its condition number).
    """
    case, _, spline, w = make_case("quintic", segments, knots)
    duration = 1.3
    tk = spline.knots(duration)
    zero = np.zeros(N_JOINTS)
    ref = make_interp_spline(tk, w, k=5, bc_type=([(1, zero), (2, zero)], [(1, zero), (2, zero)]))
    np.testing.assert_array_equal(ref.t, np.r_[[tk[0]] * 5, tk, [tk[-1]] * 5], case)
    t = np.linspace(0.0, duration, 1000)
    for k in range(5):
        got = spline.evaluate(w, duration, t, k)
        want = ref(t, nu=k)
        scale = deriv_scale(spline, w, k) / duration**k
        err = np.abs(got - want).max()
        assert err <= TOL_SCIPY * scale, f"{case} derivative {k}: {err:.3g} (scale {scale:.3g})"


@pytest.mark.parametrize("segments", [3, 4, 5, 8, 12])
@pytest.mark.parametrize("knots", ["uniform", "random"])
def test_cubic_equals_clamped_scipy_spline_through_its_control_points(segments, knots):
    """Lin-Chang-Luh: with the solved extra points inserted, the cubic is SciPy's clamped (q' = 0)
    C2 cubic through all l + 1 knots; and SciPy's spline then has q'' = 0 at both ends too,
    which is independent evidence that the extra points solve (13c)."""
    case, rng, spline, w = make_case("cubic", segments, knots)
    duration = 0.8
    tk = spline.knots(duration)
    cp = spline.control_points(w)
    np.testing.assert_array_equal(cp[spline_waypoint_knots(spline)], w, case)
    np.testing.assert_array_equal(cp[[1, segments - 1]], spline.extra_points(w), case)
    zero = np.zeros(N_JOINTS)
    ref = ScipyCubicSpline(tk, cp, bc_type=((1, zero), (1, zero)))
    ref_b = make_interp_spline(tk, cp, k=3, bc_type=([(1, zero)], [(1, zero)]))
    t = np.linspace(0.0, duration, 1000)
    for k in range(3):
        got = spline.evaluate(w, duration, t, k)
        scale = deriv_scale(spline, w, k) / duration**k
        for name, want in (("CubicSpline", ref(t, k)), ("make_interp_spline", ref_b(t, nu=k))):
            err = np.abs(got - want).max()
            assert err <= TOL_SCIPY * scale, f"{case} vs {name} derivative {k}: {err:.3g}"
    # The third derivative is piecewise constant; compare away from the knots.
    inner = rng.uniform(0.0, duration, 200)
    inner = inner[np.min(np.abs(inner[:, None] - tk[None, :]), axis=1) > 1e-6 * duration]
    err = np.abs(spline.evaluate(w, duration, inner, 3) - ref(inner, 3)).max()
    assert err <= TOL_SCIPY * deriv_scale(spline, w, 3) / duration**3, f"{case} jerk: {err:.3g}"
    acc_scale = deriv_scale(spline, w, 2) / duration**2
    end_acc = np.abs(ref(np.array([0.0, duration]), 2)).max()
    assert end_acc <= TOL_SCIPY * acc_scale, f"{case}: SciPy's q'' at the ends is {end_acc:.3g}"


@pytest.mark.parametrize(
    "kind,segments", [("quintic", 2), ("quintic", 9), ("cubic", 3), ("cubic", 8)]
)
def test_derivatives_against_central_differences(kind, segments):
    case, rng, spline, w = make_case(kind, segments, "random")
    duration = 1.9
    step = FD_STEP * duration
    tk = spline.knots(duration)
    t = rng.uniform(step, duration - step, 40)
    t = t[np.min(np.abs(t[:, None] - tk[None, :]), axis=1) > 2 * step]  # stay inside a segment
    assert t.size >= 20, case
    dense = np.linspace(0.0, duration, 20001)
    peak = [np.abs(spline.evaluate(w, duration, dense, k)).max() for k in range(spline.degree + 4)]
    for k in range(spline.degree):
        fd = spline.evaluate(w, duration, t + step, k) - spline.evaluate(w, duration, t - step, k)
        fd /= 2 * step
        exact = spline.evaluate(w, duration, t, k + 1)
        bound = step**2 / 6 * peak[k + 3] + np.finfo(float).eps * peak[k] / step
        err = np.abs(fd - exact).max()
        assert err <= FD_SAFETY * bound, (
            f"{case}: derivative {k + 1} vs central difference {err:.3g} (bound {bound:.3g})"
        )
        assert err <= 1e-6 * peak[k + 1], f"{case}: derivative {k + 1}: {err:.3g} is not small"


# ------------------------------------------------------------------------------------ CasADi
@pytest.mark.parametrize(
    "kind,segments", [("quintic", 1), ("quintic", 5), ("cubic", 3), ("cubic", 6)]
)
def test_casadi_coefficients_match_numpy(kind, segments):
    case, _, spline, w = make_case(kind, segments, "random")
    sym = casadi.SX.sym("w", spline.n_waypoints, N_JOINTS)
    per_segment = spline.coefficients(sym)
    assert isinstance(per_segment, list) and len(per_segment) == segments, case
    assert all(isinstance(c, casadi.SX) for c in per_segment), case
    assert per_segment[0].shape == (spline.degree + 1, N_JOINTS), case
    outputs = [*per_segment, spline.control_points(sym), spline.extra_points(sym)]
    values = casadi.Function("f", [sym], outputs)(w)
    want = spline.coefficients(w)
    for i in range(segments):
        np.testing.assert_allclose(
            np.array(values[i]),
            want[i],
            rtol=0,
            atol=1e-14 * deriv_scale(spline, w, 5),
            err_msg=f"{case}: segment {i}",
        )
    np.testing.assert_allclose(
        np.array(values[-2]),
        spline.control_points(w),
        atol=1e-14,
        err_msg=f"{case}: control points",
    )
    np.testing.assert_allclose(
        np.array(values[-1]).reshape(-1, N_JOINTS),
        spline.extra_points(w),
        atol=1e-14,
        err_msg=f"{case}: extra points",
    )
    mx = casadi.MX.sym("w", spline.n_waypoints, N_JOINTS)
    assert isinstance(spline.coefficients(mx)[0], casadi.MX), f"{case}: MX in, MX out"


@pytest.mark.parametrize(
    "kind,segments", [("quintic", 1), ("quintic", 4), ("cubic", 3), ("cubic", 5)]
)
def test_symbolic_knot_fractions_match_numeric(kind, segments):
    case = f"{kind} l={segments} symbolic fractions"
    rng = rng_for(case)
    cls = KINDS[kind]
    interior = casadi.SX.sym("s", segments - 1)
    matrix = cls(segments).symbolic_coefficient_matrix(interior)
    assert isinstance(matrix, casadi.SX), case
    u = np.array([0.0, 0.25, 0.6, 1.0])
    inside = np.tile((u > 0.0) & (u < 1.0), segments)  # rows off the knots
    orders = range(cls.degree + 2)
    bases = cls(segments).symbolic_basis(u, orders, interior)  # one shared symbolic solve
    assert len(bases) == len(orders), case
    f = casadi.Function("f", [interior], [matrix, *bases])
    for trial in range(3):
        s = random_fractions(rng, segments)
        numeric = cls(segments, s)
        got = f.call([casadi.DM(s[1:-1].reshape(-1, 1))])
        scale = np.abs(numeric.coefficient_matrix).max()
        err = np.abs(np.array(got[0]) - numeric.coefficient_matrix).max()
        assert err <= TOL_CASADI * scale, f"{case} trial {trial}: coefficient matrix {err:.3g}"
        tau = numeric.symbolic_grid(u)
        for k in orders:
            want = numeric.basis(tau, k)
            have = np.array(got[1 + k])
            # Up to the continuity order either side of a knot is the same value; the highest
            # order (piecewise constant) is compared off the knots only.
            rows = inside if k == numeric.degree else slice(None)
            err = np.abs(have[rows] - want[rows]).max()
            scale = 1.0 / np.diff(s).min() ** k
            assert err <= TOL_CASADI * scale, f"{case} trial {trial}: basis derivative {k}"
    full = casadi.vertcat(0.0, interior, 1.0)
    again = casadi.Function("g", [interior], [cls(segments).symbolic_coefficient_matrix(full)])
    s = random_fractions(rng, segments)
    np.testing.assert_allclose(
        np.array(again.call([casadi.DM(s[1:-1].reshape(-1, 1))])[0]),
        cls(segments, s).coefficient_matrix,
        rtol=0,
        atol=TOL_CASADI * np.abs(cls(segments, s).coefficient_matrix).max(),
        err_msg=f"{case}: all l + 1 fractions given",
    )
    mx = casadi.MX.sym("s", segments - 1)
    g = casadi.Function("g", [mx], [cls(segments).symbolic_coefficient_matrix(mx)])
    np.testing.assert_allclose(
        np.array(g.call([casadi.DM(s[1:-1].reshape(-1, 1))])[0]),
        cls(segments, s).coefficient_matrix,
        rtol=0,
        atol=TOL_CASADI * np.abs(cls(segments, s).coefficient_matrix).max(),
        err_msg=f"{case}: MX fractions",
    )


# --------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kind,segments,fractions,fragment",
    [
        ("quintic", 0, None, "got 0"),
        ("cubic", 2, None, "got 2"),
        ("cubic", -1, None, "got -1"),
        ("quintic", 2.5, None, "2.5"),
        ("quintic", True, None, "True"),
        ("quintic", 3, [0.0, 0.5, 0.4, 1.0], "0.4"),
        ("quintic", 3, [0.0, 0.5, 0.5, 1.0], "0.5"),
        ("cubic", 3, [0.0, 0.3, 0.6, 0.9], "0.9"),
        ("cubic", 3, [0.1, 0.3, 0.6, 1.0], "0.1"),
        ("quintic", 2, [0.0, 1.0], "shape (2,)"),
        ("quintic", 2, [0.0, float("nan"), 1.0], "nan"),
        ("quintic", 2, [0.0, 1e-14, 1.0], "condition number"),
    ],
)
def test_bad_spline_definitions_raise_value_error(kind, segments, fractions, fragment):
    case = f"{kind} segments={segments!r} fractions={fractions}"
    with pytest.raises(ValueError) as info:
        make_spline(kind, segments, fractions)
    assert fragment in str(info.value), f"{case}: message {info.value}"
    assert kind in str(info.value), f"{case}: message {info.value}"


def test_unknown_kind_names_it_and_the_allowed_ones():
    with pytest.raises(ValueError) as info:
        make_spline("septic", 4)
    message = str(info.value)
    for word in ("septic", "quintic", "cubic"):
        assert word in message, f"kind 'septic': message {message!r} lacks {word!r}"


def test_bad_evaluation_input_raises_value_error():
    spline = QuinticSpline(3)
    w = np.zeros((4, 2))
    cases = [
        (lambda: spline.evaluate(np.zeros((3, 2)), 1.0, [0.5]), "shape (3, 2)"),
        (lambda: spline.evaluate(w, 0.0, [0.5]), "duration"),
        (lambda: spline.evaluate(w, 1.0, [0.5], -1), "-1"),
        (lambda: spline.basis([1.5]), "1.5"),
        (lambda: spline.coefficients(casadi.SX.sym("w", 3, 2)), "(3, 2)"),
    ]
    for i, (call, fragment) in enumerate(cases):
        with pytest.raises(ValueError) as info:
            call()
        assert fragment in str(info.value), f"bad-input case {i}: message {info.value}"
