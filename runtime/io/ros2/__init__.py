"""motorik.runtime.io.ros2: ROS 2's face: CDR messages and rmw_zenoh keys (messages), the live mirror (mirror), the URDF's tf tree (tf)."""
