"""A fine-mesh direct optimal-control reference for the spline planner (eqs. 5, 7, 12–14).

The spline NLP of :mod:`emtraj.problem` searches a small family: l ≤ 7 polynomial segments. This
module solves the *same* optimal control problem — same dynamics (eq. 5), motor model (eq. 7),
cost (eq. 12), boundary conditions (eq. 13) and constraint objects (eq. 14,
:data:`emtraj.constraints.DEFAULT_CONSTRAINTS`) — in a much richer family, so that a user can see
how far a spline plan is from the optimum.

>>> ref = reference_solution(robot, [0, np.pi / 6], [np.pi / 4, 0], mu=1.0)   # doctest: +SKIP
>>> ref.duration, ref.history                                                 # doctest: +SKIP

Transcription
-------------
The control is the jerk, constant on each of N equal intervals of the free transfer time T
(h = T/N); the states q, q̇, q̈ of every joint are integrated exactly between the nodes, so q is a
C² piecewise cubic. The NLP is written in normalised time τ = t/T ∈ [0, 1], like the spline NLP:
its variables are T, the node states z_k = (p, p', p'') = (q, T q̇, T² q̈) and the interval jerks
w_k = T³ q⃛. In these variables the exact triple-integrator step over Δτ = 1/N is a *linear*
equality (multiple-shooting continuity) and only the electro-mechanics depend on T. One SX
function of one node (kinematics → Γ, I, dI/dt, U) is mapped over the N + 1 nodes
(:meth:`casadi.Function.map`). The constraints of eq. (14) are the constraint objects, evaluated
on a symbolic :class:`~emtraj.constraints.Samples` of the nodes and imposed at every node, with
the jerk of the interval starting at the node (the last node: the last interval's). The voltage
(through L·dI/dt) and the current rate read the jerk, which jumps at every node; checked with
one side only, the optimiser would pick each interval's jerk to pass its starting node and let
the voltage at its other end run to twice its bound (measured on the SCARA). So the rows that
read the jerk are imposed again at every inner node with the jerk of the interval ending there:
every interval is checked at both ends with its own jerk. The RMS current (14f) uses the
trapezoidal rule on the nodes and the electrical term of eq. (12) the trapezoid of each interval
with its own jerk (the same rule where the integrand does not read the jerk). A mean over the
move is carried by a running sum (one equality per node, :class:`_LiftedSamples`), so the
Jacobian and Hessian stay sparse and the NLP builds in O(N). IPOPT solves it; for μ near 1 it
minimises (1 − ε) T + ε E with ε = :data:`MIN_TIME_REGULARISATION`, which makes the minimum-time
solution unique and costs at most ε·E in T.

Mesh refinement doubles N (20, 40, 80, … up to a cap) and warm-starts each mesh from the previous
one — primal values, which the finer mesh represents exactly (every old interval is two new ones
with the same jerk), and multipliers, interpolated — until T changes by less than ``rel_tol``
between two meshes.

What the reference is, honestly
-------------------------------
It is an *approximate* lower bound on the spline result, not a certified one:

- The constraints hold at the nodes only. Between nodes the limits may be exceeded; at
  N = 320 on the SCARA tasks 1–3 (μ = 1), evaluated 20 times per interval: the current by
  1.0–2.5 % (the cubic bulges between nodes), the voltage by 5–8 % (joint 2 at full current,
  where R·Ī is within 0.3 % of Ū: where its velocity reverses inside an interval, the smoothed
  Coulomb friction adds a spike of L·dI/dt ≈ 1.3 V, see
  :data:`emtraj.robot.DEFAULT_FRICTION_SMOOTHING`), the motor speed, current rate and RMS
  current not at all. The reference can therefore be optimistic against the continuous-time
  problem; the spline plans, in contrast, pass a dense audit.
- Its trajectory family (C² piecewise cubics with N ≫ l pieces) contains motions far richer than
  an l-segment spline — nearly bang-bang currents — which is why it lies below the spline
  result. It does not contain the quintic splines exactly, however, and with q̈(0) = q̈(T) = 0
  and a finite h the current cannot jump, so on a finite mesh T lies *above* the mesh limit by
  O(h): a pure double integrator converges to 2√(d/a) from above (T_N ≈ 2√(d/a) + h). On the
  SCARA's task 3 T falls by 2.6 %, 1.3 %, 0.6 %, 0.3 % and 0.15 % from N = 20 to N = 640, and
  meets a 0.1 % tolerance only at N = 1280 (0.015 %, T = 0.8040 s), once h ≈ 0.6 ms resolves the
  rise of the current under the current-rate bound (Ī / dĪ_A ≈ 1.2 ms); the default cap N = 320
  stops before that with ``converged=False``. :attr:`ReferenceSolution.extrapolated_duration`
  estimates the mesh limit while the differences halve (0.8029 s from N = 320, against 0.8040 s
  at N = 1280: it comes out low once finer meshes resolve the rise and T stops falling).
- The quadratures (trapezoid on the nodes) differ from the spline planner's (Simpson on its grid,
  trapezoid on the audit grid), so RMS currents and costs agree to O(h²) only.
- IPOPT is a local method: the result is a local optimum of the discretised problem. From the
  minimum-jerk guess and from the quintic plan the SCARA tasks end up to 0.1 % apart in T.
  Starting from the spline solution (``initial=``) keeps it near that plan's motion.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .constraints import DEFAULT_CONSTRAINTS, Constraint, Samples
from .errors import InfeasibleTrajectoryError, TaskError
from .motors import MotorParameters
from .problem import PARAMETER_FIELDS
from .robot import Robot
from .solve import CONVERGED, Planner
from .trajectory import evaluate_signals

__all__ = ["MeshResult", "ReferenceProblem", "ReferenceSolution", "reference_solution"]

#: Bounds on the transfer time T [s] (the spline planner's default bounds).
DURATION_BOUNDS = (0.01, 60.0)

#: IPOPT options. tol is the spline NLP's; max_iter is larger because the fine meshes of a
#: minimum-time problem take more iterations to settle their nearly bang-bang currents.
IPOPT_OPTIONS = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-8,
    "acceptable_tol": 1e-6,
    "max_iter": 3000,
    "mu_strategy": "adaptive",
}

#: Added on a refined mesh, which starts from the previous mesh's primal and dual solution: small
#: pushes off the bounds keep IPOPT near that solution, and with the multipliers given, the
#: adaptive barrier update starts from the small complementarity there instead of re-centring.
#: On the SCARA (N = 160 -> 320, tasks 1 and 2) this takes 44–69 iterations; a cold start from
#: the same primal point did not converge in 3000 (200 s), so a failed refinement is not retried
#: cold.
WARM_START_OPTIONS = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}

#: For μ near 1 the NLP minimises (1 − ε) T + ε E (E: the electrical term of eq. 12) with this
#: ε instead of T alone. A minimum-time optimum is not unique where a joint is not limiting (any
#: motion of it that stays within its limits is optimal), and IPOPT then wanders along those flat
#: directions on fine meshes: at N = 320 on the SCARA's task 2, 102 iterations (5.8 s) without
#: ε, 45 (2.6 s) with it. It raises T by at most ε / (1 − ε) · E, < 1e-4 s on the SCARA
#: (measured: +1.9e-6 s on task 2, +3.1e-6 s on task 1, 0 on task 3); ``regularisation=0`` in
#: :func:`reference_solution` solves for T alone.
MIN_TIME_REGULARISATION = 1e-4

#: The electro-mechanical signals are expanded to SX (faster derivatives) up to this many joints,
#: as in the spline NLP; larger robots keep the mapped MX graph.
EXPAND_MAX_DOF = 3

#: The motor fields (NLP parameters) that the per-node electro-mechanics read; the limits are read
#: by the constraint objects.
_MOTOR_SIGNAL_FIELDS = ("torque_constant", "resistance", "inductance", "gear_efficiency")


@dataclass(frozen=True)
class MeshResult:
    """What one mesh's IPOPT run gave."""

    intervals: int
    """N."""
    duration: float
    """T [s]."""
    cost: float
    """J [s] of eq. (12)."""
    energy: float
    """The electrical term ∫ Σ (U I / (Ū Ī))² dt [s] of eq. (12) (trapezoid of every interval
    with its own jerk)."""
    status: str
    """IPOPT's return status."""
    iterations: int
    build_time: float
    """Seconds spent building this mesh's NLP and solver now (0 when cached)."""
    solve_time: float
    """Seconds in IPOPT."""
    warm_start: bool
    """True when started from the previous mesh's primal and dual solution."""


