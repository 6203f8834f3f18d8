# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 nodes (thin: parameters -> model, messages <-> arrays)."""
