"""Where the first plan on a new robot spends its time: URDF parse, NLP build, C compile, solve.

    python benchmarks/benchmark_first_plan.py [--robot example-robot-data:xarm7] [--flags=-O0]
        [--compile-study]

Drafts a motor table (emtraj.drives.drafting, harmonic family) into a temporary folder, then plans
one
move (quintic, 3 segments, μ = 1) in a fresh Python process twice: *cold*, with EMTRAJ_CACHE_DIR
pointed at an empty temporary folder (the per-point functions are compiled to C), and *warm*,
with the same cache (the compiled libraries are loaded). Each process prints the time of every
stage; the C compile is timed by wrapping the planner's call to emtraj.support.codegen.compiled.

``--flags`` replaces emtraj.support.codegen.JIT_FLAGS' optimisation level in the child processes (a
side
by side of -O0 and -O1 needs two runs). ``--compile-study`` also compiles the two generated C
functions one by one at -O0 and -O1 and times one evaluation of each (compiled vs CasADi's
virtual machine), to see which flag pays. The machine's load is printed: compare runs side by
side, on the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: The move planned on each robot (joint values [rad], fingers [m]).
MOVES = {
    "example-robot-data:xarm7": ([0, 0, 0, 0.5, 0, 0.5, 0], [1, 0.5, 0.5, 1.5, 0.5, 1, 0.5]),
    "example-robot-data:z1": ([0, 0.5, -0.5, 0, 0, 0, 0], [1, 1.5, -1.5, 0.5, 0.5, 1, 0]),
    "example-robot-data:panda": ([0, -0.785, 0, -2.356, 0, 1.571, 0.785, 0.02],
                                 [0.5, -0.3, 0.3, -1.8, 0.3, 2.0, 1.2, 0.03, 0.03]),
}


def child(robot_source: str, folder: str, flags: str | None, study: bool) -> dict:
    """One plan in this process; the seconds of every stage."""
    started = time.perf_counter()
    import casadi as ca
    import numpy as np

    import emtraj
    import emtraj.support.codegen as codegen
    imported = time.perf_counter()
    if flags:
        codegen.JIT_FLAGS = (*flags.split(), *(f for f in codegen.JIT_FLAGS
                                               if not f.startswith("-O")))
    compile_seconds, compiled_functions = [], []
    original = codegen.compiled

    def timed_compile(functions):
        t0 = time.perf_counter()
        out = original(functions)
        compile_seconds.append(time.perf_counter() - t0)
        compiled_functions.extend(functions)
        return out

    # Time the compile where the planner calls it (emtraj.problem, or emtraj.transcription.*
    # after the restructure): every emtraj module that imported codegen.compiled by name.
    for name, module in list(sys.modules.items()):
        if name.startswith("emtraj") and getattr(module, "compiled", None) is original:
            module.compiled = timed_compile
    cpu0 = _cpu()
    t0 = time.perf_counter()
    robot = emtraj.load_robot(folder)
    loaded = time.perf_counter()
    start, goal = MOVES[robot_source]
    planner = emtraj.Planner(robot)
    solution = planner.plan(start, goal, mu=1.0, spline="quintic", segments=3)
    planned = time.perf_counter()
    cpu1 = _cpu()
    stats = solution.stats
    figures = {
        "import_s": imported - started,
        "urdf_and_table_s": loaded - t0,
        "plan_s": planned - loaded,
        "build_s": stats.build_time,
        "compile_s": sum(compile_seconds),
        "solve_s": stats.solve_time,
        "other_s": (planned - loaded) - stats.build_time - stats.solve_time,
        "wall_s": planned - started,
        "cpu_python_s": cpu1[0] - cpu0[0],
        "cpu_gcc_s": cpu1[1] - cpu0[1],
        "feasible": solution.feasible,
        "duration": solution.duration,
        "flags": " ".join(codegen.JIT_FLAGS),
    }
    if study:
        figures["study"] = compile_study(compiled_functions, ca, np)
    return figures


def compile_study(functions, ca, np) -> list[dict]:
    """Each generated C function compiled alone at -O0 and -O1: compile seconds, C size, and
    one evaluation [µs] compiled and in CasADi's virtual machine.
    """
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for f in functions:
            generator = ca.CodeGenerator(f"{f.name()}.c")
            generator.add(f)
            source = generator.dump()
            c_file = os.path.join(work, f"{f.name()}.c")
            Path(c_file).write_text(source)
            args = [np.random.default_rng(0).standard_normal(f.sparsity_in(i).shape)
                    for i in range(f.n_in())]
            vm = _per_call(f, args)
            for level in ("-O0", "-O1"):
                library = os.path.join(work, f"{f.name()}{level}.so")
                t0, cpu0 = time.perf_counter(), _cpu()[1]
                subprocess.run(["gcc", level, "-fPIC", "-shared", c_file, "-o", library, "-lm"],
                               check=True)
                seconds, gcc_cpu = time.perf_counter() - t0, _cpu()[1] - cpu0
                external = ca.external(f.name(), library)
                rows.append({"function": f.name(), "flags": level, "c_kb": len(source) / 1e3,
                             "compile_s": seconds, "compile_cpu_s": gcc_cpu,
                             "eval_us": _per_call(external, args), "vm_eval_us": vm})
    return rows


def _cpu() -> tuple[float, float]:
    """(CPU seconds of this process, CPU seconds of its finished children, e.g. gcc)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, children.ru_utime + children.ru_stime


