"""The ε question of issue 9, settled by measurement: the former smoothed friction against the
exact model, on the paper's SCARA.

For every case of Tables 3 and 4 (Table 2's tasks, μ = 1, 0.6, 0.2, cubic and quintic splines,
the paper's segment count l), this script plans

* ``old``: with the former model, Coulomb friction F_c·tanh(q̇/ε), ε = 0.05 rad/s, in the NLP
  *and* in the audit (emtraj before issue 9), then re-checks that plan under the exact model
  (F_c·sign(q̇) while moving, any value in [−F_c, F_c] at rest; flips at reversals excluded
  from dI/dt): its worst ratio to any limit, which limit, and whether it exceeds 1 + 1e-3;
* ``new``: with the default, the exact model and its NLP rest band δ = 0.01 rad/s, audited
  under the exact model.

and prints T_f for both and the count of old plans the exact model rejects. ``--rest-band``
adds the new default with other δ on task 3 (what δ costs). Run from the repository root::

    python benchmarks/benchmark_friction.py               # 18 cases × 2 models, a few minutes
    python benchmarks/benchmark_friction.py --rest-band 0.001 --only-task 3
"""

from __future__ import annotations

import argparse
import pathlib
import time

import emtraj
from emtraj.audit.dense import FEASIBILITY_TOLERANCE, audit_trajectory
from emtraj.model.friction import FrictionModel
from emtraj.planning.paper import RESULTS, TASKS

ROBOT = pathlib.Path(__file__).resolve().parent.parent / "robots" / "scara_irccyn"

#: The former default: tanh(q̇/0.05), in the NLP and in the audit.
OLD = FrictionModel("smooth", smoothing=0.05)


def _plan(planner: emtraj.Planner, spline: str, task: int, mu: float, segments: int):
    try:
        return planner.plan(*TASKS[task], mu=mu, spline=spline, segments=segments)
    except emtraj.InfeasibleTrajectoryError:
        return None


def main() -> None:
    """Print the table of T_f under both models and the old plans' exact-model ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rest-band", type=float, nargs="*", default=[],
                        help="also plan with these rest bands δ [rad/s]")
    parser.add_argument("--only-task", type=int, choices=(1, 2, 3))
    args = parser.parse_args()
    base = emtraj.load_robot(ROBOT)
    old_robot = base.with_friction(OLD)
    old_planner = emtraj.Planner(old_robot, audit_friction=OLD)
    new_planner = emtraj.Planner(base)
    bands = {delta: emtraj.Planner(base.with_friction(FrictionModel(rest_band=delta)))
             for delta in args.rest_band}
    header = ("| spline | task | μ | l | T_f old [s] | worst exact ratio of the old plan | "
              "T_f new [s] | Δ T_f |"
              + "".join(f" T_f δ = {d:g} [s] |" for d in bands))
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    rejected, total = [], 0
    started = time.perf_counter()
    for (spline, task, mu), paper in RESULTS.items():
        if args.only_task is not None and task != args.only_task:
            continue
        total += 1
        old = _plan(old_planner, spline, task, mu, paper.segments)
        new = _plan(new_planner, spline, task, mu, paper.segments)
        extra = [_plan(p, spline, task, mu, paper.segments) for p in bands.values()]
        if old is not None:
            exact = audit_trajectory(old_robot, old)  # the exact model (the default)
            worst = exact.worst()
            excess = worst.ratio - 1.0
            verdict = (f"{worst.ratio:.4f} ({worst.constraint}, {worst.joint}"
                       f"{', t = 0' if worst.time == 0.0 else ''})")
            if excess > FEASIBILITY_TOLERANCE:
                rejected.append((spline, task, mu, worst))
                verdict = f"**{verdict}**"
        else:
            verdict = "no plan"

        def t_f(solution):
            return f"{solution.duration:.4f}" if solution is not None else "—"

        change = (f"{100 * (new.duration / old.duration - 1):+.2f} %"
                  if old is not None and new is not None else "—")
        print(f"| {spline} | {task} | {mu:g} | {paper.segments} | {t_f(old)} | {verdict} | "
              f"{t_f(new)} | {change} |" + "".join(f" {t_f(e)} |" for e in extra), flush=True)
    print(f"\n{len(rejected)} of {total} plans of the former model (ε = 0.05 rad/s) exceed a "
          f"limit by more than {100 * FEASIBILITY_TOLERANCE:g} % under the exact model"
          + "".join(f"\n  {s} task {t} μ = {m:g}: {w.constraint} of {w.joint} by "
                    f"{100 * (w.ratio - 1):.2f} % at t = {w.time:.3f} s"
                    for s, t, m, w in rejected))
    print(f"{time.perf_counter() - started:.0f} s wall")


if __name__ == "__main__":
    main()
