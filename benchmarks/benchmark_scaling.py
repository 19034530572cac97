"""How the spline NLP scales with the number of joints and segments: build, solve, memory.

For the SCARA (2 joints), the UR5 (6) and the Panda (9, two of them finger lead screws), quintic
splines of 3, 6 and 10 segments on the default grid, one fresh process per configuration (so
that the peak resident memory, ``ru_maxrss``, is that configuration's own), this prints

- ``nlp``: seconds to build the NLP (``emtraj.SplineTranscription``), ``solver``: seconds to
  build the IPOPT solver and its derivative functions (with the JIT, this includes compiling,
  or loading from the on-disk cache);
- ``solve``: seconds of one IPOPT run from the planner's first starting guess (minimum-jerk at
  the kinematic duration estimate), its iterations, and ``resolve``: the same run again from the
  solution (a good guess);
- ``hess`` / ``jac``: milliseconds per evaluation of the Lagrangian Hessian and the constraint
  Jacobian, from IPOPT's own statistics (``t_wall_nlp_hess_l / n_call_nlp_hess_l``);
- ``rss``: the peak resident memory of the process, MB (and what the build and the solve added);
- the SX instruction counts of the per-point electromechanics (Γ, I, dI/dt, U), of its Jacobian
  and of the Hessian of wᵀ·em, per robot.

Every timing is the median over ``--repeat`` processes (the machine may be shared). Run from the
repository root::

    python benchmarks/benchmark_scaling.py                      # the full table, several minutes
    python benchmarks/benchmark_scaling.py --robots ur5 --segments 6 --mu 1 0.5 --plan
    python benchmarks/benchmark_scaling.py --baseline           # CasADi's own MX Hessian

``--baseline`` builds the solvers with ``derivatives="casadi"`` instead of the default
``"auto"`` (CasADi differentiates the whole MX graph, as emtraj did before); ``--no-jit``
without compiling the per-point functions. ``--plan`` adds the time of a whole
:meth:`emtraj.Planner.plan` (4 starting guesses, audit and refinements) at the given segment
count. ``--time-limit`` caps one IPOPT run (wall seconds, through
``solver_options={"ipopt": {"max_wall_time": ...}}``) so that slow baselines finish; a capped
run is marked ``*``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: One move per robot: start and goal [rad or m].
TASKS = {
    "scara_irccyn": ((0.0, -np.pi / 4), (2 * np.pi / 3, np.pi / 4)),
    # the move of tests/test_real_arms.py: pan, lift and elbow by 0.5 rad
    "ur5": ((0.0, -1.4, 2.4, -1.57, -1.57, 0.0), (0.5, -0.9, 1.9, -1.57, -1.57, 0.0)),
    # from "ready" to a pose with every arm joint moved, the fingers opening
    "panda": ((0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4, 0.01, 0.01),
              (0.6, -0.3, 0.3, -2.0, 0.4, 1.9, 0.2, 0.03, 0.03)),
}
JOINTS = {"scara_irccyn": 2, "ur5": 6, "panda": 9}


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def run_one(robot_name: str, segments: int, mu: float, baseline: bool, jit: bool,
            time_limit: float | None, plan: bool) -> dict:
    """One configuration in this process; returns the measurements as a dict."""
    if not jit:
        os.environ["EMTRAJ_JIT"] = "0"
    # imported here, after EMTRAJ_JIT is set: emtraj reads it when it compiles
    import emtraj
    from emtraj.planning.planner import DEFAULT_STARTS
    from emtraj.splines.grids import default_intervals
    from emtraj.splines.polynomial import make_spline

    # --baseline: CasADi's own Hessian of the whole MX graph instead of the structured one
    derivatives = "casadi" if baseline else "auto"
    options = {"ipopt": {"max_wall_time": float(time_limit)}} if time_limit else None

    robot = emtraj.load_robot(ROBOTS / robot_name)
    start, goal = (np.asarray(v, dtype=float) for v in TASKS[robot_name])
    rss0 = _rss_mb()
    out: dict = {"robot": robot_name, "joints": robot.dof, "segments": segments, "mu": mu}

    started = time.perf_counter()
    spline = make_spline("quintic", segments)
    planner = emtraj.Planner(robot)
    ocp = planner.ocp
    problem = emtraj.SplineTranscription(ocp, spline, default_intervals(segments))
    out["nlp_build"] = time.perf_counter() - started
    started = time.perf_counter()
    solver = problem.solver("ipopt", derivatives=derivatives, options=options)
    out["solver_build"] = time.perf_counter() - started
    out["points"], out["variables"] = problem.n_points, problem.n_free + 1
    rss_build = _rss_mb()

    task = planner.check_task(start, goal, mu, robot.motor_parameters)
    duration, free = planner.starting_guess(
        problem, task, robot.motor_parameters, DEFAULT_STARTS[0], 0
    )
    how = {"derivatives": derivatives, "solver_options": options}
    first = problem.solve(task, duration, free, **how)
    stats = solver.stats()
    out.update(
        solve=first.solve_time, iterations=first.iterations, status=first.status,
        capped=first.status == "Maximum_WallTime_Exceeded",
        hess_ms=1e3 * stats["t_wall_nlp_hess_l"] / max(stats["n_call_nlp_hess_l"], 1),
        jac_ms=1e3 * stats["t_wall_nlp_jac_g"] / max(stats["n_call_nlp_jac_g"], 1),
        hess_share=stats["t_wall_nlp_hess_l"] / max(first.solve_time, 1e-12),
        duration=first.duration, cost=first.cost,
    )
    again = problem.solve(task, first.duration, first.free_points, **how)
    out.update(resolve=again.solve_time, resolve_iterations=again.iterations)
    out["rss_peak"], out["rss_build"], out["rss_solve"] = (
        _rss_mb(), rss_build - rss0, _rss_mb() - rss_build)
    if plan:
        started = time.perf_counter()
        solution = planner.plan(start, goal, mu=mu, spline="quintic", segments=segments,
                                derivatives=derivatives, solver_options=options)
        out["plan"] = time.perf_counter() - started
        out["plan_solve"] = solution.stats.solve_time
        out["plan_feasible"] = bool(solution.audit.feasible)
    return out


def instruction_counts(robot_name: str) -> dict:
    import casadi as ca

    import emtraj

    robot = emtraj.load_robot(ROBOTS / robot_name)
    em = robot.electromechanics_function
    n = robot.dof
    z, w = ca.SX.sym("z", 4 * n), ca.SX.sym("w", 4 * n)
    electrical = [ca.SX.sym(s, n) for s in ("K", "R", "L", "eta")]
    y = ca.vertcat(*em(z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n:], *electrical))
    jac = ca.Function("j", [z, *electrical], [y, ca.jacobian(y, z)], {"cse": True})
    hess = ca.Function("h", [z, w, *electrical], [ca.hessian(ca.dot(w, y), z)[0]], {"cse": True})
    return {"em": em.n_instructions(), "jac": jac.n_instructions(),
            "hess": hess.n_instructions(), "hess_nnz": hess.nnz_out(0)}


def _child(args, robot_name, segments, mu) -> dict | None:
    command = [sys.executable, __file__, "--child", robot_name, str(segments), str(mu)]
    command += ["--baseline"] if args.baseline else []
    command += ["--no-jit"] if args.no_jit else []
    command += ["--plan"] if args.plan else []
    command += ["--time-limit", str(args.time_limit)] if args.time_limit else []
    done = subprocess.run(command, capture_output=True, text=True)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
    if done.returncode or not lines:
        print(f"  {robot_name} {segments}: failed\n{done.stderr[-2000:]}", file=sys.stderr)
        return None
    return json.loads(lines[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(TASKS))
    parser.add_argument("--segments", nargs="+", type=int, default=[3, 6, 10])
    parser.add_argument("--mu", nargs="+", type=float, default=[1.0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline", action="store_true")
    parser.add_argument("--no-jit", action="store_true")
    parser.add_argument("--plan", action="store_true")
    parser.add_argument("--time-limit", type=float, default=None)
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    parser.add_argument("--child", nargs=3, metavar=("ROBOT", "SEGMENTS", "MU"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child:
        robot_name, segments, mu = args.child[0], int(args.child[1]), float(args.child[2])
        print(json.dumps(run_one(robot_name, segments, mu, args.baseline, not args.no_jit,
                                 args.time_limit, args.plan)))
        return 0

    mode = "baseline (CasADi MX Hessian)" if args.baseline else (
        "structured Hessian" + ("" if args.no_jit else " + JIT of the per-point functions"))
    print(f"emtraj scaling benchmark: {mode}; medians of {args.repeat} processes\n")
    print("SX instructions per grid point (em: Γ, I, dI/dt, U; jac: em and ∂em/∂z; "
          "hess: ∇²_z wᵀem)")
    for robot_name in args.robots:
        counts = instruction_counts(robot_name)
        print(f"  {robot_name:13s} em {counts['em']:6d}  jac {counts['jac']:7d}  "
              f"hess {counts['hess']:7d} ({counts['hess_nnz']} nonzeros)")
    print()
    header = (f"{'robot':13s} {'n':>2s} {'seg':>3s} {'mu':>4s} {'pts':>4s} {'nx':>3s} "
              f"{'nlp s':>6s} {'solver s':>8s} {'solve s':>8s} {'iter':>5s} {'resolve s':>9s} "
              f"{'it':>4s} {'hess ms':>8s} {'jac ms':>7s} {'hess%':>5s} {'rss MB':>7s} "
              f"{'+build':>7s} {'+solve':>7s}")
    if args.plan:
        header += f" {'plan s':>7s}"
    print(header)
    rows = []
    for robot_name in args.robots:
        for segments in args.segments:
            for mu in args.mu:
                runs = [r for r in (_child(args, robot_name, segments, mu)
                                    for _ in range(args.repeat)) if r]
                if not runs:
                    continue

                def med(key, runs=runs):
                    return statistics.median(r[key] for r in runs)

                row = {k: (med(k) if isinstance(v, float) and not isinstance(v, bool) else v)
                       for k, v in runs[0].items()}
                row["iterations"] = int(med("iterations"))
                rows.append(row)
                mark = "*" if any(r["capped"] for r in runs) else " "
                line = (f"{robot_name:13s} {row['joints']:2d} {segments:3d} {mu:4.2g} "
                        f"{row['points']:4d} {row['variables']:3d} {row['nlp_build']:6.2f} "
                        f"{row['solver_build']:8.2f} {row['solve']:7.2f}{mark} "
                        f"{row['iterations']:5d} {row['resolve']:9.2f} "
                        f"{int(med('resolve_iterations')):4d} {row['hess_ms']:8.1f} "
                        f"{row['jac_ms']:7.1f} {100 * row['hess_share']:5.0f} "
                        f"{row['rss_peak']:7.0f} {row['rss_build']:7.0f} {row['rss_solve']:7.0f}")
                if args.plan:
                    line += f" {row['plan']:7.1f}" + ("" if row["plan_feasible"] else "!")
                print(line, flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