@dataclass(frozen=True, eq=False)
class ReferenceSolution:
    """The fine-mesh optimum of eqs. (12)–(14); arrays are (nodes, joints) of the finest mesh."""

    duration: float
    """T [s] on the finest mesh."""
    cost: float
    """J [s] of eq. (12) on the finest mesh, with the weight μ asked for (not the regularised
    one; the electrical term by the trapezoid of every interval with its own jerk)."""
    intervals: int
    """N, the number of jerk intervals of the finest mesh."""
    history: tuple[tuple[int, float, float], ...]
    """(N, T [s], J [s]) for every mesh solved, coarsest first."""
    solve_time: float
    """Total wall time [s] of :func:`reference_solution`: NLP builds (when not cached), every
    IPOPT run and the guesses."""
    converged: bool
    """True when T changed by less than ``rel_tol`` (relative) on the last refinement."""
    t: np.ndarray
    """Node times [s], shape (N + 1,)."""
    q: np.ndarray
    """Joint positions at the nodes [rad or m]."""
    qd: np.ndarray
    """Joint velocities at the nodes [rad/s or m/s]."""
    qdd: np.ndarray
    """Joint accelerations at the nodes [rad/s² or m/s²]."""
    qddd: np.ndarray
    """Jerk of the interval starting at each node (the last node: the last interval's)."""
    current: np.ndarray
    """Motor currents I at the nodes [A] (eq. 7b)."""
    voltage: np.ndarray
    """Motor voltages U at the nodes [V] (eq. 7a), with the jerk convention above."""
    meshes: tuple[MeshResult, ...] = ()
    """Every mesh tried, including one that failed after the first (then the result is that of
    the last mesh that succeeded, and ``converged`` is False)."""

    @property
    def extrapolated_duration(self) -> float:
        """2 T_N − T_(N/2): the mesh limit of T if T converges at first order in h, as it does
        while the mesh cannot resolve the current's rises (see the module docstring); T_N
        itself on a single mesh. An estimate, not a bound."""
        if len(self.history) < 2:
            return self.duration
        (n_coarse, t_coarse, _), (n_fine, t_fine, _) = self.history[-2:]
        ratio = n_fine / n_coarse
        return (ratio * t_fine - t_coarse) / (ratio - 1.0)

    def evaluate(self, t) -> dict[str, np.ndarray]:
        """q, q̇, q̈, q⃛ (keys ``q qd qdd qddd``, rows = times) of the piecewise cubic at times
        t [s], exactly; t is clipped to [0, T]."""
        tau = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / self.duration, 0.0, 1.0)
        q, qd, qdd, qddd = _evaluate_piecewise(self.t / self.duration, *_normalised(self), tau)
        T = self.duration
        return {"q": q, "qd": qd / T, "qdd": qdd / T**2, "qddd": qddd / T**3}