def _per_call(f, args, repeat: int = 200) -> float:
    f(*args)
    t0 = time.perf_counter()
    for _ in range(repeat):
        f(*args)
    return (time.perf_counter() - t0) / repeat * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="example-robot-data:xarm7", choices=sorted(MOVES))
    parser.add_argument("--flags", help="optimisation flag for the C compile, e.g. -O0")
    parser.add_argument("--compile-study", action="store_true")
    parser.add_argument("--cache", help="compile cache folder to keep between runs (default: a "
                        "fresh temporary one, so the first run is cold)")
    parser.add_argument("--warm-runs", type=int, default=1, help="warm runs after the first")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.robot, args.child, args.flags, args.compile_study)))
        return

    sys.path.insert(0, str(HERE.parent))
    import emtraj
    from emtraj.drives.drafting import draft_motor_table

    with tempfile.TemporaryDirectory() as work:
        folder = Path(work) / "robot"
        cache = Path(args.cache) if args.cache else Path(work) / "cache"
        folder.mkdir()
        robot = emtraj.load_robot(args.robot)
        (folder / "motors.toml").write_text(draft_motor_table(robot, args.robot).text)
        env = {**os.environ, "EMTRAJ_CACHE_DIR": str(cache),
               "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
        print(f"{args.robot}: {robot.dof} joints, drafted harmonic table; quintic, 3 segments; "
              f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
        first = "first (cache kept)" if args.cache and cache.exists() else "cold"
        for run in (first, *["warm"] * args.warm_runs):
            command = [sys.executable, __file__, "--robot", args.robot, "--child", str(folder)]
            if args.flags:
                command.append(f"--flags={args.flags}")
            if args.compile_study and run == "cold":
                command.append("--compile-study")
            t0 = time.perf_counter()
            done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
            process = time.perf_counter() - t0
            figures = json.loads(done.stdout.strip().splitlines()[-1])
            print(f"  {run} ({figures['flags']}): process {process:.1f} s = import "
                  f"{figures['import_s']:.1f} + URDF and table {figures['urdf_and_table_s']:.2f}"
                  f" + plan {figures['plan_s']:.1f} s [NLP build "
                  f"{figures['build_s'] - figures['compile_s']:.1f} s, C compile "
                  f"{figures['compile_s']:.1f} s, solve {figures['solve_s']:.1f} s, audit and "
                  f"guesses {figures['other_s']:.1f} s]; T_f = {figures['duration']:.4f} s, "
                  + ("feasible" if figures["feasible"] else "INFEASIBLE"))
            print(f"    CPU: Python {figures['cpu_python_s']:.1f} s, gcc "
                  f"{figures['cpu_gcc_s']:.1f} s (less sensitive to the load than wall times)")
            for row in figures.get("study", []):
                print(f"    {row['function']:<8} {row['flags']}: {row['c_kb']:.0f} kB of C, "
                      f"compile {row['compile_s']:.1f} s wall / {row['compile_cpu_s']:.1f} s CPU, "
                      f"one evaluation {row['eval_us']:.1f} µs "
                      f"(virtual machine {row['vm_eval_us']:.1f} µs)")
        print(f"  load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
