"""pi2_ros: the learner side of PI2 on ROS 2, and (in pi2_ros.core) the ROS-free PI2/DMP library."""

__version__ = "0.1.0"
