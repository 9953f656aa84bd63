"""ROS message types of the project's synthetic logs, and the typestores that know them.

Standard types (sensor_msgs/Imu, geometry_msgs/Vector3Stamped, WrenchStamped) come
from rosbags' stores; the custom ones are defined here in .msg syntax and stored in
every file written, so any reader can decode them without this package.
"""

from __future__ import annotations

from typing import Literal

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MOUSE_TYPE = "ballbot_msgs/msg/MouseCounts"
WHEELS_TYPE = "ballbot_msgs/msg/WheelAngles"
TRUTH_TYPE = "ballbot_msgs/msg/Truth"

TRUTH_FIELDS = ("x", "y", "vx", "vy", "theta_x", "theta_y", "lean_x", "lean_y", "yaw",
                "rot_x", "rot_y", "rot_z")


def mouse_msg(n: int) -> str:
    """Count increments since the previous message, per sensor, fixed-size arrays."""
    return f"std_msgs/Header header\nint32[{n}] dx\nint32[{n}] dy\n"


def wheels_msg(n: int) -> str:
    return f"std_msgs/Header header\nfloat64[{n}] angle\n"


def truth_msg() -> str:
    return "std_msgs/Header header\n" + "".join(f"float64 {f}\n" for f in TRUTH_FIELDS)


def typestore(ros: Literal[1, 2], n_mouse: int = 0, n_wheels: int = 0) -> Typestore:
    """A fresh typestore for ROS 1 (noetic) or ROS 2 (humble) with the custom types."""
    store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
    types = {}
    if n_mouse:
        types.update(get_types_from_msg(mouse_msg(n_mouse), MOUSE_TYPE))
    if n_wheels:
        types.update(get_types_from_msg(wheels_msg(n_wheels), WHEELS_TYPE))
    types.update(get_types_from_msg(truth_msg(), TRUTH_TYPE))
    store.register(types)
    return store
