"""A robot's links as the URDF's tree for ROS 2's tf: what ``robot_state_publisher`` would publish.

``/tf`` carries, for each link below a moving joint, its pose in its parent link (the joint's
parent); ``/tf_static`` carries, once, the links below fixed joints (and below the joints the
catalogue locks, such as the Panda's fingers, which are fixed in the model). Every parent is a
URDF link, the root link's parent is none (ROS tools attach it where they like), and the tree
is the model's own: Pinocchio's frames of the model built from the URDF (a BODY frame's parent
is the frame of the joint that carries it, whose parent is the parent link's BODY frame).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["UrdfTree"]


class UrdfTree:
    """The parent-child link pairs of a Pinocchio model, split into moving and static.

    Parameters
    ----------
    model : pinocchio.Model
        Built from the robot's URDF (fixed joints are FIXED_JOINT frames).
    """

    def __init__(self, model):
        self.model = model
        self.data = model.createData()
        frames = model.frames
        self.moving: list[tuple[int, int]] = []  # (parent link frame, child link frame)
        self.static: list[tuple[int, int]] = []
        for i, f in enumerate(frames):
            if f.type != pin.FrameType.BODY or f.parentFrame == 0:
                continue  # not a link, or the root link (carried by the universe frame): no parent link
            joint = frames[f.parentFrame]
            if frames[joint.parentFrame].type != pin.FrameType.BODY:
                continue
            pair = (joint.parentFrame, i)
            (self.static if joint.type == pin.FrameType.FIXED_JOINT else self.moving).append(pair)
        self.moving_parents = [frames[p].name for p, _ in self.moving]
        self.moving_children = [frames[c].name for _, c in self.moving]
        self.static_parents = [frames[p].name for p, _ in self.static]
        self.static_children = [frames[c].name for _, c in self.static]

    @staticmethod
    def _relative(oMf, pairs) -> tuple[np.ndarray, np.ndarray]:
        P = np.empty((len(pairs), 3))
        Q = np.empty((len(pairs), 4))
        for k, (p, c) in enumerate(pairs):
            M = oMf[p].actInv(oMf[c])
            P[k] = M.translation
            Q[k] = pin.Quaternion(M.rotation).coeffs()  # x, y, z, w
        return P, Q

    def moving_poses(self, oMf) -> tuple[np.ndarray, np.ndarray]:
        """(k, 3) [m] and (k, 4) quaternions (x, y, z, w) of each moving link in its parent, from
        the frame placements ``oMf`` of a forward kinematics pass the caller already made."""
        return self._relative(oMf, self.moving)

    def static_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The same for the static links (their poses do not depend on `q`)."""
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        return self._relative(self.data.oMf, self.static)
