"""Coulomb friction (eq. 2b), stated once: how the constraints, the audit and the plots treat it.

The paper's friction is F_c·sign(q̇) + F_v·q̇ (eqs. 2b, 16). A real joint at rest holds any
friction in [−F_c, F_c] (whatever opposes the applied torque, up to breakaway); moving, it is
F_c in the direction of motion. That set-valued law, f ∈ F_c·Sign(q̇), is the **exact** model.
Every signal that depends on the friction is therefore an *envelope* f_lo ≤ f ≤ f_hi, written
here as F_c·s_lo(q̇) ≤ f ≤ F_c·s_hi(q̇):

* exact, at NumPy numbers (the audit, plots, exports): s_hi = s_lo = sign(q̇) for
  |q̇| > :data:`REST_TOLERANCE`, s_hi = +1 and s_lo = −1 at rest;
* exact, inside an NLP (CasADi expressions): a conservative C² envelope with a rest band δ
  (:attr:`FrictionModel.rest_band`): s_hi(v) = 1 for v ≥ 0, −1 for v ≤ −δ and
  −1 + 2·S((v + δ)/δ) in between, S(x) = 10x³ − 15x⁴ + 6x⁵; s_lo(v) = −s_hi(−v). Then
  [s_lo(v), s_hi(v)] contains Sign(v) for every v and equals sign(v) for |v| ≥ δ, so a grid
  point that keeps its limits under the envelope keeps them under the exact model;
* **smooth** (an option): s_hi = s_lo = tanh(q̇/ε), the former default (ε = 0.05 rad/s). The
  dense audit still checks the exact model.

The nominal friction (the RMS current of eq. 14f, the energy of eq. 12) is the mid-point
F_c·(s_lo + s_hi)/2, which is F_c·sign(q̇) outside the rest band.

A velocity reversal flips the exact friction by 2·F_c in no time. Its current step
ΔI = 2·F_c/(N·η·K) happens in the drive's pre-sliding regime (well under a millisecond on the
SCARA); it is **excluded** from the current rate (eq. 14e) and from the L·dI/dt term of the
voltage (eq. 14d): both are computed from the smooth part of the torque, d(Γ_rigid + F_v·q̇)/dt.
The audit reports every reversal with its step and the time the amplifier needs to follow it
(:class:`emtraj.audit.dense.FrictionFlip`). Under the smooth model dI/dt includes the tanh term,
as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import TaskError
from ..support.parsing import check_number

__all__ = [
    "DEFAULT_FRICTION",
    "DEFAULT_REST_BAND",
    "DEFAULT_SMOOTHING",
    "EXACT",
    "FRICTION_KINDS",
    "REST_TOLERANCE",
    "SMOOTH",
    "FrictionEnvelope",
    "FrictionModel",
    "smoothstep",
]

#: The friction models: ``"exact"`` (set-valued sign) and ``"smooth"`` (tanh(q̇/ε)).
FRICTION_KINDS = ("exact", "smooth")

#: ε [rad/s] of the smooth model tanh(q̇/ε): the former default of emtraj. At |q̇| = 3ε the
#: smoothed friction is within 0.5 % of F_c; it also sets how fast the current reverses with
#: the velocity (dI/dt = F_c·q̈/(ε·N·η·K) at q̇ = 0).
DEFAULT_SMOOTHING = 0.05

#: δ [rad/s]: the NLP counts both friction extremes where |q̇| < δ (exact model); what δ costs
#: in T_f is measured in ``docs/model.md`` (Coulomb friction).
DEFAULT_REST_BAND = 0.01

#: A joint velocity at or below this [rad/s or m/s] is at rest in the exact model at numbers
#: (the audit grid holds t = 0, T_f and every closed-form root of q̇, where |q̇| ~ 1e-15).
REST_TOLERANCE = 1e-9


def smoothstep(x: Any) -> Any:
    """S(x) = 10x³ − 15x⁴ + 6x⁵ on x clipped to [0, 1]: 0 → 0, 1 → 1, C² (CasADi or NumPy)."""
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        x = ca.fmin(ca.fmax(x, 0.0), 1.0)
    else:
        x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


@dataclass(frozen=True)
class FrictionEnvelope:
    """The Coulomb coefficients at some velocities: f = F_c·s, s_lo ≤ s ≤ s_hi [-].

    Under the smooth model all three are the same object (one friction value), and ``rate`` is
    ds/dq̇ [s/rad]; under the exact model ``rate`` is None (flips are excluded from dI/dt).
    """

    low: Any
    high: Any
    nominal: Any
    rate: Any = None

    @property
    def single(self) -> bool:
        """True when the friction has one value (the smooth model)."""
        return self.low is self.high


@dataclass(frozen=True)
class FrictionModel:
    """How Coulomb friction is treated in the constraints (see the module docstring).

    Attributes:
        kind: ``"exact"`` (set-valued sign, the default) or ``"smooth"`` (tanh(q̇/ε)).
        smoothing: ε [rad/s] of the smooth model; ignored by the exact one.
        rest_band: δ [rad/s] of the exact model's NLP envelope; ignored by the smooth one.
        flip: What happens to the current step at a velocity reversal: ``"excluded"`` from
            dI/dt (eq. 14e) and L·dI/dt (eq. 14d), and reported by the audit.
    """

    kind: str = "exact"
    smoothing: float = DEFAULT_SMOOTHING
    rest_band: float = DEFAULT_REST_BAND
    flip: str = "excluded"

    def __post_init__(self) -> None:
        """Check the kind and the widths."""
        if self.kind not in FRICTION_KINDS:
            raise TaskError(
                f"unknown friction model {self.kind!r}; use 'exact' (sign(q̇), any value in "
                "[-F_c, F_c] at rest) or 'smooth' (tanh(q̇/ε))"
            )
        widths = {name: check_number(value, f"friction {name}", TaskError, low=0.0,
                                     low_open=True, unit="rad/s", expected="a width")
                  for name, value in (("smoothing", self.smoothing),
                                      ("rest_band", self.rest_band))}
        if self.flip != "excluded":
            raise TaskError(f"friction flip must be 'excluded', got {self.flip!r}")
        object.__setattr__(self, "smoothing", widths["smoothing"])
        object.__setattr__(self, "rest_band", widths["rest_band"])

    @property
    def exact(self) -> bool:
        """True for the set-valued model."""
        return self.kind == "exact"

    def describe(self) -> str:
        """One line for reports, e.g. ``exact: F_c·sign(q̇), [−F_c, F_c] at rest (NLP band δ =
        0.01 rad/s), flips excluded from dI/dt``.
        """
        if self.exact:
            return (f"exact: F_c·sign(q̇), any value in [-F_c, F_c] at rest (NLP rest band "
                    f"δ = {self.rest_band:g} rad/s); reversal flips excluded from dI/dt")
        return (f"smooth: F_c·tanh(q̇/ε), ε = {self.smoothing:g} rad/s (the audit still "
                "checks the exact model)")

    def envelope(self, velocity: Any) -> FrictionEnvelope:
        """The coefficients at joint velocities [rad/s]: CasADi → the NLP's, NumPy → exact."""
        if not self.exact:
            value: Any = (ca.tanh(velocity / self.smoothing)
                          if isinstance(velocity, (ca.SX, ca.MX))
                          else np.tanh(np.asarray(velocity, dtype=float) / self.smoothing))
            rate = (1.0 - value * value) / self.smoothing
            return FrictionEnvelope(value, value, value, rate)
        if isinstance(velocity, (ca.SX, ca.MX)):
            delta = self.rest_band
            high = -1.0 + 2.0 * smoothstep((velocity + delta) / delta)
            low = 1.0 - 2.0 * smoothstep((delta - velocity) / delta)
            return FrictionEnvelope(low, high, (low + high) / 2)
        return exact_envelope(velocity)


def exact_envelope(velocity: Any) -> FrictionEnvelope:
    """The exact model at NumPy velocities [rad/s]: sign(q̇) moving, [−1, 1] at rest."""
    v = np.asarray(velocity, dtype=float)
    moving = np.abs(v) > REST_TOLERANCE
    sign = np.where(moving, np.sign(v), 0.0)
    return FrictionEnvelope(np.where(moving, sign, -1.0), np.where(moving, sign, 1.0), sign)


#: The default friction model (exact).
DEFAULT_FRICTION = FrictionModel()

#: The exact model with the default rest band.
EXACT = DEFAULT_FRICTION

#: The former default: tanh(q̇/0.05).
SMOOTH = FrictionModel("smooth", DEFAULT_SMOOTHING)
