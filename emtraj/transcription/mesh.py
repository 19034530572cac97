"""The fine-mesh transcription: the jerk, constant on N equal intervals (the reference).

The control is the jerk, constant on each of N equal intervals of the free transfer time T
(h = T/N); the states q, q̇, q̈ of every joint are integrated exactly between the nodes, so q is a
C² piecewise cubic. The NLP is written in normalised time τ = t/T ∈ [0, 1], like the spline NLP:
its variables are T, the node states z_k = (p, p', p'') = (q, T q̇, T² q̈) and the interval jerks
w_k = T³ q⃛. In these variables the exact triple-integrator step over Δτ = 1/N is a *linear*
equality (multiple-shooting continuity) and only the electro-mechanics depend on T. One SX
function of one node (kinematics → the links' Γ_l and dΓ_l/dt) is mapped over the N + 1 nodes;
the friction envelope and the motors are added on the mesh (:mod:`emtraj.model.friction`),
exactly as in the spline NLP. From :data:`~emtraj.ocp.options.STRUCTURED_MIN_DOF` joints on,
IPOPT gets the structured Hessian and Jacobian (:mod:`emtraj.transcription.structured`, over the
2N points of nodes and inner nodes): the same derivatives to rounding, several times cheaper per
iteration than CasADi's own (``docs/reference.md``).

The constraints of eq. (14) are the problem's constraint objects, imposed at every node with the
jerk of the interval starting there (the last node: the last interval's). The voltage (through
L·dI/dt) and the current rate read the jerk, which jumps at every node; checked with one side
only, the optimiser would pick each interval's jerk to pass its starting node and let the voltage
at its other end run to twice its bound (measured on the SCARA). So the rows that read the jerk
are imposed again at every inner node with the jerk of the interval ending there. The RMS current
(14f) uses the trapezoidal rule on the nodes, the electrical term of eq. (12) the trapezoid of
each interval with its own jerk. A mean over the move is carried by a running sum (one equality
per node, :class:`LiftedSamples`), so the Jacobian and Hessian stay sparse and the NLP builds in
O(N).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..constraints import Constraint, Samples
from ..errors import TaskError
from ..model.motors import MotorParameters
from ..model.signals import Signals, assemble_signals
from ..ocp import (
    OnProblem,
    OptimalControlProblem,
    RowBlock,
    RowBuilder,
    Task,
    electrical_energy,
    objective,
)
from ..ocp.options import derivative_mode, options_key, reference_nlpsol_options
from ..support import interrupt
from ..support.threads import limit_solver_threads
from .deadline import VALUE_SETTLED, Settled
from .structured import structured_derivatives


@dataclass(frozen=True)
class LiftedSamples(Samples):
    """Samples whose symbolic means over the move are running sums held by NLP variables.

    A constraint over the whole move, such as the RMS current sqrt(mean(I²)) / Ī_c of eq.
    (14f), reads a sum over every node. Written directly, its constraint row depends on every
    node (a dense Jacobian row: with T's dense column, CasADi's colouring then needs ~N
    directional derivatives, an O(N²) build) and its Hessian couples all nodes (dense). Here
    :meth:`mean` introduces variables S (joints, N + 1) with S_0 = ω_0 f_0 and
    S_k = S_(k−1) + ω_k f_k (ω: the quadrature weights) — each equality reads one node — and
    returns S_N, so the constraint objects are used as they are and the NLP stays sparse.
    """

    lifted: list[tuple[ca.MX, ca.MX]] = field(default_factory=list)
    """(running sums, terms), both (joints, N + 1), of every mean taken."""
    reuse: tuple[ca.MX, ...] = ()
    """Running-sum variables to take, in order, instead of new ones (to rebuild the same NLP
    over other signals, :func:`~emtraj.transcription.structured.structured_derivatives`)."""

    def mean(self, signal: Any) -> Any:
        """A running sum's last value, (1, n_joints), for a symbolic signal."""
        if not self.symbolic:
            return super().mean(signal)
        weights = ca.DM(np.asarray(self.weights, dtype=float))
        terms = (signal * ca.repmat(weights, 1, signal.shape[1])).T
        index = len(self.lifted)
        sums = (self.reuse[index] if index < len(self.reuse)
                else ca.MX.sym(f"running_sum_{index}", terms.shape[0], terms.shape[1]))
        self.lifted.append((sums, terms))
        return sums[:, -1].T


