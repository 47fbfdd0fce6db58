"""Bags: rosbag2 directories with MCAP storage (rosbags), metrics and figures."""
