"""bearing_ros: a real-time monitor of a rotor touching down on its auxiliary ball bearing.

Layout: ``bearing_ros.model`` and ``bearing_ros.recording`` are plain Python (no rclpy); ``bearing_ros.nodes``
holds the ROS 2 nodes and ``bearing_ros.cli`` the command-line tools, thin adapters over that core.
"""
__version__ = "0.1.0"