def evaluate_piecewise(
    nodes: np.ndarray, p: np.ndarray, dp: np.ndarray, ddp: np.ndarray, w: np.ndarray,
    tau: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact triple integration in normalised time from node states (N + 1, n) on ``nodes`` and
    interval jerks (N, n): p, p', p'', p''' at ``tau`` (rows).
    """
    n_intervals = len(nodes) - 1
    k = np.clip(np.searchsorted(nodes, tau, side="right") - 1, 0, n_intervals - 1)
    s = (tau - nodes[k])[:, None]
    jerk = w[k]
    x = p[k] + dp[k] * s + ddp[k] * s**2 / 2 + jerk * s**3 / 6
    v = dp[k] + ddp[k] * s + jerk * s**2 / 2
    a = ddp[k] + jerk * s
    return x, v, a, jerk


@dataclass(frozen=True)
class MeshRun:
    """What one IPOPT run on a mesh returned."""

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: str
    iterations: int
    energy: float
    """The electrical term E [s] of eq. (12) at the solution."""
    solve_time: float
    """Seconds in IPOPT."""
    build_time: float
    """Seconds spent building the solver now (0 when cached)."""
    warm_start: bool
    g: np.ndarray | None = None
    """The constraint rows' values at the solution."""


class MeshTranscription(OnProblem):
    """The jerk-controlled NLP on N equal intervals, built once and solved for any task.

    Decision vector: [T, vec(Z), vec(W), running sums] with Z (3n, N + 1) the normalised node
    states and W (n, N) the normalised interval jerks. Parameters: μ and the motor fields of
    :data:`emtraj.ocp.PARAMETER_FIELDS`. The boundary conditions (eq. 13) are bounds on Z.
    """

    def __init__(self, ocp: OptimalControlProblem, intervals: int):
        """Build the NLP of ``ocp`` on ``intervals`` (N >= 2) equal intervals."""
        if int(intervals) < 2:
            raise TaskError(f"the mesh needs at least 2 intervals, got {intervals}")
        started = time.perf_counter()
        self.ocp = ocp
        self.intervals = int(intervals)
        self.nodes = np.linspace(0.0, 1.0, self.intervals + 1)
        self.weights = np.full(self.intervals + 1, 1.0 / self.intervals)
        self.weights[[0, -1]] /= 2.0
        self.layout = ocp.layout(ends_as_parameters=False)
        self._build()
        self._settled = Settled(self.n_variables, int(self._nlp["g"].shape[0]))
        self._solvers: dict[tuple[bool, str, str], ca.Function] = {}
        self._sparsity: ca.Sparsity | None = None
        self.build_time = time.perf_counter() - started

    # -- sizes -----------------------------------------------------------------------------------

    @property
    def n_base(self) -> int:
        """Variables before the running sums: T, the node states and the interval jerks."""
        return 1 + 3 * self.robot.dof * (self.intervals + 1) + self.robot.dof * self.intervals

    @property
    def n_variables(self) -> int:
        """The number of decision variables."""
        return self.n_base + self.n_lifted

    @property
    def last_node(self) -> int:
        """Index in x of the last node's states."""
        return 1 + 3 * self.robot.dof * self.intervals

    def movable_rows(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """Per row of g, whether it depends (structurally) on a variable left free by
        :meth:`bounds` (the end nodes are fixed by eq. 13).
        """
        if self._sparsity is None:
            self._sparsity = ca.jacobian_sparsity(self._nlp["g"], self._nlp["x"])
        rows, columns = self._sparsity.get_triplet()
        lbx, ubx = self.bounds(start, goal)
        free = lbx < ubx
        moved = np.zeros(self._sparsity.size1(), dtype=bool)
        moved[np.asarray(rows)[free[np.asarray(columns)]]] = True
        return moved

    @property
    def nlp(self) -> dict[str, ca.MX]:
        """The NLP as CasADi's ``nlpsol`` takes it: ``x``, ``p``, ``f`` and ``g``."""
        return dict(self._nlp)

    @property
    def row_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The bounds (lbg, ubg) of the rows of g."""
        return self._lbg, self._ubg

    @property
    def blocks(self) -> tuple[RowBlock, ...]:
        """The row blocks of g: continuity, constraints at nodes and inner nodes, sums."""
        return tuple(self._blocks)

    # -- building --------------------------------------------------------------------------------

    def _node_function(self) -> ca.Function:
        """(z, w, T) at one node -> (q, q̇, q̈, q⃛, Γ_l, dΓ_l/dt): the kinematics and the links'
        torque and its rate (eq. 5 without the rotors and the Coulomb friction); the rotors'
        J_m·N², the friction and the motors (eq. 7) are added on the whole mesh by
        :func:`~emtraj.model.signals.assemble_signals`.
        """
        n = self.robot.dof
        z, w, duration = ca.SX.sym("z", 3 * n), ca.SX.sym("w", n), ca.SX.sym("T")
        q, qd, qdd = z[:n], z[n:2 * n] / duration, z[2 * n:] / duration**2
        qddd = w / duration**3
        tau, tau_rate = self.robot.link_torque_rate_function(q, qd, qdd, qddd)
        return ca.Function(
            "reference_node", [z, w, duration], [q, qd, qdd, qddd, tau, tau_rate],
        )

    def _build(self) -> None:
        n, N = self.robot.dof, self.intervals
        duration = ca.MX.sym("T")
        z = ca.MX.sym("Z", 3 * n, N + 1)
        w = ca.MX.sym("W", n, N)
        p = self.layout.symbols()

        # every node with the jerk of the interval starting there (the last node: the last
        # interval's), and every inner node again with the jerk of the interval ending there:
        # (q; q̇; q̈; q⃛) at the N + 1 nodes, then at the N − 1 inner nodes
        states = ca.horzcat(z, z[:, 1:N])
        jerks = ca.horzcat(w, w[:, -1], w[:, :N - 1])
        kinematics = ca.vertcat(states[:n, :], states[n:2 * n, :] / duration,
                                states[2 * n:, :] / duration**2, jerks / duration**3)
        points = 2 * N
        q, qd, qdd, qddd, tau, tau_rate = self._node_function().map(points, "serial")(
            states, jerks, ca.repmat(duration, 1, points)
        )
        decisions: list[bool] = []

        def record(constraint: Constraint, row: ca.MX) -> bool:
            decisions.append(bool(ca.depends_on(row, w)))
            return decisions[-1]

        cost, energy, rows, lifted = self._outer(duration, z, w, p, kinematics,
                                                 (tau, tau_rate), record)

        base = ca.vertcat(duration, ca.vec(z), ca.vec(w))
        x = ca.vertcat(base, *(ca.vec(running) for running, _ in lifted))
        self.n_lifted = x.numel() - base.numel()
        self._lbg, self._ubg = rows.bounds()
        self._blocks = rows.blocks
        self._terms = ca.Function(
            "reference_quadrature_terms", [base, p.vector], [terms for _, terms in lifted]
        )
        self._nlp = {"x": x, "p": p.vector, "f": cost, "g": rows.g()}
        self._energy = ca.Function("reference_energy", [x, p.vector], [energy])

        def outer(signals: Sequence[ca.MX]) -> tuple[ca.MX, ca.MX]:
            replay = iter(decisions)
            again_cost, _, again_rows, _ = self._outer(
                duration, z, w, p, kinematics, (signals[0], signals[1]),
                lambda c, row: next(replay),
                reuse=tuple(running for running, _ in lifted),
            )
            return again_cost, again_rows.g()

        self._structured = (x, p.vector, kinematics, outer)

    def _outer(
        self, duration: ca.MX, z: ca.MX, w: ca.MX, p: Any, kinematics: ca.MX,
        signals: tuple[ca.MX, ca.MX], keep: Callable[[Constraint, ca.MX], bool],
        reuse: tuple[ca.MX, ...] = (),
    ) -> tuple[ca.MX, ca.MX, RowBuilder, list[tuple[ca.MX, ca.MX]]]:
        """J of eq. (12), its electrical term E, the rows of g and the running sums, from the
        kinematics (4n, 2N) and the Coulomb-free torque and its rate (n, 2N) at the nodes and
        inner nodes; ``keep`` says which inner-node rows to impose, ``reuse`` the running sums'
        variables.
        """
        n, N = self.robot.dof, self.intervals
        d = 1.0 / N
        tau, tau_rate = signals
        q, qd, qdd, qddd = (kinematics[k * n:(k + 1) * n, :] for k in range(4))

        def assembled(columns: slice, taus: np.ndarray) -> Signals:
            return assemble_signals(
                self.robot.friction, self.robot.coulomb_friction, p.motors, taus,
                q[:, columns].T, qd[:, columns].T, qdd[:, columns].T, qddd[:, columns].T,
                tau[:, columns].T, tau_rate[:, columns].T,
            )

        plain = self.ocp.samples(assembled(slice(0, N + 1), self.nodes), duration,
                                 self.weights, p.motors)
        samples = LiftedSamples(**{f.name: getattr(plain, f.name)
                                   for f in dataclasses.fields(Samples)}, reuse=reuse)
        inner = self.ocp.samples(assembled(slice(N + 1, 2 * N), self.nodes[1:-1]), duration,
                                 np.zeros(N - 1), p.motors)

        # the exact triple integrator over Δτ = 1/N, every joint: z_(k+1) = A z_k + B w_k
        step = np.array([[1.0, d, d**2 / 2], [0.0, 1.0, d], [0.0, 0.0, 1.0]])
        drive = np.array([[d**3 / 6], [d**2 / 2], [d]])
        a_matrix = ca.DM(np.kron(step, np.eye(n)))
        b_matrix = ca.DM(np.kron(drive, np.eye(n)))
        continuity = z[:, 1:] - (ca.mtimes(a_matrix, z[:, :-1]) + ca.mtimes(b_matrix, w))

        # eq. (12): the voltage reads the jerk, so each interval takes the trapezoid of its two
        # ends with its own jerk: weight Δ/2 on every node sample and on every inner-node sample
        # (T times a sum of per-node terms: its Hessian is sparse without a running sum)
        energy = (
            electrical_energy(dataclasses.replace(plain, weights=np.full(N + 1, d / 2)))
            + electrical_energy(dataclasses.replace(inner, weights=np.full(N - 1, d / 2)))
        )
        cost = objective(p.mu, duration, energy)

        rows = RowBuilder()
        rows.add(ca.vec(continuity), 0.0, 0.0, "interval", width=3 * n)
        rows.add_constraints(self.constraints, samples, "node", move_kind="move")
        # the one-sided values the node samples miss: only rows that read the jerk (voltage,
        # current rate); the others would repeat the node rows
        instant = [c for c in self.constraints if not c.over_the_move]
        rows.add_constraints(instant, inner, "inner", keep=keep)
        # the means over the move (the RMS current of eq. 14f) as running sums (LiftedSamples)
        for running, terms in samples.lifted:
            previous = ca.horzcat(ca.MX.zeros(running.shape[0], 1), running[:, :-1])
            rows.add(ca.vec(running - previous - terms), 0.0, 0.0, "sum", width=running.shape[0])
        return cost, energy, rows, samples.lifted

    def derivative_functions(self) -> dict[str, ca.Function]:
        """The structured ``hess_lag`` and ``jac_g`` of this NLP
        (:mod:`emtraj.transcription.structured`).
        """
        return structured_derivatives(self.robot, *self._structured)

    def solver(self, warm: bool, options: Mapping[str, Any] | None = None,
               derivatives: str = "auto") -> ca.Function:
        """IPOPT for this NLP, with or without the warm-start options (built on first use);
        ``options`` are merged over :func:`~emtraj.ocp.options.reference_nlpsol_options`.
        ``derivatives`` is ``"structured"`` (:mod:`~emtraj.transcription.structured`),
        ``"casadi"`` or ``"auto"`` (:func:`~emtraj.ocp.options.derivative_mode`: structured
        from :data:`~emtraj.ocp.options.STRUCTURED_MIN_DOF` joints on).
        """
        mode = derivative_mode(derivatives, "ipopt", self.robot.dof)
        key = (warm, options_key(options), mode)
        if key not in self._solvers:
            nlp_options = reference_nlpsol_options(self.robot.dof, warm, options)
            if mode == "structured":
                nlp_options.update(self.derivative_functions())
            nlp_options["iteration_callback"] = self._settled
            limit_solver_threads()
            self._solvers[key] = ca.nlpsol(
                f"emtraj_reference_{self.intervals}{'_warm' if warm else ''}", "ipopt", self._nlp,
                nlp_options,
            )
        return self._solvers[key]

    # -- vectors ---------------------------------------------------------------------------------

    def pack(
        self, duration: float, z: np.ndarray, w: np.ndarray, mu: float, motors: MotorParameters
    ) -> np.ndarray:
        """The decision vector from T, Z (3n, N + 1) and W (n, N), normalised; the running sums
        take their values there.
        """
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
        """The parameter vector: μ and the motor fields."""
        zeros = np.zeros(self.robot.dof)
        return self.layout.pack(Task(zeros, zeros, mu), motors)

    def bounds(self, start: np.ndarray, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: T within the problem's bounds; eq. (13) fixes the first and last node."""
        n = self.robot.dof
        lbx = np.full(self.n_variables, -np.inf)
        ubx = np.full(self.n_variables, np.inf)
        lbx[0], ubx[0] = self.ocp.duration_bounds
        for first, q_end in ((1, start), (self.last_node, goal)):
            ends = np.concatenate([np.asarray(q_end, float), np.zeros(2 * n)])
            lbx[first:first + 3 * n] = ends
            ubx[first:first + 3 * n] = ends
        return lbx, ubx

    # -- solving ---------------------------------------------------------------------------------

    def solve(
        self, task: Task, weight: float, motors: MotorParameters, x0: np.ndarray,
        lam_x0: np.ndarray | None = None, lam_g0: np.ndarray | None = None,
        solver_options: Mapping[str, Any] | None = None, settle: bool = False,
        deadline: float | None = None,
    ) -> MeshRun:
        """One IPOPT run minimising weight·T + (1 − weight)·E; warm-started when the
        multipliers are given. With ``settle``, the run ends (status :data:`VALUE_SETTLED`) once
        the value sought, T for μ = 1 and J for μ < 1, has settled at a feasible iterate
        (:class:`~emtraj.transcription.deadline.Settled`). IPOPT stops at ``deadline``
        (:func:`time.perf_counter`, s; status ``User_Requested_Stop``).
        """
        warm = lam_x0 is not None and lam_g0 is not None
        built = time.perf_counter()
        solver = self.solver(warm, solver_options)
        build_time = time.perf_counter() - built
        lbx, ubx = self.bounds(task.start, task.goal)
        p = self.parameters(weight, motors)
        args: dict[str, Any] = {
            "x0": np.clip(x0, lbx, ubx), "lbx": lbx, "p": p,
            "ubx": ubx, "lbg": self._lbg, "ubg": self._ubg,
        }
        if warm:
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
        self._settled.arm(("x0" if task.mu >= 1.0 else "f") if settle else None,
                          args["lbx"], ubx, self._lbg, self._ubg)
        self._settled.at = math.inf if deadline is None else deadline
        started = time.perf_counter()
        try:
            out = solver(**args)
        finally:
            self._settled.at = math.inf
            interrupt.check()  # CasADi ends the solve on SIGINT/SIGTERM but swallows it
        seconds = time.perf_counter() - started
        stats = solver.stats()
        x = np.asarray(out["x"]).ravel()
        return MeshRun(
            x=x, lam_x=np.asarray(out["lam_x"]).ravel(), lam_g=np.asarray(out["lam_g"]).ravel(),
            status=(VALUE_SETTLED if self._settled.stopped
                    else str(stats.get("return_status", ""))),
            iterations=int(stats.get("iter_count", -1)), energy=float(self._energy(x, p)),
            solve_time=seconds, build_time=build_time, warm_start=warm,
            g=np.asarray(out["g"]).ravel(),
        )
