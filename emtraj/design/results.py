"""A study's results: the table's columns, ranking, the Pareto front, the printed summary and
the plots (matplotlib imported only when a plot is drawn).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .candidates import Candidate
from .evaluate import (
    CONSTRAINT_NAMES,
    Evaluation,
    cycle_time,
    rms_ratios,
    weighted_cost,
    worst_ratios,
)
from .tasks import DesignTask

#: Statuses in ranking order.
STATUS_ORDER = ("feasible", "infeasible", "rejected", "error")

Objective = str | Callable[[dict[str, Any]], float]


def columns(joints: Sequence[str], tasks: Sequence[DesignTask]) -> list[str]:
    """The output columns (units in the names). ``resolved_cold`` counts the candidate's tasks
    solved again from the default starts after a warm-started solve (it failed, or the
    warm-start guard of :mod:`emtraj.design.evaluate` proved it a worse optimum).
    """
    cols = ["rank", "candidate", "status", "reason", "objective", "cycle_time_s", "cost_s",
            "drive_mass_kg"]
    for j in joints:
        cols += [f"{j}.motor", f"{j}.gearhead", f"{j}.amplifier", f"{j}.gear_ratio"]
    for t in tasks:
        cols += [f"{t.name}.T_f_s", f"{t.name}.J_s"]
    for c in CONSTRAINT_NAMES:
        cols += [f"worst.{c}", f"worst.{c}.joint"]
    cols += [f"rms_over_Ic.{j}" for j in joints]
    cols += ["resolved_cold", "plans", "wall_s"]
    return cols


def row_of(evaluation: Evaluation, candidate: Candidate, joints: Sequence[str],
           tasks: Sequence[DesignTask]) -> dict[str, Any]:
    """One output row (numbers as floats; NaN when not applicable)."""
    row: dict[str, Any] = {
        "rank": "", "candidate": candidate.label, "status": evaluation.status,
        "reason": evaluation.reason, "objective": math.nan,
        "cycle_time_s": cycle_time(evaluation, tasks),
        "cost_s": weighted_cost(evaluation, tasks), "drive_mass_kg": candidate.drive_mass,
        "resolved_cold": evaluation.resolved, "plans": evaluation.plans,
        "wall_s": evaluation.wall_time,
    }
    choices = {c.joint: c for c in candidate.choices}
    for m in candidate.motors:
        c = choices.get(m.joint)
        row[f"{m.joint}.motor"] = c.motor if c else ""
        row[f"{m.joint}.gearhead"] = c.gearhead if c else ""
        row[f"{m.joint}.amplifier"] = c.amplifier if c else ""
        row[f"{m.joint}.gear_ratio"] = m.gear_ratio
    by_name = {o.name: o for o in evaluation.tasks}
    for t in tasks:
        o = by_name.get(t.name)
        row[f"{t.name}.T_f_s"] = o.duration if o else math.nan
        row[f"{t.name}.J_s"] = o.cost if o else math.nan
    worst = worst_ratios(evaluation)
    for name in CONSTRAINT_NAMES:
        ratio, joint = worst.get(name, (math.nan, ""))
        row[f"worst.{name}"], row[f"worst.{name}.joint"] = ratio, joint
    for j, ratio in rms_ratios(evaluation, joints).items():
        row[f"rms_over_Ic.{j}"] = ratio
    return row


def to_text(row: dict[str, Any]) -> dict[str, str]:
    """A row for the CSV: floats with 10 significant digits, NaN as empty, text on one line."""
    out = {}
    for key, value in row.items():
        if isinstance(value, float):
            out[key] = "" if math.isnan(value) else f"{value:.10g}"
        else:
            out[key] = one_line(str(value))
    return out


def one_line(text: str) -> str:
    """A field as the output file holds it: on one physical line (newlines become spaces), so
    that a row cut short by a kill is told by its missing newline.
    """
    return text.replace("\r\n", " ").replace("\r", " ").replace("\n", " ")


def from_text(row: dict[str, str]) -> dict[str, Any]:
    """A CSV row back to numbers where they are numbers."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        try:
            out[key] = float(value) if value != "" else math.nan
        except ValueError:
            out[key] = value
        if key in ("candidate", "status", "reason", "rank") or key.endswith(
                (".motor", ".gearhead", ".amplifier", ".joint")):
            out[key] = value
    return out


