# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures. Run through scripts/test.sh, which builds and sources the workspace."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope='session')
def ros_env() -> dict[str, str]:
    """Environment for ROS subprocesses: loopback-only discovery, this run's domain id."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', '42')
    env['PYTHONUNBUFFERED'] = '1'
    return env
