# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Every kind has independent reference tests, and facts that hold for every kind.

A new kind fails ``test_every_kind_has_an_independent_reference`` until its equations are
written out in a ``test_reference_*.py`` file and the kind is listed here.
"""

from __future__ import annotations

import os
import re

import numpy as np
import pytest

from mr_dynamics import models

HERE = os.path.dirname(os.path.abspath(__file__))
REFERENCE_FILES = {
    'diff_drive': 'test_reference_diff_drive.py',
    'diff_drive_slip': 'test_reference_slip.py',
    'car_like': 'test_reference_car_like.py',
    'omni3': 'test_reference_holonomic.py',
    'mecanum4': 'test_reference_holonomic.py',
    'unicycle': 'test_reference_kinematic.py',
    'first_order': 'test_reference_kinematic.py',
    'one_wheel': 'test_reference_one_wheel.py',
}


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_has_an_independent_reference(kind):
    assert kind in REFERENCE_FILES, f'{kind}: write its reference tests (models_reference.md)'
    with open(os.path.join(HERE, REFERENCE_FILES[kind]), encoding='utf-8') as stream:
        text = stream.read()
    assert re.search(rf"models\.create\(\s*'{kind}'", text), kind


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_robot_at_rest_with_zero_input_stays_at_rest(kind):
    robot = models.create(kind)
    x = robot.with_pose(robot.default_state(), 0.3, -0.2, 0.9)
    dx = robot.f(x, np.zeros(len(robot.input_names)))
    np.testing.assert_allclose(dx, 0.0, atol=1e-15)
