"""spacebot: collision detection, isolation, identification and reaction for a
free-flying orbital robot (Cavenago et al., JGCD 2021), as pure numpy/pinocchio cores
and thin ROS 2 (rclpy) nodes."""

__version__ = "0.1.0"
