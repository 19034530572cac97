"""Compiling small CasADi functions to C with the machine's compiler, cached on disk.

The planner's per-grid-point Jacobian and Hessian of the electro-mechanical model (eqs. 5, 7) are
evaluated thousands of times per solve for a 6–9 joint arm, and compiled they run several times
faster than in CasADi's virtual machine. For a large arm they are megabytes of straight-line C, on
which ``gcc -O1`` spends most of its time in register allocation, while ``-O0`` compiles them
several times faster for code only about twice as slow. The first plan on a new robot is
dominated by the compile, so large functions are compiled at ``-O0``
(:data:`LARGE_FUNCTION_FLAGS`), small ones at ``-O1`` (measured by
``benchmarks/benchmark_first_plan.py --compile-study``; ``docs/benchmarks.md``). Functions too
small to be worth a compiler run (:data:`MIN_INSTRUCTIONS`) stay in the virtual machine. Without
a compiler everything still works, with the same numbers, only slower.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from .progress import listening, report

_log = logging.getLogger(__name__)

#: C compiler flags for :func:`compiled` on functions of fewer than
#: :data:`LARGE_FUNCTION_BYTES` of C: -O1 runs them about 8x faster than CasADi's virtual machine.
JIT_FLAGS = ("-O1", "-fPIC", "-shared")

#: Flags for functions of at least :data:`LARGE_FUNCTION_BYTES` of C: -O0 compiles 5-10x faster
#: than -O1 and runs about 2x slower (still about 4x faster than the virtual machine).
LARGE_FUNCTION_FLAGS = ("-O0", "-fPIC", "-shared")

#: Generated C above this size [bytes] is compiled with :data:`LARGE_FUNCTION_FLAGS`.
LARGE_FUNCTION_BYTES = 150_000

#: Functions with fewer SX instructions than this in all stay uncompiled: the virtual machine
#: evaluates them in microseconds, less than a compiler run would save.
MIN_INSTRUCTIONS = 2_000

#: Compile rate [bytes of C per second of one core] at -O0 and -O1, for the progress estimate
#: (measured on an unloaded machine: ``docs/benchmarks.md``, the first plan on a new robot).
COMPILE_RATE = {"-O0": 400_000.0, "-O1": 100_000.0}


def jit_cache_dir() -> Path:
    """Where compiled functions are kept: ``$EMTRAJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/emtraj``,
    else ``~/.cache/emtraj``.
    """
    if os.environ.get("EMTRAJ_CACHE_DIR"):
        return Path(os.environ["EMTRAJ_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "emtraj"


def _start_compiler(compiler: str, flags: Sequence[str], work: str, name: str, source: str,
                    library: Path) -> subprocess.Popen:
    """Write ``source`` into the build folder ``work`` and start compiling it (not waited for).

    The compiler's stderr goes to ``work/stderr.txt``, a file rather than a pipe, so that it
    cannot block on a full pipe while it is polled.
    """
    c_file = os.path.join(work, f"{name}.c")
    with open(c_file, "w") as handle:
        handle.write(source)
    with open(os.path.join(work, "stderr.txt"), "wb") as err_file:
        return subprocess.Popen(
            [compiler, *flags, c_file, "-o", os.path.join(work, library.name), "-lm"],
            stdout=subprocess.DEVNULL, stderr=err_file,
        )


def compiled(functions: Sequence[ca.Function]) -> list[ca.Function]:
    """The SX functions compiled to C and loaded back (``casadi.external``), else unchanged.

    Each function's generated C source, with the compiler, its flags and the CasADi version, is
    hashed; the shared library is kept under :func:`jit_cache_dir` by that hash, so a function
    is compiled once per machine and loaded in milliseconds afterwards. The functions are
    compiled in parallel. Without a C compiler (``$CC``, else ``gcc`` or ``cc`` on the PATH), with
    ``EMTRAJ_JIT=0``, or when anything fails, the functions are returned as they are (CasADi's
    virtual machine: the same numbers, slower).
    """
    functions = list(functions)
    if os.environ.get("EMTRAJ_JIT", "1").strip().lower() in ("0", "false", "no", "off"):
        return functions
    if sum(f.n_instructions() for f in functions) < MIN_INSTRUCTIONS:
        return functions
    compiler = next((shutil.which(c) for c in (os.environ.get("CC"), "gcc", "cc")
                     if c and shutil.which(c)), None)
    if compiler is None:
        _log.info("no C compiler found: the per-point functions run uncompiled")
        return functions
    try:
        cache = jit_cache_dir()
        cache.mkdir(parents=True, exist_ok=True)
        jobs: list[tuple[subprocess.Popen, str, str, Path]] = []
        libraries = []
        folders: list[str] = []
        estimate, sizes = 0.0, []
        try:
            for f in functions:
                generator = ca.CodeGenerator(f"{f.name()}.c")
                generator.add(f)
                source = generator.dump()
                flags = LARGE_FUNCTION_FLAGS if len(source) >= LARGE_FUNCTION_BYTES else JIT_FLAGS
                key = hashlib.sha256("\0".join(
                    (source, compiler, " ".join(flags), str(getattr(ca, "__version__", "")),
                     platform.machine())
                ).encode()).hexdigest()[:32]
                library = cache / f"emtraj_{f.name()}_{key}.so"
                libraries.append(library)
                if not library.is_file():
                    work = tempfile.mkdtemp(prefix="build_", dir=cache)
                    folders.append(work)
                    jobs.append((_start_compiler(compiler, flags, work, f.name(), source, library),
                                 work, os.path.join(work, library.name), library))
                    seconds = len(source) / COMPILE_RATE.get(flags[0], COMPILE_RATE["-O1"])
                    estimate = max(estimate, seconds)  # in parallel: the longest one
                    sizes.append(f"{f.name()} ({len(source) / 1e6:.2f} MB, {flags[0]})")
            if jobs:
                _wait_reporting([job[0] for job in jobs],
                                "compiling " + ", ".join(sizes) + " to C",
                                estimate * max(1.0, len(jobs) / (os.cpu_count() or 1)))
            failed = False
            for process, work, out_file, library in jobs:
                process.wait()
                if process.returncode == 0:
                    os.replace(out_file, library)  # atomic: concurrent builds are safe
                else:
                    failed = True
                    err = Path(work, "stderr.txt").read_bytes()
                    _log.warning("compiling %s failed: %s", library.name, err.decode()[-500:])
        except BaseException:
            # SIGINT/SIGTERM (emtraj.support.interrupt) or a failure: stop the compilers
            for process, *_ in jobs:
                with contextlib.suppress(OSError):
                    process.kill()
                    process.wait()
            raise
        finally:
            for work in folders:  # no build_* folder is left in the cache
                shutil.rmtree(work, ignore_errors=True)
        if failed:
            return functions
        pairs = zip(functions, libraries, strict=True)
        return [ca.external(f.name(), str(lib)) for f, lib in pairs]
    except Exception as exc:  # the uncompiled functions give the same numbers
        _log.warning("compiling the per-point functions failed (%s): running them uncompiled", exc)
        return functions



def _wait_reporting(processes: Sequence[subprocess.Popen], message: str, estimate: float) -> None:
    """Wait for the compiler processes, telling the progress listener how far they are."""
    started = time.perf_counter()
    report("compile", message, 0.0 if listening() else None, estimate)
    while listening() and any(p.poll() is None for p in processes):
        time.sleep(0.25)
        elapsed = time.perf_counter() - started
        report("compile", message, min(elapsed / estimate, 0.99) if estimate > 0 else None,
               estimate)
    for p in processes:
        p.wait()
    if listening():
        report("compile", message, 1.0, estimate)