def objective_value(row: dict[str, Any], objective: Objective) -> float:
    """The value ranked on (smaller is better): a column name or a function of the row."""
    if callable(objective):
        return float(objective(row))
    column = {"cycle_time": "cycle_time_s", "cost": "cost_s",
              "drive_mass": "drive_mass_kg"}.get(objective, objective)
    value = row.get(column, math.nan)
    return float(value) if isinstance(value, (int, float)) else math.nan


def rank(rows: Sequence[dict[str, Any]], objective: Objective) -> list[dict[str, Any]]:
    """Feasible rows by objective, then infeasible, rejected and error rows; ties by label."""
    scored = []
    for row in rows:
        value = objective_value(row, objective) if row["status"] == "feasible" else math.nan
        scored.append({**row, "objective": value})

    def key(row):
        value = row["objective"]
        return (STATUS_ORDER.index(row["status"]) if row["status"] in STATUS_ORDER else 9,
                value if not math.isnan(value) else math.inf, row["candidate"])

    ordered = sorted(scored, key=key)
    for i, row in enumerate(ordered, start=1):
        row["rank"] = str(i)
    return ordered


def pareto_front(rows: Sequence[dict[str, Any]], x: str = "drive_mass_kg",
                 y: str = "cycle_time_s") -> list[dict[str, Any]]:
    """Feasible rows not dominated in (x, y), both minimised, sorted by x."""
    points = [r for r in rows if r["status"] == "feasible"
              and _finite(r.get(x)) and _finite(r.get(y))]
    points.sort(key=lambda r: (r[x], r[y]))
    front, best_y = [], math.inf
    for r in points:
        if r[y] < best_y:
            front.append(r)
            best_y = r[y]
    return front


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


@dataclass(frozen=True)
class StudyResult:
    """The ranked rows of a finished study."""

    rows: tuple[dict[str, Any], ...]
    joints: tuple[str, ...]
    tasks: tuple[DesignTask, ...]
    path: Path | None = None
    solved: int = 0
    """Candidates evaluated by this run (the others were read back from the output)."""

    @property
    def best(self) -> dict[str, Any] | None:
        """The best-ranked feasible row, or None when no assignment was feasible."""
        feasible = [r for r in self.rows if r["status"] == "feasible"]
        return feasible[0] if feasible else None

    def pareto(self, x: str = "drive_mass_kg", y: str = "cycle_time_s") -> list[dict[str, Any]]:
        """The feasible rows not dominated in (x, y), both minimised, sorted by x."""
        return pareto_front(self.rows, x, y)

    def summary(self, top: int = 5) -> str:
        """The best few with their binding limits, and counts by status."""
        counts = {s: sum(r["status"] == s for r in self.rows) for s in STATUS_ORDER}
        lines = [f"{len(self.rows)} candidates: " + ", ".join(f"{n} {s}"
                                                             for s, n in counts.items())]
        for r in [r for r in self.rows if r["status"] == "feasible"][:top]:
            mass = r["drive_mass_kg"]
            lines.append(f"#{r['rank']} cycle {r['cycle_time_s']:.4f} s"
                         + (f", drive mass {mass:.3f} kg" if _finite(mass) else "")
                         + f"  {r['candidate']}")
            binding = sorted(((r[f"worst.{c}"], c, r[f"worst.{c}.joint"])
                              for c in CONSTRAINT_NAMES if _finite(r.get(f"worst.{c}"))),
                             reverse=True)[:3]
            lines.append("    binding: " + ", ".join(f"{c} {ratio:.3f} ({joint})"
                                                     for ratio, c, joint in binding))
        if counts["feasible"] == 0:
            reasons = [r for r in self.rows if r["reason"]][:3]
            lines += [f"    {r['status']}: {r['candidate']}: {r['reason']}" for r in reasons]
        return "\n".join(lines)

    def plot_pareto(self, path: str | Path | None = None, x: str = "drive_mass_kg",
                    y: str = "cycle_time_s"):
        """Every feasible candidate in (x, y) with the Pareto front drawn through."""
        import matplotlib

        if path is not None:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        feasible = [r for r in self.rows if r["status"] == "feasible"
                    and _finite(r.get(x)) and _finite(r.get(y))]
        ax.scatter([r[x] for r in feasible], [r[y] for r in feasible], s=14, color="0.6",
                   label=f"feasible ({len(feasible)})")
        front = self.pareto(x, y)
        ax.plot([r[x] for r in front], [r[y] for r in front], "o-", color="C3",
                label=f"Pareto front ({len(front)})")
        ax.set_xlabel(AXIS_LABELS.get(x, x))
        ax.set_ylabel(AXIS_LABELS.get(y, y))
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