def _normalised(ref: ReferenceSolution):
    """Node states (N + 1, n) and interval jerks (N, n) of a reference in normalised time."""
    T = ref.duration
    return ref.q, ref.qd * T, ref.qdd * T**2, ref.qddd[:-1] * T**3


def _evaluate_piecewise(nodes, p, dp, ddp, w, tau):
    """Exact triple integration in normalised time from node states (N + 1, n) on ``nodes`` and
    interval jerks (N, n): p, p', p'', p''' at ``tau`` (rows)."""
    n_intervals = len(nodes) - 1
    k = np.clip(np.searchsorted(nodes, tau, side="right") - 1, 0, n_intervals - 1)
    s = (tau - nodes[k])[:, None]
    jerk = w[k]
    x = p[k] + dp[k] * s + ddp[k] * s**2 / 2 + jerk * s**3 / 6
    v = dp[k] + ddp[k] * s + jerk * s**2 / 2
    a = ddp[k] + jerk * s
    return x, v, a, jerk


@dataclass(frozen=True)
class _LiftedSamples(Samples):
    """Samples whose symbolic means over the move are running sums held by NLP variables.

    A constraint over the whole move, such as the RMS current sqrt(mean(I²)) / Ī_c of eq.
    (14f), reads a sum over every node. Written directly, its constraint row depends on every
    node (a dense Jacobian row: with T's dense column, CasADi's colouring then needs ~N
    directional derivatives, an O(N²) build) and its Hessian couples all nodes (dense). Here
    :meth:`mean` introduces variables S (rows, N + 1) with S_0 = ω_0 f_0 and
    S_k = S_(k−1) + ω_k f_k (ω: the quadrature weights) — each equality reads one node — and
    returns S_N, so the constraint objects are used as they are and the NLP stays sparse.
    """

    lifted: list = field(default_factory=list)

    def mean(self, signal):
        if not self.symbolic:
            return super().mean(signal)
        weights = ca.DM(np.asarray(self.weights, dtype=float)).T
        terms = signal * ca.repmat(weights, signal.shape[0], 1)
        sums = ca.MX.sym(f"running_sum_{len(self.lifted)}", signal.shape[0], signal.shape[1])
        self.lifted.append((sums, terms))
        return sums[:, -1]


@dataclass(frozen=True)
class _RowFamily:
    """A block of constraint rows, for carrying multipliers from one mesh to another.

    kind: ``"interval"`` (rows × N, one column per interval: the continuity equalities),
    ``"node"`` (one row per node: a path constraint of one joint), ``"inner"`` (one row per
    inner node: the same with the jerk of the interval ending there), ``"move"`` (one row: a
    constraint over the whole move) or ``"sum"`` (rows × (N + 1): a running sum).
    """

    kind: str
    offset: int
    rows: int


