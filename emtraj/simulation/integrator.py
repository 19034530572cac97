"""The fixed-step integrator: classical fourth-order Runge-Kutta on (q, q̇, I).

The step h is a whole fraction of the controller period T_c (so that every controller tick falls
on a step) and, by default, the largest such fraction not above

    h_max = min( min_j(L_j/R_j) / 20,  0.5 / ω_i,  T_c )

i.e. at least 20 steps per electrical time constant L/R (eq. 7a) and at most 0.5 rad of the
current loop's first-order response per step (where RK4's error on e^(−ω_i t) is below 3e−4 of
the step's change). The right-hand side is continuous but not smooth (saturations, the stick
band); RK4 is then first order at the kinks, which the step-halving test bounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.motors import MotorParameters
from ..support.parsing import check_number
from .errors import SimulationInputError
from .plant import RobotPlant

#: Steps per electrical time constant min(L/R) of the default step.
STEPS_PER_TIME_CONSTANT = 20
#: Largest ω_i·h [rad] of the default step (current-loop response per step).
MAX_LOOP_PHASE_PER_STEP = 0.5
#: Smallest number of steps per electrical time constant a step given by the user may have.
MIN_STEPS_PER_TIME_CONSTANT = 5
#: A simulation longer than this many steps is refused (it would take hours).
MAX_STEPS = 20_000_000

State = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(q [rad or m], q̇ [rad/s or m/s], I [A]); the integrator stacks them into one vector x."""


def electrical_time_constant(motors: MotorParameters) -> float:
    """min_j L_j / R_j [s]."""
    return float(np.min(np.asarray(motors.inductance) / np.asarray(motors.resistance)))


def integration_step(
    period_s: float, motors: MotorParameters, loop_omega: float, step_s: float | None = None
) -> tuple[float, int]:
    """(h [s], steps per controller period) for the controller period T_c = ``period_s``.

    ``step_s`` None: the default of the module docstring. A given ``step_s`` must be at most
    T_c, at most min(L/R)/5 and resolve the current loop (ω_i·h ≤ 0.5); it is then reduced to
    the nearest whole fraction of T_c.
    """
    tau = electrical_time_constant(motors)
    if step_s is None:
        largest = min(tau / STEPS_PER_TIME_CONSTANT, MAX_LOOP_PHASE_PER_STEP / loop_omega,
                      period_s)
    else:
        step_s = check_number(step_s, "integration step", SimulationInputError, low=0.0,
                              low_open=True, unit="s", expected="a step")
        if step_s > period_s * (1 + 1e-12):
            raise SimulationInputError(
                f"controller rate {1 / period_s:g} Hz is above the integrator's rate "
                f"{1 / step_s:g} Hz (step {step_s:g} s); lower the rate or the step"
            )
        if step_s > tau / MIN_STEPS_PER_TIME_CONSTANT:
            raise SimulationInputError(
                f"integration step {step_s:g} s is not well below the electrical time constant "
                f"min(L/R) = {tau:g} s; expected at most {tau / MIN_STEPS_PER_TIME_CONSTANT:g} s"
            )
        if loop_omega * step_s > MAX_LOOP_PHASE_PER_STEP * (1 + 1e-12):
            raise SimulationInputError(
                f"current-loop bandwidth {loop_omega / (2 * math.pi):g} Hz is above what the "
                f"integrator resolves with a step of {step_s:g} s (at most "
                f"{MAX_LOOP_PHASE_PER_STEP / (2 * math.pi * step_s):g} Hz); lower the bandwidth "
                "or the step"
            )
        largest = step_s
    per_period = max(1, math.ceil(period_s / largest - 1e-9))
    return period_s / per_period, per_period


Rates = Callable[[np.ndarray], np.ndarray]
"""x -> dx/dt for a stacked state vector x (e.g. (q, q̇, I))."""


def rk4_step(rates: Rates, x: np.ndarray, h: float, first: np.ndarray | None = None
             ) -> np.ndarray:
    """One classical RK4 step of ``rates(x) -> dx/dt``; ``first`` may hold ``rates(x)``."""
    k1 = first if first is not None else rates(x)
    half = 0.5 * h
    k2 = rates(x + half * k1)
    k3 = rates(x + half * k2)
    k4 = rates(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


@dataclass(frozen=True, eq=False)
class OpenLoopRun:
    """The state of a plant driven by given voltages, at times ``t`` (rows)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    current: np.ndarray


def run_open_loop(
    plant: RobotPlant,
    voltage: Callable[[float], np.ndarray] | np.ndarray,
    duration_s: float,
    step_s: float,
    initial: State,
) -> OpenLoopRun:
    """Integrate the plant with RK4 under voltages U(t) [V] (a function of t [s], or constant),
    without controller or amplifier: e.g. a motor at constant voltage, or motor identification.
    """
    n = max(1, math.ceil(duration_s / step_s - 1e-9))
    if n > MAX_STEPS:
        raise SimulationInputError(f"{n} integration steps: more than {MAX_STEPS}")
    h = duration_s / n
    dof = plant.model.nv
    t = np.arange(n + 1) * h
    states = np.empty((n + 1, 3 * dof))
    x = np.concatenate([np.asarray(part, dtype=float).reshape(dof) for part in initial])
    for k in range(n + 1):
        states[k] = x
        if k == n:
            break
        u_now = np.asarray(voltage(t[k]) if callable(voltage) else voltage, dtype=float)

        def rates(y: np.ndarray, u: np.ndarray = u_now) -> np.ndarray:
            v = y[dof:2 * dof]
            d = plant.derivatives(y[:dof], v, y[2 * dof:], u)
            return np.concatenate((v, d.acceleration, d.current_rate))

        x = rk4_step(rates, x, h)
    return OpenLoopRun(t=t, q=states[:, :dof], qd=states[:, dof:2 * dof],
                       current=states[:, 2 * dof:])
