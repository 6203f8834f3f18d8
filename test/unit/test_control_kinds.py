# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The bridge's twist controller for every kind, closed loop offline against the model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import bridge, integrators, models
from mr_dynamics.control import reachable_velocity, TwistReference


def track(model, target, seconds=3.0, dt=1e-3):
    """The body twist after ``seconds`` of following ``target`` from rest, as the bridge does."""
    axes = [bridge.axis_settings(model, axis, {}, math.inf if model.balancing
                                 else reachable_velocity(model, axis)) for axis in range(3)]
    controller = bridge.make_controller(model, axes)
    reference = TwistReference([a.limits for a in axes])
    target = np.asarray(target) * controller.controllable
    x = model.default_state()
    u = np.zeros(len(model.input_names))
    for _ in range(int(seconds / dt)):
        reference.update(target, dt)
        u = controller.compute(x, reference.value, reference.rate, dt)
        x = model.wrap(integrators.step(model, x, u, dt))
        assert not model.fault(x)
    return np.array(model.body_twist(x, u)), controller.controllable


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_follows_a_twist_on_the_axes_it_controls(kind):
    model = models.create(kind)
    twist, controllable = track(model, [0.4, 0.2, 0.3])
    assert controllable[0] and controllable[2]  # every kind drives and turns
    for axis, target in enumerate([0.4, 0.2, 0.3]):
        if not controllable[axis]:
            assert abs(twist[axis]) < 0.05  # an axis it cannot command: only slip moves it
        elif model.balancing and axis == 0:
            # Speed and yaw rate cannot both be held (the heading momentum): the yaw rate is.
            assert 0.2 < twist[0] < 0.8
        else:
            assert twist[axis] == pytest.approx(target, rel=0.03), (axis, twist)


@pytest.mark.parametrize('kind', [k for k in models.KINDS
                                  if models.create(k).actuator_kind == 'torque'])
def test_an_unlimited_torque_is_followed_with_the_default_gains(kind):
    """An infinite effort limit (valid) gives unlimited authority, not a NaN gain."""
    model = models.create(kind, torque={'effort_limit': math.inf})
    twist, controllable = track(model, [0.4, 0.2, 0.3], seconds=1.0)
    for axis, target in enumerate([0.4, 0.2, 0.3]):
        if controllable[axis]:
            assert twist[axis] == pytest.approx(target, rel=0.03), (axis, twist)