class ReferenceProblem:
    """The jerk-controlled NLP on N equal intervals, built once and solved for any task.

    Decision vector: [T, vec(Z), vec(W), running sums] with Z (3n, N + 1) the normalised node
    states and W (n, N) the normalised interval jerks. Parameters: μ and the motor fields of
    :data:`emtraj.problem.PARAMETER_FIELDS`. The boundary conditions (eq. 13) are bounds on Z.
    """

    def __init__(
        self, robot: Robot, intervals: int, constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS
    ):
        if int(intervals) < 2:
            raise ValueError(f"the mesh needs at least 2 intervals, got {intervals}")
        started = time.perf_counter()
        robot.require_motors()
        self.robot = robot
        self.intervals = int(intervals)
        self.constraints = tuple(constraints)
        self.nodes = np.linspace(0.0, 1.0, self.intervals + 1)
        self.weights = np.full(self.intervals + 1, 1.0 / self.intervals)
        self.weights[[0, -1]] /= 2.0
        self._build()
        self._solvers: dict[bool, ca.Function] = {}
        self.build_time = time.perf_counter() - started

    # -- sizes -----------------------------------------------------------------------------------

    @property
    def n_base(self) -> int:
        """Variables before the running sums: T, the node states and the interval jerks."""
        return 1 + 3 * self.robot.dof * (self.intervals + 1) + self.robot.dof * self.intervals

    @property
    def n_variables(self) -> int:
        return self.n_base + self.n_lifted

    @property
    def last_node(self) -> int:
        """Index in x of the last node's states."""
        return 1 + 3 * self.robot.dof * self.intervals

    # -- building --------------------------------------------------------------------------------

    def _node_function(self) -> ca.Function:
        """(z, w, T, K, R, L, η) at one node -> (q, q̇, q̈, q⃛, Γ, I, dI/dt, U), eqs. (5), (7)."""
        n = self.robot.dof
        z, w, duration = ca.SX.sym("z", 3 * n), ca.SX.sym("w", n), ca.SX.sym("T")
        k, r, ell, eff = (ca.SX.sym(s, n) for s in ("K", "R", "L", "eta"))
        q, qd, qdd = z[:n], z[n:2 * n] / duration, z[2 * n:] / duration**2
        qddd = w / duration**3
        tau, current, current_rate, voltage = self.robot.electromechanics_function(
            q, qd, qdd, qddd, k, r, ell, eff
        )
        return ca.Function(
            "reference_node", [z, w, duration, k, r, ell, eff],
            [q, qd, qdd, qddd, tau, current, current_rate, voltage],
        )

    def _build(self) -> None:
        n, N = self.robot.dof, self.intervals
        n_points = N + 1
        duration = ca.MX.sym("T")
        z = ca.MX.sym("Z", 3 * n, n_points)
        w = ca.MX.sym("W", n, N)
        mu = ca.MX.sym("mu")
        motor_p = ca.MX.sym("motors", len(PARAMETER_FIELDS) * n)
        fields_ = {name: motor_p[i * n:(i + 1) * n] for i, name in enumerate(PARAMETER_FIELDS)}
        motors = MotorParameters(
            gear_ratio=ca.DM(self.robot.motor_parameters.gear_ratio), **fields_
        )

        # the exact triple integrator over Δτ = 1/N, every joint: z_(k+1) = A z_k + B w_k
        d = 1.0 / N
        step = np.array([[1.0, d, d**2 / 2], [0.0, 1.0, d], [0.0, 0.0, 1.0]])
        drive = np.array([[d**3 / 6], [d**2 / 2], [d]])
        a_matrix = ca.DM(np.kron(step, np.eye(n)))
        b_matrix = ca.DM(np.kron(drive, np.eye(n)))
        continuity = z[:, 1:] - (ca.mtimes(a_matrix, z[:, :-1]) + ca.mtimes(b_matrix, w))

        # every node with the jerk of the interval starting there (the last node: the last
        # interval's), and every inner node again with the jerk of the interval ending there
        node_function = self._node_function()
        limits = {"lower": np.asarray(self.robot.lower), "upper": np.asarray(self.robot.upper)}

        def signals(states, jerks, points):
            return node_function.map(points, "serial")(
                states, jerks, ca.repmat(duration, 1, points),
                *(ca.repmat(fields_[f], 1, points) for f in _MOTOR_SIGNAL_FIELDS),
            )

        q, qd, qdd, qddd, tau, current, current_rate, voltage = signals(
            z, ca.horzcat(w, w[:, -1]), n_points
        )
        samples = _LiftedSamples(
            duration=duration, q=q, qd=qd, qdd=qdd, qddd=qddd, torque=tau, current=current,
            current_rate=current_rate, voltage=voltage, weights=self.weights, motors=motors,
            **limits,
        )
        q, qd, qdd, qddd, tau, current, current_rate, voltage = signals(
            z[:, 1:N], w[:, :N - 1], N - 1
        )
        inner = Samples(
            duration=duration, q=q, qd=qd, qdd=qdd, qddd=qddd, torque=tau, current=current,
            current_rate=current_rate, voltage=voltage, weights=np.zeros(N - 1), motors=motors,
            **limits,
        )

        # eq. (12): J = μ T + (1 − μ) ∫ Σ (U I / (Ū Ī))² dt. The voltage reads the jerk, so each
        # interval takes the trapezoid of its two ends with its own jerk: weight Δ/2 on every
        # node sample and on every inner-node sample (T times a sum of per-node terms: its
        # Hessian is sparse without a running sum)
        def power_squared(s: Samples):
            scale = s.per_joint(motors.voltage_limit * motors.current_limit)
            return ((s.voltage * s.current) / scale) ** 2

        energy = duration * ca.sum1(
            ca.mtimes(power_squared(samples), ca.DM.ones(n_points, 1) * (d / 2))
            + ca.mtimes(power_squared(inner), ca.DM.ones(N - 1, 1) * (d / 2))
        )
        cost = mu * duration + (1 - mu) * energy

        g = [ca.vec(continuity)]
        lbg, ubg = [np.zeros(3 * n * N)], [np.zeros(3 * n * N)]
        self.row_families = [_RowFamily("interval", 0, 3 * n)]
        self.constraint_rows: list[tuple[str, int, int, int]] = []
        offset = 3 * n * N

        def add(c: Constraint, j: int, row, kind: str):
            nonlocal offset
            g.append(row)
            lbg.append(np.full(row.shape[0], c.lower))
            ubg.append(np.full(row.shape[0], c.upper))
            self.row_families.append(_RowFamily(kind, offset, 1))
            self.constraint_rows.append((c.name, j, offset, offset + row.shape[0]))
            offset += row.shape[0]

        for c in self.constraints:
            ratio = c.ratio(samples)
            for j in np.flatnonzero(c.applies_to(samples)):
                add(c, int(j), ratio[int(j), :].T, "move" if c.over_the_move else "node")
        # the one-sided values the node samples miss: only rows that read the jerk (voltage,
        # current rate); the others would repeat the node rows
        for c in self.constraints:
            if c.over_the_move:
                continue
            ratio = c.ratio(inner)
            for j in np.flatnonzero(c.applies_to(inner)):
                row = ratio[int(j), :].T
                if ca.depends_on(row, w):
                    add(c, int(j), row, "inner")

        # the means over the move (the RMS current of eq. 14f) as running sums (_LiftedSamples)
        for running, terms in samples.lifted:
            previous = ca.horzcat(ca.MX.zeros(running.shape[0], 1), running[:, :-1])
            row = ca.vec(running - previous - terms)
            g.append(row)
            lbg.append(np.zeros(row.numel()))
            ubg.append(np.zeros(row.numel()))
            self.row_families.append(_RowFamily("sum", offset, running.shape[0]))
            offset += row.numel()

        base = ca.vertcat(duration, ca.vec(z), ca.vec(w))
        x = ca.vertcat(base, *(ca.vec(running) for running, _ in samples.lifted))
        p = ca.vertcat(mu, motor_p)
        self.n_lifted = x.numel() - base.numel()
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        self._terms = ca.Function(
            "reference_quadrature_terms", [base, p], [terms for _, terms in samples.lifted]
        )
        self._nlp = {"x": x, "p": p, "f": cost, "g": ca.vertcat(*g)}
        self._energy = ca.Function("reference_energy", [x, p], [energy])

    def solver(self, warm: bool) -> ca.Function:
        """IPOPT for this NLP, with or without the warm-start options (built on first use)."""
        if warm not in self._solvers:
            options = dict(IPOPT_OPTIONS, **(WARM_START_OPTIONS if warm else {}))
            self._solvers[warm] = ca.nlpsol(
                f"emtraj_reference_{self.intervals}{'_warm' if warm else ''}", "ipopt", self._nlp,
                {
                    "expand": self.robot.dof <= EXPAND_MAX_DOF,
                    "print_time": False,
                    # a trial step may leave the domain (a negative running sum of I² under the
                    # square root of eq. 14f); IPOPT then shortens the step, so say nothing
                    "show_eval_warnings": False,
                    "ipopt": options,
                },
            )
        return self._solvers[warm]

    # -- vectors ---------------------------------------------------------------------------------

    def pack(
        self, duration: float, z: np.ndarray, w: np.ndarray, mu: float, motors: MotorParameters
    ) -> np.ndarray:
        """The decision vector from T, Z (3n, N + 1) and W (n, N), normalised; the running sums
        take their values there."""
        base = np.concatenate([[duration], z.ravel(order="F"), w.ravel(order="F")])
        terms = self._terms.call([base, self.parameters(mu, motors)])
        sums = [np.cumsum(np.asarray(t), axis=1).ravel(order="F") for t in terms]
        return np.concatenate([base, *sums])

    def unpack(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """T, Z (3n, N + 1) and W (n, N) from a decision vector."""
        n, N = self.robot.dof, self.intervals
        split = 1 + 3 * n * (N + 1)
        z = x[1:split].reshape((3 * n, N + 1), order="F")
        w = x[split:self.n_base].reshape((n, N), order="F")
        return float(x[0]), z, w

    def parameters(self, mu: float, motors: MotorParameters) -> np.ndarray:
        return np.concatenate(
            [[float(mu)]] + [np.asarray(getattr(motors, f), float) for f in PARAMETER_FIELDS]
        )

    def bounds(self, start, goal) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: T within :data:`DURATION_BOUNDS`; eq. (13) fixes the first and last node."""
        n = self.robot.dof
        lbx = np.full(self.n_variables, -np.inf)
        ubx = np.full(self.n_variables, np.inf)
        lbx[0], ubx[0] = DURATION_BOUNDS
        for first, q_end in ((1, start), (self.last_node, goal)):
            ends = np.concatenate([np.asarray(q_end, float), np.zeros(2 * n)])
            lbx[first:first + 3 * n] = ends
            ubx[first:first + 3 * n] = ends
        return lbx, ubx

    def transfer_multipliers(
        self, other: ReferenceProblem, lam_x: np.ndarray, lam_g: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Multipliers of ``other``'s solution, carried to this mesh.

        The continuity multipliers approximate the costate and the running sums' a constant:
        both are interpolated as they are. A path constraint's multiplier at a node is a
        density times the node's quadrature weight, so the density is interpolated. The bound
        multipliers of the fixed end states (eq. 13) and of T are kept; the rest start at 0.
        """
        new_lam_g = np.zeros(len(self._lbg))
        old_mid = (other.nodes[:-1] + other.nodes[1:]) / 2
        new_mid = (self.nodes[:-1] + self.nodes[1:]) / 2
        for mine, theirs in zip(self.row_families, other.row_families, strict=True):
            if mine.kind == "interval":
                old = lam_g[theirs.offset:theirs.offset + theirs.rows * other.intervals]
                old = old.reshape((theirs.rows, other.intervals), order="F")
                new = np.array([np.interp(new_mid, old_mid, row) for row in old])
                new_lam_g[mine.offset:mine.offset + new.size] = new.ravel(order="F")
            elif mine.kind == "node":
                density = lam_g[theirs.offset:theirs.offset + other.intervals + 1] / other.weights
                new = np.interp(self.nodes, other.nodes, density) * self.weights
                new_lam_g[mine.offset:mine.offset + new.size] = new
            elif mine.kind == "inner":  # inner nodes, each of weight Δ
                old = lam_g[theirs.offset:theirs.offset + other.intervals - 1] * other.intervals
                new = np.interp(self.nodes[1:-1], other.nodes[1:-1], old) / self.intervals
                new_lam_g[mine.offset:mine.offset + new.size] = new
            elif mine.kind == "move":
                new_lam_g[mine.offset] = lam_g[theirs.offset]
            else:  # running sums
                old = lam_g[theirs.offset:theirs.offset + theirs.rows * (other.intervals + 1)]
                old = old.reshape((theirs.rows, other.intervals + 1), order="F")
                new = np.array([np.interp(self.nodes, other.nodes, row) for row in old])
                new_lam_g[mine.offset:mine.offset + new.size] = new.ravel(order="F")
        new_lam_x = np.zeros(self.n_variables)
        states = 3 * self.robot.dof
        new_lam_x[0] = lam_x[0]
        new_lam_x[1:1 + states] = lam_x[1:1 + states]
        new_lam_x[self.last_node:self.last_node + states] = (
            lam_x[other.last_node:other.last_node + states]
        )
        return new_lam_x, new_lam_g

    # -- solving ---------------------------------------------------------------------------------

    def solve(
        self, start, goal, mu: float, motors: MotorParameters, x0: np.ndarray,
        lam_x0: np.ndarray | None = None, lam_g0: np.ndarray | None = None,
        regularisation: float = MIN_TIME_REGULARISATION,
    ) -> _Run:
        """One IPOPT run of eq. (12) with weight min(μ, 1 − ``regularisation``); warm-started
        when the multipliers are given. The reported cost is eq. (12) with μ itself."""
        warm = lam_x0 is not None and lam_g0 is not None
        built = time.perf_counter()
        solver = self.solver(warm)
        build_time = time.perf_counter() - built
        lbx, ubx = self.bounds(start, goal)
        args = {
            "x0": np.clip(x0, lbx, ubx), "lbx": lbx,
            "p": self.parameters(min(mu, 1.0 - regularisation), motors),
            "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg,
        }
        if warm:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
        started = time.perf_counter()
        out = solver(**args)
        seconds = time.perf_counter() - started
        stats = solver.stats()
        x = np.asarray(out["x"]).ravel()
        status = str(stats.get("return_status", ""))
        energy = float(self._energy(x, args["p"]))
        return _Run(
            x=x, lam_x=np.asarray(out["lam_x"]).ravel(), lam_g=np.asarray(out["lam_g"]).ravel(),
            success=status in CONVERGED,
            mesh=MeshResult(
                intervals=self.intervals, duration=float(x[0]),
                cost=float(mu * x[0] + (1.0 - mu) * energy), energy=energy, status=status,
                iterations=int(stats.get("iter_count", -1)), build_time=build_time,
                solve_time=seconds, warm_start=warm,
            ),
        )


@dataclass(frozen=True, eq=False)
class _Run:
    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    success: bool
    mesh: MeshResult


_PROBLEMS: weakref.WeakKeyDictionary[Robot, dict[tuple, ReferenceProblem]] = (
    weakref.WeakKeyDictionary()
)


def reference_problem(
    robot: Robot, intervals: int, constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS
) -> ReferenceProblem:
    """The NLP for a robot and mesh, built on first use and kept while the robot lives."""
    cache = _PROBLEMS.setdefault(robot, {})
    key = (int(intervals), tuple(constraints))
    if key not in cache:
        cache[key] = ReferenceProblem(robot, intervals, constraints)
    return cache[key]


# -- starting guesses ----------------------------------------------------------------------------


def _guess_from_samples(nodes, duration, q, qd, qdd) -> tuple[float, np.ndarray, np.ndarray]:
    """Normalised node states from physical samples at the nodes; each interval's jerk takes the
    acceleration from one node to the next (so q̈ is continuous, and q, q̇ nearly)."""
    p, dp, ddp = q, qd * duration, qdd * duration**2
    w = np.diff(ddp, axis=0) / np.diff(nodes)[:, None]
    return duration, np.hstack([p, dp, ddp]).T, w.T


def _initial_guess(problem: ReferenceProblem, planner: Planner, task, motors, initial):
    """T, Z, W on the first mesh: from ``initial`` (a spline Solution or a ReferenceSolution),
    else the minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ with the planner's kinematic estimate of T."""
    nodes = problem.nodes
    if initial is None:
        duration = planner.estimate_duration(task, motors)
        s = nodes[:, None]
        delta = (task.goal - task.start)[None, :]
        q = task.start[None, :] + (10 * s**3 - 15 * s**4 + 6 * s**5) * delta
        qd = (30 * s**2 - 60 * s**3 + 30 * s**4) * delta / duration
        qdd = (60 * s - 180 * s**2 + 120 * s**3) * delta / duration**2
        return _guess_from_samples(nodes, duration, q, qd, qdd)
    if isinstance(initial, ReferenceSolution):
        return _resample(initial, nodes)
    if not (hasattr(initial, "duration") and hasattr(initial, "evaluate")):
        raise TaskError(
            "initial must be an emtraj.Solution (or a ReferenceSolution), got "
            f"{type(initial).__name__}"
        )
    duration = float(initial.duration)
    samples = initial.evaluate(nodes * duration)
    return _guess_from_samples(nodes, duration, samples.q, samples.qd, samples.qdd)


def _resample(ref: ReferenceSolution, nodes: np.ndarray):
    """A reference on other nodes: exact when every old node is a new node (N doubled)."""
    old_nodes = ref.t / ref.duration
    states = _evaluate_piecewise(old_nodes, *_normalised(ref), nodes)
    midpoints = (nodes[:-1] + nodes[1:]) / 2
    jerk = _evaluate_piecewise(old_nodes, *_normalised(ref), midpoints)[3]
    return ref.duration, np.hstack(states[:3]).T, jerk.T


def _result(problem: ReferenceProblem, run: _Run, motors: MotorParameters) -> ReferenceSolution:
    n = problem.robot.dof
    duration, z, w = problem.unpack(run.x)
    t = problem.nodes * duration
    q = z[:n].T
    qd = z[n:2 * n].T / duration
    qdd = z[2 * n:].T / duration**2
    qddd = np.vstack([w.T, w.T[-1:]]) / duration**3
    signals = evaluate_signals(problem.robot, motors, t, q, qd, qdd, qddd)
    return ReferenceSolution(
        duration=duration, cost=run.mesh.cost, intervals=problem.intervals, history=(),
        solve_time=0.0, converged=False, t=t, q=q, qd=qd, qdd=qdd, qddd=qddd,
        current=signals.current, voltage=signals.voltage,
    )


# -- the refinement loop -------------------------------------------------------------------------


def reference_solution(
    robot: Robot,
    start,
    goal,
    mu: float = 1.0,
    *,
    initial=None,
    first_intervals: int = 20,
    max_intervals: int = 320,
    rel_tol: float = 1e-3,
    motors: MotorParameters | None = None,
    constraints: Sequence[Constraint] = DEFAULT_CONSTRAINTS,
    regularisation: float = MIN_TIME_REGULARISATION,
) -> ReferenceSolution:
    """The fine-mesh optimum of the planner's problem (eqs. 12–14) from ``start`` to ``goal``.

    Meshes of ``first_intervals``, twice, four times … as many intervals (at most
    ``max_intervals``) are solved in turn, each warm-started from the previous, until T changes
    by less than ``rel_tol`` (relative) between two meshes. ``initial`` is a spline
    :class:`~emtraj.Solution` (or a :class:`ReferenceSolution`) to start the first mesh from;
    without it, a minimum-jerk profile with the planner's estimate of T. ``motors`` replaces the
    robot's motor data (not its gear ratios) as in :func:`emtraj.plan`; ``constraints`` defaults
    to eq. (14); ``regularisation`` is the ε of :data:`MIN_TIME_REGULARISATION` (0: T alone).

    Raises :class:`~emtraj.errors.TaskError` for a bad task and
    :class:`~emtraj.errors.InfeasibleTrajectoryError` when IPOPT fails on the first mesh. If a
    finer mesh fails, the last mesh that succeeded is returned with ``converged=False`` (and a
    RuntimeWarning).
    """
    started = time.perf_counter()
    first_intervals, max_intervals = int(first_intervals), int(max_intervals)
    if first_intervals < 2:
        raise TaskError(f"first_intervals must be >= 2, got {first_intervals}")
    if max_intervals < first_intervals:
        raise TaskError(
            f"max_intervals ({max_intervals}) must be >= first_intervals ({first_intervals})"
        )
    if not rel_tol > 0:
        raise TaskError(f"rel_tol must be > 0, got {rel_tol}")
    if not 0.0 <= regularisation < 1.0:
        raise TaskError(f"regularisation must be in [0, 1), got {regularisation}")
    motors = motors or robot.motor_parameters
    if not np.allclose(np.asarray(motors.gear_ratio, float), robot.motor_parameters.gear_ratio):
        raise TaskError(
            "motors= has other gear ratios than the robot's motor table; the gear ratio is part "
            "of the mechanical model (eq. 5): load the robot with that motor table instead"
        )
    planner = Planner(robot, constraints=constraints, duration_bounds=DURATION_BOUNDS)
    task = planner.check_task(start, goal, mu, motors)

    meshes: list[MeshResult] = []
    best: ReferenceSolution | None = None
    previous: tuple[ReferenceProblem, _Run] | None = None
    converged = False
    intervals = first_intervals
    while intervals <= max_intervals:
        built = time.perf_counter()
        problem = reference_problem(robot, intervals, constraints)
        build_time = time.perf_counter() - built
        if previous is None:
            duration, z, w = _initial_guess(problem, planner, task, motors, initial)
            lam_x0 = lam_g0 = None
        else:
            duration, z, w = _resample(best, problem.nodes)
            lam_x0, lam_g0 = problem.transfer_multipliers(
                previous[0], previous[1].lam_x, previous[1].lam_g
            )
        x0 = problem.pack(duration, z, w, task.mu, motors)
        run = problem.solve(
            task.start, task.goal, task.mu, motors, x0, lam_x0, lam_g0, regularisation
        )
        mesh = dataclasses.replace(run.mesh, build_time=run.mesh.build_time + build_time)
        meshes.append(mesh)
        if not run.success:
            if best is None:
                raise InfeasibleTrajectoryError(
                    f"the reference NLP (jerk on {intervals} intervals, eq. 14 at the nodes) did "
                    f"not converge: IPOPT status {mesh.status} after {mesh.iterations} "
                    "iterations. Check that the task is feasible: plan it with emtraj.plan "
                    "first and pass the plan as initial="
                )
            warnings.warn(
                f"the reference NLP on {intervals} intervals did not converge (IPOPT status "
                f"{mesh.status}); returning the {best.intervals}-interval result",
                RuntimeWarning, stacklevel=2,
            )
            break
        coarser = best
        best = _result(problem, run, motors)
        previous = (problem, run)
        if coarser is not None:
            if abs(best.duration - coarser.duration) < rel_tol * coarser.duration:
                converged = True
                break
        intervals *= 2
    assert best is not None
    history = tuple((m.intervals, m.duration, m.cost) for m in meshes if m.status in CONVERGED)
    return dataclasses.replace(
        best, history=history, solve_time=time.perf_counter() - started, converged=converged,
        meshes=tuple(meshes),
    )
