# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The ROS layer: the only modules besides nodes/ that import rclpy and messages."""