#: Axis labels of the Pareto plot for the study's own columns (any other column: its name).
AXIS_LABELS = {
    "drive_mass_kg": "drive mass (motors and gearheads) [kg]",
    "cycle_time_s": "cycle time Σ weight·T_f [s]",
    "cost_s": "Σ weight·J of eq. (12) [s]",
    "objective": "objective",
}


def plot_operating_points(solutions: dict[str, Any], motors: Sequence[Any],
                          joints: Sequence[str], path: str | Path | None = None,
                          rate_hz: float = 1000.0):
    """Per joint, each task's motor torque K·I [N·m] against motor speed N·q̇ [rad/s] on the
    motor's envelope as datasheets draw it: the continuous torque K·Ī_c, the short-term torque
    K·Ī, the voltage line K·(Ū - K·ω)/R (eq. 7a at steady state) and the speed bound.
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_joint = {m.joint: m for m in motors}
    fig, axes = plt.subplots(1, len(joints), figsize=(5.2 * len(joints), 4.2), squeeze=False)
    for ax, joint in zip(axes[0], joints, strict=True):
        m = by_joint[joint]
        k, top = m.torque_constant, m.max_motor_speed
        omega = np.linspace(-top, top, 201)
        volt = np.maximum(k * (m.voltage_limit - k * np.abs(omega)) / m.resistance, 0.0)
        short = np.minimum(k * m.current_limit, volt)
        ax.fill_between(omega, -short, short, color="C0", alpha=0.10, label="short-term K·Ī")
        ax.fill_between(omega, -np.minimum(k * m.continuous_current, volt),
                        np.minimum(k * m.continuous_current, volt), color="C2", alpha=0.25,
                        label="continuous K·Ī_c")
        for sign in (-1, 1):
            ax.axvline(sign * top, color="k", lw=0.8, ls="--")
        fastest = 0.0
        for i, (name, solution) in enumerate(solutions.items()):
            j = solution.robot.joint_names.index(joint)
            s = solution.sample(rate_hz)
            speed = m.gear_ratio * s.qd[:, j]
            fastest = max(fastest, float(np.max(np.abs(speed))))
            ax.plot(speed, k * s.current[:, j], color=f"C{i + 3}", lw=1.2, label=f"{name}")
        # the whole envelope, as a datasheet draws it: the speed bound and the voltage line in
        # view even when the traces use a small part of it
        span = 1.05 * max(top, fastest)
        ax.set_xlim(-span, span)
        ax.set_title(f"{joint}: N = {m.gear_ratio:g}")
        ax.set_xlabel("motor speed N·q̇ [rad/s]")
        ax.set_ylabel("motor torque K·I [N·m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
