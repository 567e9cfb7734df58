"""dechoi_ros: DecHOI human-object interaction synthesis as a library, a CLI and ROS 2 nodes.

Library code under this package never imports rclpy; only ``dechoi_ros.nodes``
and the top-level ``msg_adapters`` package do.
"""
from dechoi_ros.errors import DechoiError

__version__ = "0.1.0"
__all__ = ["DechoiError", "__version__"]
