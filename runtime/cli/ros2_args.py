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
                   help=f"the ROS 2 distro (default {DEFAULT_DISTRO}): whose rmw_zenoh key forms the mirror uses (humble has "
                        "no type hashes) and whose rosbag2 a --log-profile ros2 bag is written like (message "
                        "definitions, QoS text, the rosbag2 metadata record naming the distro)")
    p.add_argument("--ros2-router", nargs="?", const=DEFAULT_ROUTER, default=None, metavar="ENDPOINT",
                   help=f"publish the mirror through the ROS 2 router (rmw_zenohd) as its client (default endpoint "
                        f"{DEFAULT_ROUTER}): how a default ROS 2 graph receives it")


def ros2_from_args(args) -> dict | None:
    """The mirror's options (``ros2_mirror.ros2_options``), or None without ``--ros2``."""
    from motorik.runtime.io.errors import WireError
    from motorik.runtime.io.ros2.mirror import ros2_options

    if not args.ros2:
        for flag in ("ros2_domain", "ros2_router"):
            if getattr(args, flag) is not None:
                name = "--" + flag.replace("_", "-")
                raise WireError(f"{name}: only with --ros2", field=name)
        if args.ros2_distro is not None and args.log_profile != "ros2":
            raise WireError("--ros2-distro: only with --ros2 or --log-profile ros2", field="--ros2-distro")
        return None
    return ros2_options(args.ros2_domain, distro=args.ros2_distro, router=args.ros2_router)
