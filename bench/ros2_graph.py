"""How much of motorik's ROS 2 mirror a ROS 2 node behind rmw_zenohd receives (issue 25's target).

For each distro's key form: a router with rmw_zenohd's default configuration and a stand-in ROS 2
node behind it (tests/test_ros2_graph.py: a gossiping peer subscribing like rmw_zenoh), then
``motorik run reach --ros2 --ros2-router`` in its own process for ``--seconds`` of real time at
1 kHz. Printed per distro: the state records the run made, how many reached the router and the
node (target >= 99.9 %), and the node's gaps in sequence numbers. Loopback only.

Usage: python bench/ros2_graph.py [--seconds 10] [--distros humble,jazzy,kilted,rolling]
"""
from __future__ import annotations

import argparse
import os
import struct
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(HERE, ".."), os.path.join(HERE, "..", "tests")]

from motorik.runtime.io import endpoint, free_port  # noqa: E402
from motorik.runtime.io.ros2 import messages as ros2  # noqa: E402
from test_ros2_graph import (StandInNode, drained, motorik_run, rmw_zenohd, ros2_node_session,  # noqa: E402
                             router_subscriber)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--distros", default=",".join(ros2.DISTROS))
    args = ap.parse_args()
    print(f"bench/ros2_graph.py: {args.seconds:.0f} s at 1 kHz per distro, load average {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} CPUs)")
    worst = 1.0
    for distro in args.distros.split(","):
        port = free_port()
        router = rmw_zenohd(port)
        session = ros2_node_session(port)
        node = StandInNode(session, distro, domain=9)
        at_router = router_subscriber(router, distro, 9)
        try:
            ticks, _ = motorik_run(args.seconds, "--ros2", "--ros2-domain", "9", "--ros2-distro", distro,
                                   "--ros2-router", endpoint(port))
            time.sleep(0.5)
            got = node.joint_states()
            routed = drained(at_router)
        finally:
            node.close()
            at_router.undeclare()
            session.close()
            router.close()
        seqs = [struct.unpack_from("<q", a)[0] for _, a in got]
        gaps = sum(1 for a, b in zip(seqs, seqs[1:]) if b - a > 1)
        share = len(got) / max(1, ticks)
        worst = min(worst, share)
        print(f"  {distro:8s} {ticks} records; at the router {routed} ({routed / max(1, ticks):.3%}); at the node "
              f"{len(got)} ({share:.3%}, target >= 99.9 %: {'met' if share >= 0.999 else 'NOT met'}), {gaps} gaps")
    print(f"  load average after: {os.getloadavg()[0]:.2f}")
    return 0 if worst >= 0.999 else 1


if __name__ == "__main__":
    sys.exit(main())
