"""SIGINT and SIGTERM stop CasADi solves and C compiles at once (emtraj.support.interrupt)."""

from __future__ import annotations

import os
import signal
import threading
import time

import casadi as ca
import pytest

from emtraj.support import codegen, interrupt
from emtraj.support.codegen import MIN_INSTRUCTIONS
from emtraj.support.interrupt import Interrupted, stop_on_signals


def send_later(signum, seconds):
    timer = threading.Timer(seconds, os.kill, (os.getpid(), signum))
    timer.start()
    return timer


def slow_nlp():
    """A chained Rosenbrock problem in 20 000 variables: IPOPT needs about 10 s for it."""
    x = ca.SX.sym("x", 20_000)
    f = ca.sum1((x[1:] - x[:-1] ** 2) ** 2) + ca.sum1((1 - x) ** 2)
    return ca.nlpsol("slow", "ipopt", {"x": x, "f": f, "g": ca.sin(x)}, {
        "print_time": False,
        "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-14, "max_iter": 3000,
                  "hessian_approximation": "limited-memory"},
    })


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_ipopt_and_check_raises_it(signum):
    solver = slow_nlp()
    with stop_on_signals():
        send_later(signum, 0.3)
        started = time.perf_counter()
        with pytest.raises(Interrupted) as caught:
            try:
                solver(x0=0.5, lbg=-0.9, ubg=0.9)  # CasADi swallows the exception ...
            finally:
                interrupt.check()  # ... and the flag brings it back
        assert time.perf_counter() - started < 3.0
    assert caught.value.exit_code == 128 + signum
    assert "interrupted by SIG" in str(caught.value)
    assert interrupt.requested() is None  # cleared once the handlers are gone
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_signal_during_a_compile_kills_the_compiler_and_leaves_no_build_folder(
        tmp_path, monkeypatch):
    # A "compiler" that hangs: the interrupt must not wait for it.
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\nexec sleep 60\n")
    fake.chmod(0o755)
    cache = tmp_path / "cache"
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("EMTRAJ_CACHE_DIR", str(cache))
    monkeypatch.setenv("EMTRAJ_JIT", "1")
    x = ca.SX.sym("x")
    y = x
    for k in range(MIN_INSTRUCTIONS):  # large enough to be compiled, not left to CasADi's VM
        y = ca.sin(y) * x + k
    function = ca.Function("hostile_chain", [x], [y])
    with stop_on_signals():
        send_later(signal.SIGTERM, 0.5)
        started = time.perf_counter()
        with pytest.raises(Interrupted):
            codegen.compiled([function])
        assert time.perf_counter() - started < 3.0
    assert [p.name for p in cache.iterdir()] == []
