"""Read a URDF once and prepare the XML that both Pinocchio and DART build from.

Both engines must see *the same* kinematic tree, so the reductions the catalogue needs
(finger joints locked, visual/collision geometry dropped for a dynamics-only world) are
applied to the XML text before either parser sees it.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from .errors import RobotError

MASSLESS_LINK_MASS = 1e-9  # [kg] given to links a URDF declares with zero mass


@dataclass(frozen=True)
class UrdfSource:
    """A parsed URDF ready to be built by Pinocchio and DART.

    Attributes
    ----------
    path : str
        The file it was read from (for messages and for resolving relative meshes).
    xml : str
        The reduced URDF text (locked joints turned into fixed joints), without geometry
        unless ``keep_geometry``.
    collision_xml : str
        The same reduced text with the links' ``<collision>`` geometry kept (``<visual>``
        dropped): what a DART world with a scene builds, so that the robot's links collide
        with the scene's objects. The kinematic tree and inertias are those of ``xml``.
    package_dirs : dict[str, str]
        ``package://NAME`` roots DART needs to resolve mesh URIs.
    locked_joints : tuple of str
        The file's movable joints that ``xml`` holds fixed at their zero position (what a
        ROS 2 ``/joint_states`` still lists: ``robot_state_publisher`` reads the file's URDF).
    """

    path: str
    xml: str
    package_dirs: dict[str, str] = field(default_factory=dict)
    collision_xml: str = ""
    locked_joints: tuple[str, ...] = ()


def read_urdf(path: str, *, lock_joints: tuple[str, ...] = (), keep_geometry: bool = False,
              package_dirs: dict[str, str] | None = None) -> UrdfSource:
    """Read ``path`` and return its reduced XML.

    Parameters
    ----------
    path : str
        URDF file.
    lock_joints : tuple of str
        Joints turned into fixed joints at their zero position (e.g. gripper fingers), so
        that ``nq == nv`` equals the arm's joints in both engines.
    keep_geometry : bool
        Keep ``<visual>`` and ``<collision>`` elements; dropped by default because the
        simulation only needs dynamics and mesh loading is slow.
    """
    if not os.path.isfile(path):
        raise RobotError(f"URDF file '{path}' does not exist or is not a file")
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise RobotError(f"{path}:{exc.position[0]}:{exc.position[1]}: malformed URDF XML ({exc.msg if hasattr(exc, 'msg') else exc})") from None
    except OSError as exc:
        raise RobotError(f"URDF file '{path}' cannot be read: {exc.strerror}") from None
    root = tree.getroot()
    if root.tag != "robot":
        raise RobotError(f"{path}: root element is <{root.tag}>, expected <robot>")
    joints = {j.get("name"): j for j in root.findall("joint")}
    if not joints and not root.findall("link"):
        raise RobotError(f"{path}: URDF has no <link> and no <joint> elements")
    for name in lock_joints:
        if name not in joints:
            raise RobotError(f"{path}: joint to lock '{name}' not found; joints: {sorted(joints)}")
        joint = joints[name]
        joint.set("type", "fixed")
        for tag in ("limit", "dynamics", "axis", "mimic"):
            for child in joint.findall(tag):
                joint.remove(child)
    for mass in root.iter("mass"):
        # DART warns about (and may misbehave with) massless bodies such as the Panda's
        # link8 and hand_tcp; both engines read this same text, so they still agree exactly.
        if float(mass.get("value", "0")) <= 0.0:
            mass.set("value", repr(MASSLESS_LINK_MASS))
    for link in root.findall("link"):
        if link.find("inertial") is None:
            # a link without <inertial> is massless in URDF (and to Pinocchio), but DART gives it a
            # default 1 kg: the FR3's 14 accelerometer frames weighed 14 kg in DART
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", {"value": repr(MASSLESS_LINK_MASS)})
            ET.SubElement(inertial, "inertia", {k: repr(MASSLESS_LINK_MASS) if k[1] == k[2] else "0"
                                                for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")})
    for joint in joints.values():
        if joint.get("type") in ("revolute", "prismatic", "continuous") and joint.find("axis") is None:
            ET.SubElement(joint, "axis", {"xyz": "1 0 0"})  # the URDF default, made explicit for DART
    # the geometry goes last, so both texts carry the same locked joints, masses and axes
    for link in root.findall("link"):
        for child in link.findall("visual"):  # a collision world needs no meshes to draw (slow to load)
            if not keep_geometry:
                link.remove(child)
    collision_xml = ET.tostring(root, encoding="unicode")
    if not keep_geometry:
        for link in root.findall("link"):
            for child in link.findall("collision"):
                link.remove(child)
    return UrdfSource(path=path, xml=ET.tostring(root, encoding="unicode"), package_dirs=dict(package_dirs or {}),
                      collision_xml=collision_xml, locked_joints=tuple(lock_joints))
