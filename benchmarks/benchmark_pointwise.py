"""The adaptive levels' derivatives and IPOPT's BLAS threads, side by side in one run.

Part 1, derivatives: on a uniform quintic B-spline of the SCARA (48 spans) and of the UR5
(24 spans), 4 grid intervals per span, without the RMS rows (as the adaptive levels build them
until the audit asks for those rows), this prints per derivative mode (``pointwise``:
:mod:`emtraj.transcription.pointwise`; ``structured``: :mod:`emtraj.transcription.structured`;
``casadi``: CasADi's own, expanded to SX for the SCARA as the solver does) the seconds to build
the Hessian and Jacobian functions (pointwise: once more, as every later level of the same
problem does), the milliseconds per call of each (median of ``--calls``), and the largest
difference to CasADi's own, relative to its largest entry.

Part 2, threads: one IPOPT run of the same UR5 B-spline NLP (6 spans, μ = 1, from the
minimum-jerk guess) in a fresh process per thread count of the BLAS under MUMPS
(``EMTRAJ_BLAS_THREADS``, :mod:`emtraj.support.threads`), first on the otherwise idle machine, then
with a
busy process spinning on another core (``--no-busy`` skips that); wall and CPU seconds of the run.

Part 3, point threads: the pointwise Hessian and Jacobian of the Panda's 22-span B-spline NLP
(6 intervals per span, as the adaptive level of that size builds it) in a fresh process per
``EMTRAJ_POINT_THREADS`` (1, 2; :func:`emtraj.support.threads.point_map`), idle and beside a busy
process: milliseconds per call (median), and whether the Hessian is the same to the last bit.

Run from the repository root (the compile cache of :mod:`emtraj.support.codegen` warm, else the
first
pointwise build includes compiling)::

    python benchmarks/benchmark_pointwise.py
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import numpy as np

import emtraj
import emtraj.support.threads
from emtraj.constraints import DEFAULT_CONSTRAINTS
from emtraj.ocp import Task
from emtraj.planning.planner import DEFAULT_STARTS
from emtraj.splines.bspline import BSplineFamily

ROBOTS = Path(__file__).resolve().parent.parent / "robots"

#: (robot folder, spans) of part 1.
CASES = (("scara_irccyn", 48), ("ur5", 24))

#: The UR5 move of part 2 (the base swing of benchmarks/benchmark_toppra.py).
UR5_MOVE = ((0.0, -1.57, 1.57, -1.57, -1.57, 0.0), (2.0, -1.57, 1.57, -1.57, -1.57, 0.0))


def load(folder: str) -> emtraj.Robot:
    with warnings.catch_warnings():  # the UR5 URDF's placeholder transmissions
        warnings.simplefilter("ignore", UserWarning)
        return emtraj.load_robot(ROBOTS / folder)


def transcription(robot: emtraj.Robot, spans: int) -> emtraj.SplineTranscription:
    instant = tuple(c for c in DEFAULT_CONSTRAINTS if not c.over_the_move)
    ocp = emtraj.OptimalControlProblem(robot, instant)
    return emtraj.SplineTranscription(ocp, BSplineFamily.uniform(spans, 5, 2), 4)


def casadi_functions(nlp: emtraj.SplineTranscription, expand: bool) -> dict[str, ca.Function]:
    d = nlp.nlp
    x, p, f, g = d["x"], d["p"], d["f"], d["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    hess = ca.Function("h", [x, p, lam_f, lam_g],
                       [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])])
    jac = ca.Function("j", [x, p], [g, ca.jacobian(g, x)])
    if expand:
        hess, jac = hess.expand(), jac.expand()
    return {"hess_lag": hess, "jac_g": jac}


def per_call_ms(function: ca.Function, args: tuple, calls: int) -> float:
    times = []
    for _ in range(calls):
        started = time.perf_counter()
        function(*args)
        times.append(time.perf_counter() - started)
    return 1e3 * statistics.median(times)


def part_derivatives(calls: int) -> None:
    print(f"{'robot':<13} {'spans':>5} {'mode':<11} {'build [s]':>10} {'again [s]':>10} "
          f"{'hess [ms]':>10} {'jac [ms]':>9} {'max diff':>9}")
    for folder, spans in CASES:
        robot = load(folder)
        nlp = transcription(robot, spans)
        rng = np.random.default_rng(0)
        x = np.concatenate([[1.3], rng.uniform(-1.0, 1.0, nlp.n_free)])
        p = nlp.parameters(Task(rng.uniform(-1, 1, robot.dof), rng.uniform(-1, 1, robot.dof),
                                0.4))
        lam_g = rng.normal(size=nlp.nlp["g"].shape[0])
        args_h, args_j = (x, p, 0.7, lam_g), (x, p)
        builders = {
            "pointwise": nlp.pointwise_functions,
            "structured": nlp.derivative_functions,
            "casadi": functools.partial(casadi_functions, nlp, robot.dof <= 3),
        }
        reference = None
        rows = []
        for mode, build in builders.items():
            started = time.perf_counter()
            functions = build()
            built = time.perf_counter() - started
            again = ""
            if mode == "pointwise":
                started = time.perf_counter()
                build()
                again = f"{time.perf_counter() - started:.3f}"
            hess = np.asarray(ca.DM(functions["hess_lag"](*args_h)))
            if mode == "casadi":
                reference = hess
            rows.append((mode, built, again, per_call_ms(functions["hess_lag"], args_h, calls),
                         per_call_ms(functions["jac_g"], args_j, calls), hess))
        assert reference is not None
        scale = np.max(np.abs(reference))
        for mode, built, again, hess_ms, jac_ms, hess in rows:
            diff = np.max(np.abs(hess - reference)) / scale
            print(f"{folder:<13} {spans:>5} {mode:<11} {built:>10.3f} {again:>10} "
                  f"{hess_ms:>10.2f} {jac_ms:>9.2f} {diff:>9.1e}")


def one_run() -> dict:
    """Part 2's IPOPT run in this process (``EMTRAJ_BLAS_THREADS`` read by
    emtraj.support.threads)."""
    robot = load("ur5")
    nlp = transcription(robot, 6)
    planner = emtraj.Planner(robot)
    task = Task(np.asarray(UR5_MOVE[0]), np.asarray(UR5_MOVE[1]), 1.0)
    duration, free = planner.starting_guess(nlp.spline, task, robot.motor_parameters,
                                            DEFAULT_STARTS[0], 0)
    nlp.solver("ipopt")  # built before the clock starts
    started, cpu = time.perf_counter(), time.process_time()
    result = nlp.solve(task, duration, free)
    return {"wall": time.perf_counter() - started, "cpu": time.process_time() - cpu,
            "iterations": result.iterations, "T": result.duration,
            "threads": os.environ.get("EMTRAJ_BLAS_THREADS", "")}


def point_run(calls: int) -> dict:
    """Part 3 in this process (``EMTRAJ_POINT_THREADS`` read when the functions are built)."""
    robot = load("panda")
    instant = tuple(c for c in DEFAULT_CONSTRAINTS if not c.over_the_move)
    ocp = emtraj.OptimalControlProblem(robot, instant)
    nlp = emtraj.SplineTranscription(ocp, BSplineFamily.uniform(22, 5, 2), 6)
    functions = nlp.pointwise_functions()
    rng = np.random.default_rng(0)
    x = np.concatenate([[0.3], rng.uniform(-1.0, 1.0, nlp.n_free)])
    p = nlp.parameters(Task(rng.uniform(-1, 1, robot.dof), rng.uniform(-1, 1, robot.dof), 1.0))
    lam_g = rng.normal(size=nlp.nlp["g"].shape[0])
    args_h, args_j = (x, p, 0.7, lam_g), (x, p)
    hess = np.asarray(ca.DM(functions["hess_lag"](*args_h)))
    return {"hess_ms": per_call_ms(functions["hess_lag"], args_h, calls),
            "jac_ms": per_call_ms(functions["jac_g"], args_j, calls),
            "points": nlp.n_points,
            "hess": hess.ravel().tolist(), "threads": emtraj.support.threads.point_threads()}


def part_point_threads(busy: bool, calls: int) -> None:
    print(f"\n{'load':<22} {'point threads':>13} {'points':>6} {'hess [ms]':>10} "
          f"{'jac [ms]':>9} {'same Hessian':>12}")
    loads = [("idle", False)] + ([("a busy process beside", True)] if busy else [])
    for label, with_busy in loads:
        with beside(with_busy):
            first = None
            for threads in ("1", "2"):
                env = dict(os.environ, EMTRAJ_POINT_THREADS=threads)
                out = subprocess.run([sys.executable, __file__, "--point-run",
                                      "--calls", str(calls)], env=env,
                                     capture_output=True, text=True, check=True)
                row = json.loads(out.stdout.strip().splitlines()[-1])
                first = first or row["hess"]
                same = "yes" if row["hess"] == first else "NO"
                print(f"{label:<22} {row['threads']:>13} {row['points']:>6} "
                      f"{row['hess_ms']:>10.2f} {row['jac_ms']:>9.2f} {same:>12}")


def spin(stop) -> None:
    while not stop.is_set():
        sum(range(10_000))


@contextlib.contextmanager
def beside(busy: bool) -> Iterator[None]:
    """Within the block, a process spinning on another core (when ``busy``)."""
    if not busy:
        yield
        return
    stop = multiprocessing.Event()
    spinner = multiprocessing.Process(target=spin, args=(stop,))
    spinner.start()
    try:
        yield
    finally:
        stop.set()
        spinner.join()


def part_threads(busy: bool) -> None:
    print(f"\n{'load':<22} {'BLAS threads':>12} {'wall [s]':>9} {'cpu [s]':>8} {'iterations':>10} "
          f"{'T_f [s]':>8}")
    loads = [("idle", False)] + ([("a busy process beside", True)] if busy else [])
    for label, with_busy in loads:
        with beside(with_busy):
            for threads in ("1", "2"):
                env = dict(os.environ, EMTRAJ_BLAS_THREADS=threads)
                out = subprocess.run([sys.executable, __file__, "--one-run"], env=env,
                                     capture_output=True, text=True, check=True)
                row = json.loads(out.stdout.strip().splitlines()[-1])
                print(f"{label:<22} {threads:>12} {row['wall']:>9.2f} {row['cpu']:>8.2f} "
                      f"{row['iterations']:>10} {row['T']:>8.4f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=20, help="calls per timing (median)")
    parser.add_argument("--no-busy", action="store_true", help="skip the run beside a busy core")
    parser.add_argument("--one-run", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--point-run", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one_run:
        print(json.dumps(one_run()))
        return
    if args.point_run:
        print(json.dumps(point_run(args.calls)))
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    part_derivatives(args.calls)
    part_threads(not args.no_busy)
    part_point_threads(not args.no_busy, args.calls)
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
