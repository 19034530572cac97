"""Solver options: emtraj's defaults, which a caller's ``solver_options`` override.

``solver_options`` is a mapping of CasADi ``nlpsol`` options; a nested mapping (``"ipopt"``:
IPOPT's own options, ``"qpsol_options"``) is merged key by key over the default, so
``{"ipopt": {"max_wall_time": 5.0}}`` keeps every other IPOPT default. A value ``None`` removes a
default.

The derivatives of the spline NLP are CasADi's own or emtraj's pointwise
(:mod:`emtraj.transcription.pointwise`) or structured ones
(:mod:`emtraj.transcription.structured`); ``derivatives="auto"`` takes the fastest one that
applies: pointwise on a B-spline family whose rows are all one grid point's (the adaptive
levels: cheaper than both others, with no symbolic differentiation per level), else structured
with IPOPT from :data:`STRUCTURED_MIN_DOF` joints on. Both rules are measured by
``benchmarks/benchmark_pointwise.py`` and ``benchmarks/benchmark_scaling.py``
(``docs/benchmarks.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import SolverOptionError

#: The solvers of the spline NLP: IPOPT, and CasADi's sqpmethod with DAQP on its QPs.
SOLVERS = ("ipopt", "sqp")

#: The derivative modes of the spline NLP.
DERIVATIVES = ("auto", "pointwise", "structured", "casadi")

#: The electro-mechanical signals are expanded to SX (faster derivatives) up to this many joints;
#: larger robots keep the mapped MX graph (expanding them takes longer than it saves).
EXPAND_MAX_DOF = 3

#: ``derivatives="auto"`` uses the structured derivatives with IPOPT from this many joints on;
#: on fewer joints CasADi's own are faster (``docs/benchmarks.md``).
STRUCTURED_MIN_DOF = 4

#: IPOPT on the spline NLP.
IPOPT_OPTIONS: dict[str, Any] = {
    "print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": 1000,
    "acceptable_tol": 1e-6, "mu_strategy": "adaptive",
}

#: CasADi's sqpmethod with exact Hessians, clipped to positive definite, and DAQP (a dense
#: active-set QP solver) on the small dense QPs: the paper's method family (sec. III), and on the
#: SCARA several times faster than IPOPT.
SQP_OPTIONS: dict[str, Any] = {
    "print_header": False, "print_iteration": False, "print_status": False, "max_iter": 500,
    "convexify_strategy": "eigen-clip",
    "qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
    "error_on_fail": False,
}

#: IPOPT on the fine-mesh reference: max_iter is larger because the fine meshes of a
#: minimum-time problem take more iterations to settle their nearly bang-bang currents.
REFERENCE_IPOPT_OPTIONS: dict[str, Any] = dict(IPOPT_OPTIONS, max_iter=3000)

#: Added on a refined mesh, which starts from the previous mesh's primal and dual solution: small
#: pushes off the bounds keep IPOPT near that solution, and with the multipliers given, the
#: adaptive barrier update starts from the small complementarity there instead of re-centring.
#: A cold start from the same primal point may not converge at all, so a failed refinement is not
#: retried cold (``docs/reference.md``).
WARM_START_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}

#: MUMPS's pivot tolerance on a B-spline family's NLP (IPOPT's default 1e-6; IPOPT raises it
#: again when a solve is inaccurate): fewer pivots for stability keep more of the band, for
#: fewer and cheaper iterations (``docs/adaptive.md``, M10).
BANDED_IPOPT_OPTIONS: dict[str, Any] = {"mumps_pivtol": 1e-8}

#: MUMPS's METIS ordering, with the structured derivatives: the default ordering of these KKT
#: systems (thousands of constraint rows, dense in the few variables) costs 3–4× more per
#: iteration.
STRUCTURED_IPOPT_OPTIONS: dict[str, Any] = {"mumps_pivot_order": 5}


def merged(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """``defaults`` with ``overrides`` merged over them (nested mappings key by key; a value
    None removes the key).
    """
    out = {k: (merged(v, None) if isinstance(v, Mapping) else v) for k, v in defaults.items()}
    for key, value in (overrides or {}).items():
        if value is None:
            out.pop(key, None)
        elif isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def check_solver(method: str) -> str:
    """``method`` when it is one of :data:`SOLVERS`, else a SolverOptionError."""
    if method not in SOLVERS:
        raise SolverOptionError(
            f"unknown solver {method!r}; use 'ipopt' or 'sqp' (CasADi's sqpmethod)"
        )
    return method


def derivative_mode(requested: str, method: str, dof: int, pointwise: bool = False) -> str:
    """``"pointwise"``, ``"structured"`` or ``"casadi"``: what ``derivatives=requested`` means
    for a solver, a number of joints and an NLP whose rows are all one grid point's
    (``pointwise``; sqpmethod takes no Jacobian function: always CasADi's).
    """
    if requested not in DERIVATIVES:
        raise SolverOptionError(
            f"unknown derivatives {requested!r}; use "
            + ", ".join(repr(d) for d in DERIVATIVES[:-1]) + f" or {DERIVATIVES[-1]!r}"
        )
    if method != "ipopt":
        if requested in ("structured", "pointwise"):
            raise SolverOptionError(f"derivatives={requested!r} needs solver='ipopt'")
        return "casadi"
    if requested == "pointwise" and not pointwise:
        raise SolverOptionError(
            "derivatives='pointwise' needs a B-spline family without limits over the whole "
            "move (the RMS current couples every grid point); use 'auto'")
    if requested == "auto":
        if pointwise:
            return "pointwise"
        return "structured" if dof >= STRUCTURED_MIN_DOF else "casadi"
    return requested


def spline_nlpsol_options(
    method: str, dof: int, derivatives: str, overrides: Mapping[str, Any] | None,
    banded: bool = False,
) -> tuple[str, dict[str, Any]]:
    """The CasADi plugin and options of the spline NLP (without the derivative functions);
    ``banded`` for a family whose control points act locally (a B-spline), whose KKT systems
    MUMPS orders best by itself (METIS there: 2.6× slower per iteration on the UR5).
    """
    expand = dof <= EXPAND_MAX_DOF
    if method == "ipopt":
        ipopt = merged(IPOPT_OPTIONS, BANDED_IPOPT_OPTIONS if banded
                       else STRUCTURED_IPOPT_OPTIONS if derivatives == "structured" else None)
        defaults: dict[str, Any] = {"expand": expand, "print_time": False, "ipopt": ipopt}
        return "ipopt", merged(defaults, overrides)
    defaults = dict(SQP_OPTIONS, expand=expand, print_time=False)
    return "sqpmethod", merged(defaults, overrides)


#: What :func:`emtraj.optimality_gap` adds on the reference's refined meshes (besides
#: :data:`WARM_START_OPTIONS`): the barrier parameter starts at 1e-6 and decreases
#: monotonically, instead of IPOPT's adaptive rule re-centring from the warm start: far fewer
#: iterations for the same T (or J), which is all the gap needs. On a degenerate optimum it ends
#: nearer the warm start, with multipliers slightly off, so :func:`emtraj.reference_solution`
#: keeps IPOPT's adaptive rule by default, for its binding report (``docs/reference.md``).
REFINED_MESH_IPOPT_OPTIONS: dict[str, Any] = {"mu_strategy": "monotone", "mu_init": 1e-6}


def reference_nlpsol_options(
    dof: int, warm: bool, overrides: Mapping[str, Any] | None
) -> dict[str, Any]:
    """The IPOPT options of the fine-mesh reference, warm-started or not."""
    defaults: dict[str, Any] = {
        "expand": dof <= EXPAND_MAX_DOF,
        "print_time": False,
        # a trial step may leave the domain (a negative running sum of I² under the square root
        # of eq. 14f); IPOPT then shortens the step, so say nothing
        "show_eval_warnings": False,
        "ipopt": merged(REFERENCE_IPOPT_OPTIONS, WARM_START_OPTIONS if warm else None),
    }
    return merged(defaults, overrides)


def options_key(options: Mapping[str, Any] | None) -> str:
    """A hashable key of a caller's options (to cache one solver per set of options)."""
    return repr(sorted((k, options_key(v) if isinstance(v, Mapping) else repr(v))
                       for k, v in (options or {}).items()))
