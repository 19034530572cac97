"""The exact Lagrangian Hessian and constraint Jacobian of a grid NLP, built through the grid
points' small dense blocks (``derivatives="structured"``).

CasADi's own Hessian of the mapped electromechanics colours the whole (dense) Hessian in x and
pushes every colour through the dynamics at every grid point: its cost grows with
joints × segments. Here the chain rule is split where the NLP is structured: with
z_k = (q, q̇, q̈, q⃛) at grid point k and Y_k = em(z_k) (Γ, I, dI/dt, U),

    ∇²L = ∇²_x L(x, Ȳ + J̄ (z(x) − z̄))  +  Σ_k ∂z_kᵀ ∇²_z (w_kᵀ em)(z̄_k) ∂z_k,

where J̄_k = ∂em/∂z and w_k = ∂L/∂Y_k at the current point; the first term involves only the
cheap outer functions (kinematics, the rotors' reflected inertia J_m·N²·q̈, the friction
envelope, the motors' electrical model, ratios, the cost: everything the drive parameters
enter), the second the per-point Jacobian and Hessian of em, SX functions of 4n inputs evaluated
once per grid point (compiled to C by :func:`~emtraj.support.codegen.compiled` when a compiler is
found). The constraint Jacobian is that of g(x, Ȳ + J̄ (z(x) − z̄)). Both equal CasADi's own
derivatives of the NLP to rounding (``tests/test_derivatives.py``); only the number of
operations changes.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence

import casadi as ca

from ..model.robot import Robot
from ..support.codegen import compiled
from ..support.progress import report
from ..support.threads import point_map

#: ``outer(signals) -> (cost, g)``: the NLP's cost and constraint rows from the signals Y on the
#: grid (Γ_l, dΓ_l/dt of :attr:`~emtraj.Robot.link_torque_rate_function`, each
#: (n_joints, n_points)), with everything else as in the NLP.
Outer = Callable[[Sequence[ca.MX]], tuple[ca.MX, ca.MX]]


#: The compiled per-point functions of each robot, built once per robot (every NLP of every
#: segment count and grid shares them).
_PER_POINT: weakref.WeakKeyDictionary[Robot, tuple[ca.Function, ca.Function, ca.Sparsity,
                                                   ca.Sparsity]] = weakref.WeakKeyDictionary()


def per_point_functions(robot: Robot) -> tuple[ca.Function, ca.Function, ca.Sparsity, ca.Sparsity]:
    """``em_jac(z) -> (Y, ∂Y/∂z)`` and ``em_hess(z, w) -> ∇²_z(wᵀY)`` at one grid point.

    z = (q, q̇, q̈, q⃛) and Y = (Γ_r, dΓ_r/dt), the links' joint torque of eq. (5) without friction
    and rotors, and its rate (:attr:`Robot.link_torque_rate_function`), compiled
    (:func:`~emtraj.support.codegen.compiled`), with the sparsity of their matrix outputs; built
    once per robot and shared by every NLP.
    """
    if robot not in _PER_POINT:
        n = robot.dof
        em = robot.link_torque_rate_function
        z = ca.SX.sym("z", 4 * n)
        y = ca.vertcat(*em(z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n:]))
        w = ca.SX.sym("w", int(y.shape[0]))
        report("nlp", f"differentiating the {n}-joint dynamics (eq. 5) for the solver")
        em_jac = ca.Function("em_jac", [z], [y, ca.jacobian(y, z)], {"cse": True})
        em_hess = ca.Function("em_hess", [z, w], [ca.hessian(ca.dot(w, y), z)[0]], {"cse": True})
        jac_block, hess_block = em_jac.sparsity_out(1), em_hess.sparsity_out(0)
        em_jac, em_hess = compiled([em_jac, em_hess])
        _PER_POINT[robot] = (em_jac, em_hess, jac_block, hess_block)
    return _PER_POINT[robot]


def structured_derivatives(
    robot: Robot, x: ca.MX, p: ca.MX, kinematics: ca.MX, outer: Outer,
) -> dict[str, ca.Function]:
    """IPOPT's ``hess_lag`` and ``jac_g`` for an NLP in x with parameters p whose signals are
    ``robot.link_torque_rate_function`` at every grid point (the rotors' J_m·N², linear in the
    kinematics and a function of p, belongs to ``outer``).

    Args:
        robot: The robot whose dynamics the grid samples.
        x: The decision variables.
        p: The parameters.
        kinematics: (q; q̇; q̈; q⃛) on the grid, (4 n_joints, n_points), a function of x and p.
        outer: The cost and constraints from the signals on the grid.

    Returns:
        ``{"hess_lag": ..., "jac_g": ...}`` with the signatures IPOPT's interface expects.
    """
    n = robot.dof
    n_pts = int(kinematics.shape[1])
    nz = 4 * n
    em_jac, em_hess, jac_block, hess_block = per_point_functions(robot)
    ny = int(jac_block.shape[0])
    jac_map = point_map(em_jac, n_pts)
    hess_map = point_map(em_hess, n_pts)

    # The outer Lagrangian with the signals Y as free symbols.
    signals = [ca.MX.sym(s, n, n_pts) for s in ("tau", "tau_rate")]
    cost, g = outer(signals)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    lagrangian = lam_f * cost + ca.dot(lam_g, g)
    gradient = ca.vertcat(*(ca.gradient(lagrangian, s) for s in signals))
    outer_l = ca.Function("outer_lagrangian", [x, p, lam_f, lam_g, *signals],
                          [lagrangian, gradient])
    outer_g = ca.Function("outer_constraints", [x, p, *signals], [g])
    kinematics_fn = ca.Function("kinematics", [x, p], [kinematics])

    nx, np_ = x.shape[0], p.shape[0]
    xs, ps = ca.MX.sym("x", nx), ca.MX.sym("p", np_)
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", lam_g.shape[0])
    x_lin = ca.MX.sym("x_lin", nx)
    z_bar = ca.MX.sym("z_bar", nz, n_pts)
    y_bar = ca.MX.sym("y_bar", ny, n_pts)
    jac_cat = ca.MX.sym("jac", ca.repmat(jac_block, 1, n_pts))
    hess_cat = ca.MX.sym("hess", ca.repmat(hess_block, 1, n_pts))
    jac_diag = ca.sparsity_cast(jac_cat, ca.diagcat(*[jac_block] * n_pts))
    hess_diag = ca.sparsity_cast(hess_cat, ca.diagcat(*[hess_block] * n_pts))

    def split(stacked: ca.MX) -> list[ca.MX]:
        return ca.vertsplit(stacked, list(range(0, ny + 1, n)))

    # The signals linearised at z̄: exact first derivatives through the per-point Jacobians.
    z_lin = ca.vec(kinematics_fn(x_lin, ps) - z_bar)
    y_lin = split(y_bar + ca.reshape(ca.mtimes(jac_diag, z_lin), ny, n_pts))
    g_lin = outer_g(x_lin, ps, *y_lin)
    jac_chain = ca.Function("constraint_jacobian_chain", [x_lin, ps, z_bar, y_bar, jac_cat],
                            [g_lin, ca.jacobian(g_lin, x_lin)])
    # first term of the Hessian: the outer Lagrangian of the linearised signals
    s_lin = outer_l(x_lin, ps, lf, lg, *y_lin)[0]
    h_outer = ca.hessian(s_lin, x_lin)[0]
    # second term: Σ_k ∂z_kᵀ H_k ∂z_k
    dz = ca.jacobian(ca.vec(kinematics_fn(x_lin, ps)), x_lin)
    h_inner = ca.mtimes([dz.T, hess_diag, dz])
    chain = ca.Function("lagrangian_hessian_chain",
                        [x_lin, ps, lf, lg, z_bar, y_bar, jac_cat, hess_cat],
                        [h_outer + h_inner])

    z_now = kinematics_fn(xs, ps)
    y_now, jac_now = jac_map(z_now)
    w_now = outer_l(xs, ps, lf, lg, *split(y_now))[1]
    hess_now = hess_map(z_now, w_now)
    hessian = chain(xs, ps, lf, lg, z_now, y_now, jac_now, hess_now)
    hess_lag = ca.Function("nlp_hess_l", [xs, ps, lf, lg], [ca.triu(hessian)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    jac_g = ca.Function("nlp_jac_g", [xs, ps], list(jac_chain(xs, ps, z_now, y_now, jac_now)),
                        ["x", "p"], ["g", "jac_g_x"])
    return {"hess_lag": hess_lag, "jac_g": jac_g}
