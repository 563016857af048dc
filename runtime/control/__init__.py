"""motorik.runtime.control: from an active primitive to a joint torque, for one tick.

``gauss`` (the generalized Gauss solver with strict priorities), ``constraints`` (one small
class per task law, each returning ``(A, b)``), ``binding`` (a skill's primitive bound to a
robot: DMP output in its space -> its constraint), ``so3`` (rotation vectors), ``errors``.
Imports no other room of the runtime.
"""
