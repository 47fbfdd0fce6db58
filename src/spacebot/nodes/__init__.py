"""Thin rclpy shells around the pure cores (one node per component)."""
