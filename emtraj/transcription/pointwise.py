"""The exact Lagrangian Hessian and constraint Jacobian of a spline NLP whose every row belongs to
one grid point, assembled from one point's derivatives (``derivatives="pointwise"``).

With u_k = (T_f, y_k), y_k = (p, p', p'', p''') the spline's derivatives in normalised time at
grid point k (linear in the control points: y_k = B_k W, eq. 15), everything the NLP states at
point k is one function of u_k and the parameters: q⁽ᵈ⁾ = p⁽ᵈ⁾ / T_f^d, the dynamics (eq. 5),
the motors (eq. 7), the rows of eq. (14) and the point's electrical integrand of eq. (12). So

    ∇²L = Σ_k E_kᵀ ∇²_u ℓ_k(u_k) E_k,    ∂g/∂x = P · diag_k(∂g_k/∂u) · E,

with E_k = ∂u_k/∂x constant (the basis rows, and 1 for T_f), ℓ_k = a_k e_k + λ_kᵀ g_k the point's
Lagrangian (a_k = λ_f (1 − μ) w_k, w_k its quadrature weight) and P the permutation from
point-major rows to the NLP's block-major rows. The point function and its derivatives (1 + 4n
inputs; the Hessian dense, the Jacobian with the sparsity of its rows: a position or motor-speed
row reads one joint's p or p' and T_f, not all 1 + 4n) are built once per problem and shared by
every spline family and grid of it: a refined level costs no symbolic differentiation at all, and
CasADi's colouring of the whole NLP (whose cost grows with the spans) is not needed. That sparsity
carries into IPOPT's KKT systems, whose solves it makes cheaper (``docs/benchmarks.md``). A row
over the whole move that is a mean of one value per point (the RMS current squared, mean(I²)/Ī_c²
of eq. 14f, as a B-spline NLP states it: :meth:`~emtraj.constraints.Constraint.mean_rows`) is the
quadrature sum Σ_k w_k of that value's point rows: its Jacobian row is Σ_k w_k ∂g_k/∂u E_k and its
multiplier enters each point's Lagrangian times w_k, so it couples no two points either (the RMS
ratio itself, a square root of the sum, would add a dense rank-one term to the Hessian); other rows
over the move keep CasADi's or the structured derivatives
(:attr:`~emtraj.transcription.SplineTranscription.pointwise_available`). The rows of a speed hull
(:mod:`emtraj.transcription.hull`, after the grid's, linear in the control points over T_f) are
differentiated by CasADi as they are.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ..ocp import OptimalControlProblem
from ..support.codegen import compiled
from ..support.progress import report
from ..support.threads import point_map

#: ``one_point(duration, kinematics) -> (e, g)``: one grid point as a transcription states it,
#: from T_f and the joint-major kinematics (n, 1) each: the electrical integrand of eq. (12)
#: summed over the joints times T_f (a unit quadrature weight) and the point's rows.
OnePoint = Callable[[ca.MX, list[ca.MX]], tuple[ca.MX, ca.MX]]

#: The compiled point functions of each problem (every family and grid of it shares them).
_POINT: weakref.WeakKeyDictionary[OptimalControlProblem, tuple[ca.Function, ca.Function, int]] = (
    weakref.WeakKeyDictionary())


def point_functions(
    ocp: OptimalControlProblem, p: ca.MX, mu: ca.MX, one_point: OnePoint,
) -> tuple[ca.Function, ca.Function, int]:
    """``point_jac(u, p) -> (g_k, ∂g_k/∂u)``,
    ``point_hess(u, p, a, λ) -> ∇²_u(a (1 − μ) e_k + λᵀ g_k)`` and the number of rows per
    point, for one problem (built and compiled once; ``p`` is the parameter vector
    ``one_point`` reads and ``mu`` the μ of eq. 12 in it).
    """
    if ocp not in _POINT:
        n = ocp.dof
        u = ca.MX.sym("u", 1 + 4 * n)
        duration = u[0]
        kinematics = [u[1 + d * n:1 + (d + 1) * n] / duration**d for d in range(4)]
        energy, rows = one_point(duration, kinematics)
        point = ca.Function("point", [u, p], [energy, rows]).expand()
        us, ps = ca.SX.sym("u", u.shape[0]), ca.SX.sym("p", p.shape[0])
        e, g = point(us, ps)
        mu_index = _index_of(p, mu)
        a, lam = ca.SX.sym("a"), ca.SX.sym("lam", g.shape[0])
        lagrangian = a * (1 - ps[mu_index]) * e + ca.dot(lam, g)
        report("nlp", f"differentiating one grid point of the {n}-joint problem for the solver")
        point_jac = ca.Function("point_jac", [us, ps], [g, ca.jacobian(g, us)],
                                {"cse": True})
        point_hess = ca.Function("point_hess", [us, ps, a, lam],
                                 [ca.densify(ca.hessian(lagrangian, us)[0])], {"cse": True})
        point_jac, point_hess = compiled([point_jac, point_hess])
        _POINT[ocp] = (point_jac, point_hess, int(g.shape[0]))
    return _POINT[ocp]


def pointwise_derivatives(
    x: ca.MX, p: ca.MX, inputs: ca.MX, weights: np.ndarray, point_jac: ca.Function,
    point_hess: ca.Function, rows_per_point: int, extra: ca.MX | None = None,
    summed: Sequence[bool] = (),
) -> dict[str, ca.Function]:
    """IPOPT's ``hess_lag`` and ``jac_g`` of an NLP in x with parameters p whose rows are, block
    by block (each block one row per grid point), the point function's rows at every point,
    then the rows ``extra`` (a few simple rows of x and p, such as a speed hull's, which
    CasADi differentiates as they are).

    Args:
        x: The decision variables.
        p: The parameters.
        inputs: u_k at every grid point, (1 + 4n, n_points), linear in x (the module docstring).
        weights: The quadrature weights w_k over normalised time (n_points,).
        point_jac: See :func:`point_functions`.
        point_hess: See :func:`point_functions`.
        rows_per_point: Rows of g per grid point (m); g has m blocks of n_points rows, in the
            order of the point function's rows, but for those ``summed`` says ...
        extra: The rows after them (None: none).
        summed: Per row of the point function (default: none), whether the NLP's row is its
            quadrature sum Σ_k w_k g_k (one row: a mean over the move, such as the RMS current
            squared of eq. 14f, whose point row is its integrand at a unit weight) rather than
            one row per point. Its Jacobian row is Σ_k w_k ∂g_k/∂u E_k and its multiplier λ
            enters every point's Lagrangian as λ w_k: still no coupling between points.
    """
    nu, n_pts = int(inputs.shape[0]), int(inputs.shape[1])
    m = rows_per_point
    # E = ∂vec(U)/∂x: constant, since U is linear in x
    e_matrix = ca.Function("inputs_jacobian", [x, p], [ca.jacobian(ca.vec(inputs), x)])
    e_dm = e_matrix(np.zeros(x.shape[0]), np.zeros(p.shape[0]))
    # point-major row k·m + b -> block-major row b·n_pts + k
    order = np.arange(m * n_pts).reshape(n_pts, m).T.ravel()  # new row r reads old row order[r]
    permutation = ca.DM(ca.Sparsity.triplet(m * n_pts, m * n_pts, list(range(m * n_pts)),
                                            [int(i) for i in order]), 1.0)
    # block-major rows -> the NLP's rows (a block of n_pts rows, or one weighted sum)
    to_nlp = _rows_map(summed, m, np.asarray(weights, dtype=float))
    n_main = int(to_nlp.shape[0])
    jac_block = point_jac.sparsity_out(1)  # a row reads only what it depends on
    hess_block = ca.Sparsity.dense(nu, nu)
    jac_map = point_map(point_jac, n_pts)
    hess_map = point_map(point_hess, n_pts)

    xs, ps = ca.MX.sym("x", x.shape[0]), ca.MX.sym("p", p.shape[0])
    n_rows = n_main + (0 if extra is None else int(extra.shape[0]))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_rows)
    u_fn = ca.Function("point_inputs", [x, p], [inputs])
    u_now = u_fn(xs, ps)
    g_points, jac_points = jac_map(u_now, ps)  # (m, n_pts), (m, n_pts·nu)
    jac_diag = ca.sparsity_cast(jac_points, ca.diagcat(*[jac_block] * n_pts))
    jac = ca.mtimes(ca.mtimes(to_nlp, permutation), ca.mtimes(jac_diag, e_dm))
    g = ca.mtimes(to_nlp, ca.vec(g_points.T))
    # λ_k: the rows of point k, one per block (a summed row's λ times the point's weight)
    lam_points = ca.reshape(ca.mtimes(to_nlp.T, lam_g[:n_main]), n_pts, m).T
    a = lam_f * ca.DM(np.asarray(weights, dtype=float)).T
    hess_points = hess_map(u_now, ps, a, lam_points)  # (nu, n_pts·nu)
    hess_diag = ca.sparsity_cast(hess_points, ca.diagcat(*[hess_block] * n_pts))
    hessian = ca.mtimes([e_dm.T, hess_diag, e_dm])
    if extra is not None and extra.shape[0] > 0:
        n_extra = int(extra.shape[0])
        lam_extra = ca.MX.sym("lam_extra", n_extra)
        rows_fn = ca.Function("extra_rows", [x, p], [extra, ca.jacobian(extra, x)])
        hess_fn = ca.Function("extra_hessian", [x, p, lam_extra],
                              [ca.hessian(ca.dot(lam_extra, extra), x)[0]])
        g_extra, jac_extra = rows_fn(xs, ps)
        g, jac = ca.vertcat(g, g_extra), ca.vertcat(jac, jac_extra)
        hessian = hessian + hess_fn(xs, ps, lam_g[n_main:])
    hess_lag = ca.Function("nlp_hess_l", [xs, ps, lam_f, lam_g], [ca.triu(hessian)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    jac_g = ca.Function("nlp_jac_g", [xs, ps], [g, jac], ["x", "p"], ["g", "jac_g_x"])
    return {"hess_lag": hess_lag, "jac_g": jac_g}


def _rows_map(summed: Sequence[bool], m: int, weights: np.ndarray) -> ca.DM:
    """The constant (NLP rows, m·n_pts) map from the points' rows block by block (row
    b·n_pts + k: point row b at point k) to the NLP's rows: each point row b a block of n_pts
    rows, or, where ``summed[b]``, one row Σ_k w_k (its quadrature sum).
    """
    n_pts = weights.size
    rows: list[int] = []
    cols: list[int] = []
    values: list[float] = []
    out = 0
    for b in range(m):
        block = range(b * n_pts, (b + 1) * n_pts)
        if b < len(summed) and summed[b]:
            rows.extend([out] * n_pts)
            values.extend(float(w) for w in weights)
            out += 1
        else:
            rows.extend(range(out, out + n_pts))
            values.extend([1.0] * n_pts)
            out += n_pts
        cols.extend(block)
    return ca.DM.triplet(rows, cols, ca.DM(values), out, m * n_pts)


def _index_of(vector: ca.MX, element: ca.MX) -> int:
    """The index of the scalar symbol ``element`` within the symbolic ``vector``."""
    probe = ca.Function("probe", [vector], [element])
    values = np.arange(vector.shape[0], dtype=float)
    return int(float(probe(values)))
