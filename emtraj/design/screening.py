"""Cheap rejection: necessary conditions a candidate must meet before any solve.

Each test is necessary for the NLP the planner solves (eqs. 12-15 with transfer time
T_f <= T_max, the study's ``max_duration``), so a rejected candidate has no feasible plan; a
candidate that passes may still have none.

1. **Static hold** (eqs. 9b, 9c, 14f). At rest at the start and at the goal the joint torque is
   G(q) (eq. 5 with q̇ = q̈ = 0: the smoothed friction of eq. 2b vanishes at q̇ = 0), so
   |G_j(q)| / (N_j η_j K_j) must not exceed Ī_j = min(Ī_p, Ī_A) nor Ī_c (the planner's own test).
2. **Speed** (eqs. 3a, 8). Joint j travels d_j = |q_goal,j - q_start,j| within T_f <= T_max, so
   its mean speed d_j / T_f >= d_j / T_max cannot exceed the bound q̄̇_m,j / N_j on |q̇_j|.
3. **Friction energy** (eqs. 2b, 5). A rest-to-rest move ends with the kinetic energy it began
   with, so the work the joint torques do equals the potential-energy change ΔV plus the
   friction losses: Σ_j ∫ Γ_j q̇_j dt = ΔV + Σ_j ∫ (F_c,j tanh(q̇_j/ε) q̇_j + F_v,j q̇_j²) dt.
   With |Γ_j| <= Γ̄_j = K_j Ī_j N_j η_j, S_j = ∫ |q̇_j| dt in [d_j, T_max q̄̇_m,j / N_j],
   x·tanh(x) >= x - 1 and F_v >= 0, feasibility needs
   Σ_j (Γ̄_j - F_c,j) S_j >= ΔV - ε T_max Σ_j F_c,j for some admissible S_j, i.e.
   Σ_j max_S (Γ̄_j - F_c,j) S_j >= ΔV - ε T_max Σ_j F_c,j. It rejects drives whose peak torque
   does not exceed the Coulomb friction on every moving joint (and lifts that need more energy
   than the drives can supply). ΔV = ∫_0^1 G(q(s))·(q_goal - q_start) ds along the straight
   line (G is the gradient of V), by 8-point Gauss-Legendre quadrature.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.motors import Motor
from ..model.robot import Robot
from .tasks import DesignTask

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


def screen(robot: Robot, motors: Sequence[Motor], tasks: Sequence[DesignTask],
           max_duration: float) -> str | None:
    """The reason the first failed necessary test gives, or None if all pass. ``motors`` are the
    rows of every planned joint, in the robot's joint order.
    """
    gear = np.array([m.gear_ratio for m in motors])
    torque_per_amp = np.array([m.torque_constant * m.gear_ratio * m.gear_efficiency
                               for m in motors])                        # [N·m/A] at the joint
    current_limit = np.array([m.current_limit for m in motors])        # Ī [A]
    continuous = np.array([m.continuous_current for m in motors])      # Ī_c [A]
    speed_limit = np.array([m.max_motor_speed for m in motors]) / gear  # [rad/s] at the joint
    peak_torque = torque_per_amp * current_limit                        # Γ̄ [N·m]
    coulomb = np.asarray(robot.coulomb_friction, dtype=float)
    for task in tasks:
        start, goal = np.array(task.start), np.array(task.goal)
        for where, q in (("start", start), ("goal", goal)):
            need = np.abs(robot.gravity_torque(q)) / torque_per_amp
            for j, joint in enumerate(robot.joint_names):
                for limit, name in ((current_limit[j], "current bound Ī (eq. 9b)"),
                                    (continuous[j], "continuous current Ī_c (eq. 14f)")):
                    if need[j] > limit:
                        return (f"task '{task.name}': cannot hold the {where} against gravity: "
                                f"joint '{joint}' needs {need[j]:.4g} A, more than its {name} "
                                f"of {limit:.4g} A")
        distance = np.abs(goal - start)
        for j, joint in enumerate(robot.joint_names):
            if distance[j] / max_duration > speed_limit[j]:
                return (f"task '{task.name}': joint '{joint}' must move {distance[j]:.4g} rad "
                        f"within {max_duration:g} s, a mean speed of "
                        f"{distance[j] / max_duration:.4g} rad/s above its motor-speed bound "
                        f"{speed_limit[j]:.4g} rad/s at the joint (eqs. 3a, 8)")
        lift = potential_energy_change(robot, start, goal)
        surplus = peak_torque - coulomb
        reach = np.where(surplus > 0, speed_limit * max_duration, distance)
        supply = float(np.sum(surplus * reach))
        demand = lift - robot.friction_smoothing * max_duration * float(np.sum(coulomb))
        if supply < demand:
            return (f"task '{task.name}': the drives cannot supply the energy the move needs: "
                    f"at most {supply:.4g} J beyond Coulomb friction against {demand:.4g} J "
                    "(lift minus the smoothed-friction allowance; eqs. 2b, 5): the peak joint "
                    f"torques {np.round(peak_torque, 4).tolist()} N m do not exceed the "
                    f"friction {np.round(coulomb, 4).tolist()} N m")
    return None


def potential_energy_change(robot: Robot, start: np.ndarray, goal: np.ndarray) -> float:
    """V(goal) - V(start) [J] as the line integral of the gravity torque G(q) [N·m]."""
    step = goal - start
    total = 0.0
    for node, weight in zip(_GAUSS_NODES, _GAUSS_WEIGHTS, strict=True):
        s = 0.5 * (node + 1.0)
        total += 0.5 * weight * float(np.dot(robot.gravity_torque(start + s * step), step))
    return total
