"""The two Pinocchio models of a simulation: the robot as it is (the plant, with an optional
payload) and the robot as the controller believes it to be (inertial parameters scaled).

Both are copies of the loaded robot's model; the robot itself is never modified. The armature
J_m·N² (eq. 5) stays in both: it is the motors' rotor inertia, from the motor table, not one of
the URDF's inertial parameters.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..support.parsing import check_number
from .errors import SimulationInputError


def scaled_inertia_model(model: pin.Model, scale: float) -> pin.Model:
    """A copy of ``model`` with every body's mass and rotational inertia multiplied by ``scale``
    (the centres of mass unchanged): M(q), C(q, q̇) and G(q) all scale by ``scale``, the
    armature J_m·N² does not.
    """
    scale = check_number(scale, "inertia scale", SimulationInputError, low=0.0, low_open=True,
                         expected="a factor of the URDF's inertial parameters")
    scaled = model.copy()
    for i in range(len(scaled.inertias)):
        inertia = scaled.inertias[i]
        scaled.inertias[i] = pin.Inertia(
            inertia.mass * scale, inertia.lever.copy(), inertia.inertia * scale
        )
    return scaled


def default_payload_frame(model: pin.Model) -> str:
    """The tool frame: the last frame of the model (the URDF's last link, e.g. ``tool0``)."""
    return str(model.frames[len(model.frames) - 1].name)


def with_payload(model: pin.Model, mass: float, frame: str | None = None) -> pin.Model:
    """A copy of ``model`` carrying a point mass ``mass`` [kg] at the origin of ``frame``
    (default: :func:`default_payload_frame`), rigidly attached to that frame's joint.
    """
    mass = check_number(mass, "payload", SimulationInputError, low=0.0, unit="kg",
                        expected="a mass")
    frame = frame or default_payload_frame(model)
    if not model.existFrame(frame):
        names = ", ".join(str(f.name) for f in model.frames)
        raise SimulationInputError(
            f"payload frame '{frame}': the robot has no such frame; its frames are {names}"
        )
    loaded = model.copy()
    f = loaded.frames[loaded.getFrameId(frame)]
    placement = f.placement
    point = pin.Inertia(mass, np.asarray(placement.translation, dtype=float).copy(),
                        np.zeros((3, 3)))
    loaded.inertias[f.parentJoint] = loaded.inertias[f.parentJoint] + point
    return loaded


class ConfigurationMap:
    """Joint angles θ (nv,) -> Pinocchio configuration (nq,), as
    :func:`emtraj.model.dynamics.configuration_from_angles` but precomputed for a fast inner loop:
    a continuous joint's configuration is (cos θ, sin θ).
    """

    def __init__(self, model: pin.Model):
        """Precompute the index maps of ``model``'s joints."""
        plain_q, plain_v, cos_q, unbounded_v = [], [], [], []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            if joint.nq == 2:
                cos_q.append(joint.idx_q)
                unbounded_v.append(joint.idx_v)
            else:
                plain_q.append(joint.idx_q)
                plain_v.append(joint.idx_v)
        self.nq = model.nq
        self.identity = model.nq == model.nv and plain_q == plain_v == list(range(model.nv))
        self._plain_q, self._plain_v = np.array(plain_q, int), np.array(plain_v, int)
        self._cos_q, self._unbounded_v = np.array(cos_q, int), np.array(unbounded_v, int)

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        """The configuration (nq,) at joint angles ``theta`` (nv,) [rad or m]."""
        if self.identity:
            return theta
        config = np.empty(self.nq)
        config[self._plain_q] = theta[self._plain_v]
        angles = theta[self._unbounded_v]
        config[self._cos_q] = np.cos(angles)
        config[self._cos_q + 1] = np.sin(angles)
        return config
