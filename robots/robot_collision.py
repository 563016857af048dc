"""The robot's own collision geometry in a DART world with a scene.

A world with a scene builds the robot from its URDF's ``<collision>`` elements
(`UrdfSource.collision_xml`), so that its links collide with the scene's objects: a reach
into a table stops at the table's surface instead of passing through it. Two things keep
that cheap and honest:

* every collision shape node of the robot is renamed ``"<link>/collision/<i>"`` and mapped
  to its link's name (`name_robot_shapes`), so a contact reads as ``("panda_hand", "table")``
  and a wrist sensor, which measures the link's subtree by body name, sees its own links'
  contacts as it sees its tools';
* a robot body that cannot move (the fixed base, no joint between it and the world) is
  never checked against the scene's fixed objects (`ignore_immobile_pairs`): two immobile
  bodies exchange no impulse, and the Panda's base resting on a ground plane would otherwise
  cost ~25 contact points of mesh-box detection on every step.

Self-collision stays off unless asked (``self_collision=True``): the tools welded to the hand
overlap its fingers by design (a sponge held by the gripper), and a joint-limited arm's
links cannot reach each other in most of its box.
"""
from __future__ import annotations

__all__ = ["name_robot_shapes", "ignore_immobile_pairs", "robot_collision_shapes"]


def robot_collision_shapes(skeleton) -> list[tuple[str, object]]:
    """``(link name, shape node)`` for every shape node of ``skeleton`` that collides."""
    out = []
    for i in range(skeleton.getNumBodyNodes()):
        body = skeleton.getBodyNode(i)
        for j in range(body.getNumShapeNodes()):
            node = body.getShapeNode(j)
            if node.hasCollisionAspect():
                out.append((body.getName(), node))
    return out


def name_robot_shapes(skeleton) -> dict[str, str]:
    """Rename the robot's collision shape nodes ``"<link>/collision/<i>"``; returns the map
    shape node name -> link name (for `ContactReader`). Call before any tool is welded on."""
    owner: dict[str, str] = {}
    count: dict[str, int] = {}
    for link, node in robot_collision_shapes(skeleton):
        i = count.get(link, 0)
        count[link] = i + 1
        name = f"{link}/collision/{i}"
        node.setName(name)
        owner[node.getName()] = link  # DART may suffix a duplicate; map what it kept
    return owner


def ignore_immobile_pairs(world, robot_skeleton, static_skeleton) -> int:
    """Blacklist, in the world's constraint-solver filter, every pair of a robot body with no
    degree of freedom between it and the world and a body of ``static_skeleton`` (the scene's
    fixed objects). Returns the number of pairs blacklisted."""
    if static_skeleton is None:
        return 0
    flt = world.getConstraintSolver().getCollisionOption().collisionFilter  # shared: the solver's own
    n = 0
    immobile = [robot_skeleton.getBodyNode(i) for i in range(robot_skeleton.getNumBodyNodes())
                if robot_skeleton.getBodyNode(i).getNumDependentGenCoords() == 0]
    for a in immobile:
        for k in range(static_skeleton.getNumBodyNodes()):
            flt.addBodyNodePairToBlackList(a, static_skeleton.getBodyNode(k))
            n += 1
    return n
