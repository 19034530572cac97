"""Benchmark emtraj against TOPP-RA and against constant-limit profiles, through the motor model.

For the paper's SCARA tasks (Table 2) and four UR5 moves this script computes

(a) ``toppra``: TOPP-RA's time-optimal parameterisation of the straight joint-space line, under
    joint torque bounds K·Ī·N·η and joint speed bounds q̄̇_m / N (the bounds a torque-and-speed
    model of the drives gives; TOPP-RA has no voltage, current-rate or RMS-current bound);
(b) ``const-limits``: a jerk-limited (double-S) profile per joint with constant speed,
    acceleration and jerk limits derived conservatively from the worst case over the workspace,
    synchronised to the slowest joint by time scaling: the "commonly adopted constant limits"
    that the paper's introduction criticises;
(c) ``emtraj``: :func:`emtraj.plan` at μ = 1 with its default options (whatever the default
    planner is: ``emtraj.plan(robot, start, goal, mu=1)``), or ``--segments N``.

After the table, one line per case says whether emtraj's plan is at or below every peer profile
that is feasible under the motor model (every ratio ≤ 1.001 under the exact friction model,
``emtraj.audit_trajectory``): issue 10's "never slower than the simple baseline".

Every trajectory is then re-evaluated densely through the same electro-mechanical model (eq. 5
torque with friction and armature, eqs. 7 current and voltage) and the worst ratio of each
quantity to its limit is printed; a ratio above 1 means the drive could not follow the
trajectory. The emtraj ratios are those of its dense audit.

Run from the repository root (toppra is the ``benchmark`` extra,
``pip install emtraj[benchmark]``)::

    python benchmarks/benchmark_toppra.py            # every case (the default plans: long)
    python benchmarks/benchmark_toppra.py --only scara
    python benchmarks/benchmark_toppra.py --only panda --segments 3

Notes on the TOPP-RA set-up. TOPP-RA's torque constraint needs the torque in the form
a(s)·s̈ + b(s)·ṡ² + c(s), which the rigid-body dynamics are but friction is not: the
inverse-dynamics callback is emtraj's ``Robot.joint_torque`` of the robot with its friction set
to zero (the armature J_m·N² stays in), Coulomb friction is passed as TOPP-RA's dry friction
(exact on a straight line, where sign(q̇) is constant), and the viscous torque, linear in ṡ, is
taken off the torque bound at its largest value along the path (conservative). Passing the full
``joint_torque`` (friction included) as the callback would count F_v·q̇ and F_c·tanh(q̇/ε) as
if they grew with ṡ², which is wrong in both directions. The output is TOPP-RA's default
``ParametrizeSpline`` (a C² cubic spline in time through the grid), so the jerk, and with it
dI/dt and the L·dI/dt part of the voltage, is finite and computed exactly from the spline.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import emtraj
from emtraj.planning import baseline

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
PI = math.pi

#: The columns of the table: constraint name (as in emtraj.constraints) -> header.
RATIOS = {
    "current": "I/Ī",
    "voltage": "U/Ū",
    "motor_speed": "q̇m/q̄̇m",
    "current_rate": "İ/İ_A",
    "rms_current": "Irms/Ic",
}


@dataclass(frozen=True)
class Case:
    name: str
    robot: str
    start: tuple[float, ...]
    goal: tuple[float, ...]


CASES = (
    Case("scara task 1", "scara_irccyn", (0.0, -PI / 4), (2 * PI / 3, PI / 4)),
    Case("scara task 2", "scara_irccyn", (0.0, 0.0), (PI, 0.0)),
    Case("scara task 3", "scara_irccyn", (0.0, PI / 6), (PI / 4, 0.0)),
    # Base swing of 2 rad with the arm half folded (speed bound binds on the pan joint).
    Case("ur5 pan swing", "ur5", (0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
         (2.0, -1.57, 1.57, -1.57, -1.57, 0.0)),
    # Lift the stretched-out arm against gravity (shoulder and elbow, 1.5 rad each).
    Case("ur5 lift", "ur5", (0.0, -0.3, 0.3, -1.57, -1.57, 0.0),
         (0.0, -1.8, 1.8, -1.57, -1.57, 0.0)),
    # A short move of three joints with the arm folded: torque-bound, and the inertia is far
    # below its worst case (the move of tests/test_real_arms.py).
    Case("ur5 folded", "ur5", (0.0, -1.4, 2.4, -1.57, -1.57, 0.0),
         (0.5, -0.9, 1.9, -1.57, -1.57, 0.0)),
    # Every joint moves (pick-and-place-like reorientation).
    Case("ur5 six joints", "ur5", (0.5, -1.2, 1.0, -1.4, -1.57, 0.0),
         (-0.5, -1.8, 2.0, -0.6, -0.8, 1.0)),
    # -- issue 10's six moves: three speed-bound, three torque-bound ---------------------------
    # Speed-bound: a 3 rad swing of the base with both outer wrists swinging 3 rad too, the
    # arm half folded (little inertia for its speed limits).
    Case("ur5 base+wrists", "ur5", (-1.5, -1.57, 1.57, -1.57, -1.57, -1.5),
         (1.5, -1.57, 1.57, -1.57, 1.43, 1.5)),
    # Speed-bound: the Panda's base swings 4 rad, the forearm folded (the mimic fingers at 2 cm).
    Case("panda base swing", "panda", (-2.0, 0.0, 0.0, -2.5, 0.0, 2.5, 0.8, 0.02),
         (2.0, 0.0, 0.0, -2.5, 0.0, 2.5, 0.8, 0.02)),
    # Speed-bound: the Panda's three wrist joints swing 3–4 rad each.
    Case("panda wrists", "panda", (0.0, -0.3, 0.0, -2.0, -1.5, 0.5, -2.0, 0.02),
         (0.0, -0.3, 0.0, -2.0, 1.5, 3.0, 2.0, 0.02)),
    # Torque-bound: raise the folded UR5's upper arm against gravity, unfolding the elbow
    # (0.5 rad each: too short to reach the speed limits).
    Case("ur5 unfold up", "ur5", (0.0, -0.4, 2.6, -1.57, -1.57, 0.0),
         (0.0, -0.9, 2.1, -1.57, -1.57, 0.0)),
    # Torque-bound: the folded Panda leaning forward lifts its shoulder back and opens the
    # elbow against gravity (0.5 rad each).
    Case("panda fold lift", "panda", (0.0, 0.9, 0.0, -2.6, 0.0, 2.0, 0.8, 0.02),
         (0.0, 0.4, 0.0, -2.1, 0.0, 2.0, 0.8, 0.02)),
    # Torque-bound: the folded Panda rocks its shoulder through the vertical while the elbow
    # opens (0.6 and 0.4 rad).
    Case("panda over top", "panda", (0.0, -0.3, 0.0, -2.6, 0.0, 1.8, 0.8, 0.02),
         (0.0, 0.3, 0.0, -2.2, 0.0, 1.8, 0.8, 0.02)),
)


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


# -- the motor model, applied to any trajectory ---------------------------------------------------


def worst_ratios(robot: emtraj.Robot, t, q, qd, qdd, qddd) -> dict[str, tuple[float, str]]:
    """Worst |quantity / limit| and its joint, per constraint family, on the samples given: the
    same dense audit a plan gets (emtraj.audit_trajectory), applied to any trajectory."""
    samples = {"t": t, "q": q, "qd": qd, "qdd": qdd, "qddd": qddd}
    audit = emtraj.audit_trajectory(robot, samples)
    return {name: (c.ratio, c.joint) for name, c in audit.worst_by_constraint().items()}


def joint_limits(robot: emtraj.Robot):
    """Per joint (Ī·K·N·η, q̄̇_m/N, F_c, F_v): peak torque, speed bound and friction."""
    m = robot.motor_parameters
    torque = m.torque_constant * m.current_limit * m.gear_ratio * m.gear_efficiency
    speed = m.max_motor_speed / m.gear_ratio
    return torque, speed, np.asarray(robot.coulomb_friction), np.asarray(robot.viscous_friction)


# -- (a) TOPP-RA ------------------------------------------------------------------------------


def toppra_line(robot: emtraj.Robot, start, goal, parametrizer: str, gridpoints: int = 401):
    """TOPP-RA on the straight line start -> goal.

    Returns (T, sampler(t) -> (q, q̇, q̈, q⃛), current steps): with ``"ParametrizeConstAccel"``
    (TOPP-RA's own solution: s̈ constant between grid points) q̈ jumps at every grid point, the
    sampler gives q⃛ = 0 between the jumps, and ``current steps`` is the largest jump of the
    current at a grid point (including the start and end) divided by Ī, per joint; with
    ``"ParametrizeSpline"`` the trajectory is C² and ``current steps`` is zero.
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    start, goal = np.asarray(start, float), np.asarray(goal, float)
    path = toppra.SplineInterpolator([0.0, 1.0], np.vstack([start, goal]))
    torque, speed, coulomb, viscous = joint_limits(robot)
    rigid = dataclasses.replace(
        robot, coulomb_friction=np.zeros(robot.dof), viscous_friction=np.zeros(robot.dof)
    )
    # The largest path speed the joint speed bounds allow, and the viscous torque it gives.
    direction = goal - start
    moving = np.abs(direction) > 1e-12
    sd_max = np.min(speed[moving] / np.abs(direction[moving]))
    available = torque - viscous * np.abs(direction) * sd_max
    constraints = [
        toppra.constraint.JointVelocityConstraint(np.column_stack([-speed, speed])),
        toppra.constraint.JointTorqueConstraint(
            lambda q, qd, qdd: rigid.joint_torque(q, qd, qdd),
            np.column_stack([-available, available]), coulomb,
        ),
    ]
    instance = toppra.algorithm.TOPPRA(
        constraints, path, gridpoints=np.linspace(0.0, 1.0, gridpoints),
        parametrizer=parametrizer,
    )
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise RuntimeError("TOPP-RA found no parameterisation")
    duration = float(trajectory.duration)
    if parametrizer == "ParametrizeSpline":
        spline = trajectory.cspl  # scipy CubicSpline in time: derivatives of any order

        def sample(t):
            return tuple(spline(t, k) for k in range(4))

        return duration, sample, np.zeros(robot.dof)

    def sample(t):
        t = np.clip(t, 0.0, duration * (1 - 1e-12))
        q, qd, qdd = (np.atleast_2d(trajectory(t, k)) for k in range(3))
        return q, qd, qdd, np.zeros_like(q)

    # The current jumps where s̈ does: compare q̈ just before and just after every grid point.
    times = np.asarray(trajectory._ts)  # the grid points' times
    eps = 1e-9 * duration
    q, qd = np.atleast_2d(trajectory(times, 0)), np.atleast_2d(trajectory(times, 1))
    before = np.atleast_2d(trajectory(np.clip(times - eps, 0, duration), 2))
    after = np.atleast_2d(trajectory(np.clip(times + eps, 0, duration), 2))
    before[0], after[-1] = 0.0, 0.0  # at rest before the start and after the end
    motors = robot.motor_parameters
    step = np.abs(robot.joint_torque(q, qd, after) - robot.joint_torque(q, qd, before))
    steps = (step / (motors.gear_ratio * motors.gear_efficiency * motors.torque_constant)
             / motors.current_limit).max(axis=0)
    return duration, sample, steps


# -- (b) constant limits ------------------------------------------------------------------------


def constant_limit_profile(robot: emtraj.Robot, start, goal, limits: baseline.ConstantLimits):
    """The constant-limit profile of :mod:`emtraj.planning.baseline` (what ``emtraj.plan`` offers
    as its
    baseline at μ = 1): (T [s], sampler(t) -> (q, q̇, q̈, q⃛))."""
    profile = baseline.jerk_limited_profile(np.asarray(start, float), np.asarray(goal, float),
                                            limits)

    def sample(t):
        return tuple(profile.evaluate(t, k) for k in range(4))

    return profile.duration, sample


# -- the table ----------------------------------------------------------------------------------


def run_case(
    case: Case, robot: emtraj.Robot, limits: baseline.ConstantLimits, samples: int,
    notes: list[str],
    segments: int | None = None,
) -> list[dict]:
    rows = []
    log(f"[{case.name}] emtraj (mu = 1, segments = {segments or 'default'}) ...")
    started = time.perf_counter()
    options = {} if segments is None else {"segments": segments}
    solution = emtraj.plan(robot, case.start, case.goal, mu=1.0, **options)
    elapsed = time.perf_counter() - started
    worst = solution.audit.worst_by_constraint()
    rows.append(dict(case=case.name, method=f"emtraj l={solution.segments}",
                     T=solution.duration, seconds=elapsed,
                     ratios={k: (worst[k].ratio, worst[k].joint) for k in RATIOS}))
    log(f"[{case.name}] emtraj T = {solution.duration:.3f} s in {elapsed:.1f} s "
        f"(solve {solution.stats.solve_time:.1f} s, build {solution.stats.build_time:.1f} s, "
        f"{solution.stats.starts} starts, {solution.stats.refinements} refinements, "
        f"{solution.stats.iterations} iterations)")

    for parametrizer, label in (("ParametrizeConstAccel", "toppra c-acc"),
                                ("ParametrizeSpline", "toppra spline")):
        log(f"[{case.name}] TOPP-RA, {parametrizer} ...")
        started = time.perf_counter()
        duration, sample, steps = toppra_line(robot, case.start, case.goal, parametrizer)
        elapsed = time.perf_counter() - started
        t = np.linspace(0.0, duration, samples)
        ratios = worst_ratios(robot, t, *sample(t))
        if np.any(steps > 0):
            j = int(np.argmax(steps))
            ratios["current_rate"] = (math.inf, robot.joint_names[j])
            notes.append(f"{case.name}, {label}: the current steps by up to {steps[j]:.3f} Ī "
                         f"({short(robot.joint_names[j])}) at a grid point, an infinite dI/dt; "
                         "U/Ū is between the steps (without their L·dI/dt impulse)")
        rows.append(dict(case=case.name, method=label, T=duration, seconds=elapsed,
                         ratios=ratios))

    log(f"[{case.name}] constant limits ...")
    started = time.perf_counter()
    duration, sample = constant_limit_profile(robot, case.start, case.goal, limits)
    elapsed = time.perf_counter() - started
    t = np.linspace(0.0, duration, samples)
    rows.append(dict(case=case.name, method="const-limits", T=duration, seconds=elapsed,
                     ratios=worst_ratios(robot, t, *sample(t))))
    for row in rows:
        row["speedup"] = rows[0]["T"] / row["T"]
    return rows


def print_table(rows: list[dict]) -> None:
    header = (f"{'case':<15} {'method':<13} {'T [s]':>7} "
              + " ".join(f"{h:>16}" for h in RATIOS.values())
              + f" {'ok':>3} {'T_em/T':>7} {'cpu [s]':>7}")
    print(header)
    print("-" * len(header))
    for row in rows:
        cells = []
        for name in RATIOS:
            ratio, joint = row["ratios"][name]
            cells.append(f"{ratio:>7.3f} {short(joint):>8}")
        ok = "yes" if max(r for r, _ in row["ratios"].values()) <= 1.001 else "NO"
        print(f"{row['case']:<15} {row['method']:<13} {row['T']:>7.3f} " + " ".join(cells)
              + f" {ok:>3} {row['speedup']:>7.3f} {row['seconds']:>7.2f}")


#: A peer's T below emtraj's by at most this (relative) still counts as "at or below": the
#: solvers' tolerances on T_f.
T_TOLERANCE = 1e-6


def feasible(row: dict) -> bool:
    """Every ratio to a limit within emtraj's audit tolerance (and finite)."""
    return max(r for r, _ in row["ratios"].values()) <= 1.001


def print_verdicts(rows: list[dict]) -> None:
    """Per case: emtraj's T, the fastest peer feasible under the motor model, and whether
    emtraj is at or below every such peer."""
    print(f"\n{'case':<17} {'emtraj T [s]':>12}  {'fastest feasible peer':<28} verdict")
    cases = dict.fromkeys(r["case"] for r in rows)
    met = 0
    for case in cases:
        mine = [r for r in rows if r["case"] == case]
        ours, peers = mine[0], [r for r in mine[1:] if feasible(r)]
        if not peers:
            print(f"{case:<17} {ours['T']:>12.3f}  {'(no feasible peer)':<28} "
                  + ("at or below every feasible peer" if feasible(ours) else "emtraj INFEASIBLE"))
            met += feasible(ours)
            continue
        best = min(peers, key=lambda r: r["T"])
        ok = feasible(ours) and ours["T"] <= best["T"] * (1 + T_TOLERANCE)
        met += ok
        peer = f"{best['method']} {best['T']:.3f} s"
        print(f"{case:<17} {ours['T']:>12.3f}  {peer:<28} "
              + ("at or below every feasible peer" if ok
                 else f"SLOWER by {100 * (ours['T'] / best['T'] - 1):.1f} %"))
    print(f"emtraj at or below every feasible peer on {met} of {len(cases)} cases")


def short(joint: str) -> str:
    """A short joint name for the table."""
    for long, abbreviation in (("shoulder_pan", "pan"), ("shoulder_lift", "lift"),
                               ("elbow", "elbow"), ("wrist_", "w")):
        if joint.startswith(long):
            return abbreviation + (joint[len(long)] if long == "wrist_" else "")
    return joint


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="run only the cases whose name contains this text "
                                       "(several: comma separated)")
    parser.add_argument("--segments", type=int,
                        help="emtraj's spline segments (default: emtraj.plan's default options)")
    parser.add_argument("--samples", type=int, default=4001,
                        help="dense samples per trajectory for the motor-model re-evaluation")
    args = parser.parse_args(argv)
    try:
        import toppra  # noqa: F401
    except ImportError:
        log("toppra is not installed: pip install 'emtraj[benchmark]'")
        return 2

    robots, limits, rows, notes = {}, {}, [], []
    started = time.perf_counter()
    for case in CASES:
        if args.only and not any(part.strip() in case.name for part in args.only.split(",")):
            continue
        if case.robot not in robots:
            with warnings.catch_warnings():
                # The UR5 URDF's <transmission>s say mechanicalReduction 1 (ROS-control
                # placeholders); the motor table's gear ratio wins, with a warning per joint.
                warnings.simplefilter("ignore", UserWarning)
                robots[case.robot] = emtraj.load_robot(ROBOTS / case.robot)
            robot = robots[case.robot]
            limits[case.robot] = known = baseline.constant_limits(robot, robot.motor_parameters)
            log(f"{case.robot}: constant limits: speed {np.round(known.speed, 3)} rad/s, "
                f"acceleration {np.round(known.acceleration, 2)} rad/s^2, jerk "
                f"{np.round(known.jerk, 0)} rad/s^3")
        rows.extend(
            run_case(case, robots[case.robot], limits[case.robot], args.samples, notes,
                     args.segments)
        )
    print_table(rows)
    print_verdicts(rows)
    print(f"\nratio columns: worst |quantity / limit| over the move and the joint where it "
          f"happens; ok = every ratio <= 1.001 (emtraj's audit tolerance). T_em/T = T_emtraj / T "
          f"(< 1: emtraj is faster). Total {time.perf_counter() - started:.0f} s.")
    for note in notes:
        print("  " + note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
