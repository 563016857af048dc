"""What viewers and ROS tools get to know about the robot of a run: its URDF and the frames whose poses the state carries."""
from __future__ import annotations

from pathlib import Path

__all__ = ["robot_urdf", "pose_frames"]


def robot_urdf(robot) -> str:
    """The robot's URDF as its file says (visuals and meshes included, for a viewer to draw the arm).

    The model's own text (``robot.source.xml``) has the visuals stripped and locked joints
    fixed; a viewer needs the original. Without a readable file, that text is what there is."""
    path = getattr(robot.source, "path", None)
    if path:
        try:
            return Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            pass  # a robot built from text: its model's URDF below
    return robot.source.xml


def pose_frames(robot, skill=None) -> list[str]:
    """The robot's end effector, then every robot frame `skill` drives or names (sorted).

    Names the skill uses that are not robot frames (scene objects) are left out: their poses
    travel on ``tf``."""
    known = set(robot.model.frame_names)
    ee = robot.end_effector
    used = sorted(f for f in (getattr(skill, "frames_used", None) or ()) if f in known and f != ee)
    return ([ee] if ee in known else []) + used
