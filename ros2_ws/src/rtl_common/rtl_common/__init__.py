"""Shared, ROS-free utilities of the rtl stack: DDS confinement, typed YAML configuration."""
