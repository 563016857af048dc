"""The ``--ros2*`` options of ``motorik run`` and ``motorik daemon`` (one definition for both)."""
from __future__ import annotations

import argparse


def add_ros2_arguments(p: argparse.ArgumentParser) -> None:
    from motorik.runtime.io.ros2.messages import DEFAULT_DISTRO, DISTROS
    from motorik.runtime.io.ros2.mirror import DEFAULT_ROUTER

    p.add_argument("--ros2", action="store_true",
                   help="mirror for ROS 2: sensor_msgs/JointState on /joint_states, tf2_msgs/TFMessage on /tf and the "
                        "URDF on /robot_description (latched), CDR on rmw_zenoh's keys")
    p.add_argument("--ros2-domain", default=None, metavar="ID",
                   help="ROS 2 domain id of the mirror, 0..232 (default: $ROS_DOMAIN_ID, else 0)")
    p.add_argument("--ros2-distro", default=None, choices=DISTROS,
                   help=f"whose rmw_zenoh key forms the mirror uses (default {DEFAULT_DISTRO}; humble has no type hashes)")
    p.add_argument("--ros2-router", nargs="?", const=DEFAULT_ROUTER, default=None, metavar="ENDPOINT",
                   help=f"publish the mirror through the ROS 2 router (rmw_zenohd) as its client (default endpoint "
                        f"{DEFAULT_ROUTER}): how a default ROS 2 graph receives it")


def ros2_from_args(args) -> dict | None:
    """The mirror's options (``ros2_mirror.ros2_options``), or None without ``--ros2``."""
    from motorik.runtime.io.errors import WireError
    from motorik.runtime.io.ros2.mirror import ros2_options

    if not args.ros2:
        for flag in ("ros2_domain", "ros2_distro", "ros2_router"):
            if getattr(args, flag) is not None:
                name = "--" + flag.replace("_", "-")
                raise WireError(f"{name}: only with --ros2", field=name)
        return None
    return ros2_options(args.ros2_domain, distro=args.ros2_distro, router=args.ros2_router)
