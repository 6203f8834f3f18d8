# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""mr_dynamics: dynamics of wheeled mobile robots (pure-Python models, ROS 2 nodes)."""

__version__ = '0.1.0'
