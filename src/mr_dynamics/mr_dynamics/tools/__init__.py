# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Command-line tools."""
