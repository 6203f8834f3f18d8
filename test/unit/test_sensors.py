# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Sensor realism: encoder ticks, derived velocities, seeded noise; ideal by default."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from mr_dynamics import models
from mr_dynamics.sensors import Sensors, SensorSpec
from mr_dynamics.simulation import Simulation


def simulation(kind, spec=SensorSpec(), every=10):
    model = models.create(kind)
    return Simulation(model, model.wheel_joint_names, 1e-3, odometry_every=every, sensors=spec)


def drive(sim, steps, fraction=0.5):
    """Hold a constant input, ``fraction`` of each upper limit, for ``steps`` steps."""
    sim.hold(fraction * sim.high)
    readings = []
    for k in range(steps):
        sim.step()
        if (k + 1) % sim.odometry_every == 0:
            readings.append((sim.joint_positions.copy(), sim.joint_velocities.copy(),
                             sim.model.wheel_positions(sim.x),
                             sim.model.wheel_speeds(sim.x, sim.applied_input()),
                             sim.odometry_twist))
    return readings


@pytest.mark.parametrize('kind', models.KINDS)
def test_default_sensors_read_the_truth(kind):
    sim = simulation(kind)
    for positions, velocities, true_positions, true_speeds, twist in drive(sim, 300):
        assert positions.tolist() == true_positions.tolist()
        assert velocities.tolist() == true_speeds.tolist()
    assert sim.odometry_twist == sim.odometry.twist


def test_encoder_reads_whole_ticks_and_velocity_is_their_rate():
    ticks = 1024
    tick = 2 * math.pi / ticks
    sim = simulation('diff_drive', SensorSpec(encoder_resolution=ticks))
    readings = drive(sim, 2000)
    for (positions, velocities, true_positions, _, _), previous in zip(readings[1:], readings):
        counts = positions / tick
        assert np.allclose(counts, np.round(counts), atol=1e-9)
        assert np.all(positions <= true_positions) and np.all(true_positions - positions < tick)
        assert np.allclose(velocities, (positions - previous[0]) / 0.01, rtol=0, atol=1e-9)
    # Over the run the derived velocities integrate to the counted angle (no drift of their own)
    first, last = readings[0][0], readings[-1][0]
    total = sum(r[1] for r in readings[1:]) * 0.01
    assert np.allclose(total, last - first, atol=1e-9)
    true_speed = readings[-1][3]
    assert np.all(np.abs(readings[-1][1] - true_speed) <= tick / 0.01 + 1e-6)


def test_steering_joints_are_read_exactly():
    model = models.create('car_like')
    assert model.steering_joints == (1,)
    sim = simulation('car_like', SensorSpec(encoder_resolution=16))
    positions, _, true_positions, _, _ = drive(sim, 500)[-1]
    assert positions[1] == true_positions[1] != 0.0  # the steering angle
    assert positions[0] != true_positions[0]  # the rear wheel: whole ticks of 22.5°


def test_noise_has_its_standard_deviation_and_repeats_with_its_seed():
    spec = SensorSpec(joint_velocity_noise=0.3, odometry_twist_noise=(0.02, 0.05), seed=7)
    sim = simulation('diff_drive', spec)
    readings = drive(sim, 30000)
    velocity_error = np.array([r[1] - r[3] for r in readings])
    assert velocity_error.std() == pytest.approx(0.3, rel=0.05)
    assert abs(velocity_error.mean()) < 0.3 * 4 / math.sqrt(velocity_error.size)
    twist_error = np.array([np.subtract(r[4], sim.odometry.twist) for r in readings[-1:]])
    assert twist_error[0, 1] == 0.0  # a diff drive has no lateral noise
    again = drive(simulation('diff_drive', spec), 30000)
    assert all(np.array_equal(a[1], b[1]) and a[4] == b[4] for a, b in zip(readings, again))
    other = drive(simulation('diff_drive', SensorSpec(joint_velocity_noise=0.3, seed=8)), 100)
    assert not np.array_equal(other[0][1], readings[0][1])
    sim.reset()  # restarts the sequence from the seed
    assert all(np.array_equal(a[1], b[1]) for a, b in zip(drive(sim, 1000), readings))


def test_odometry_twist_noise_per_axis():
    spec = SensorSpec(odometry_twist_noise=(0.02, 0.05), seed=3)
    sensors = Sensors(spec, [True, True, True], lateral=True)
    samples = np.array([sensors.odometry_twist((1.0, 0.0, -0.5)) for _ in range(20000)])
    assert samples.mean(axis=0) == pytest.approx([1.0, 0.0, -0.5], abs=2e-3)
    assert samples.std(axis=0) == pytest.approx([0.02, 0.02, 0.05], rel=0.05)
    planar = Sensors(spec, [True, True])
    assert planar.odometry_twist((1.0, 0.0, 0.0))[1] == 0.0


def test_quantised_odometry_drifts_by_no_more_than_the_ticks_allow():
    ticks = 256
    sim = simulation('diff_drive', SensorSpec(encoder_resolution=ticks))
    drive(sim, 3000, fraction=0.3)
    r = sim.model.params.wheel_radius
    error = math.hypot(sim.odometry.x - sim.x[0], sim.odometry.y - sim.x[1])
    assert error <= 2 * r * 2 * math.pi / ticks  # a tick per wheel, however long the run


@pytest.mark.parametrize('field, value', [('encoder_resolution', -1),
                                          ('joint_velocity_noise', -0.1),
                                          ('joint_velocity_noise', math.nan),
                                          ('odometry_twist_noise', (0.0, math.inf))])
def test_bad_sensor_values_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        SensorSpec(**{field: value})


@pytest.mark.parametrize('fields, named', [
    ({'encoder_resolution': math.nan}, 'encoder_resolution = nan'),
    ({'encoder_resolution': 2.5}, 'encoder_resolution = 2.5'),
    ({'encoder_resolution': True}, 'encoder_resolution = True'),
    ({'encoder_resolution': '100'}, "encoder_resolution = '100'"),
    ({'encoder_resolution': -1}, 'encoder_resolution = -1'),
    ({'joint_velocity_noise': '0.1'}, "joint_velocity_noise = '0.1'"),
    ({'odometry_twist_noise': 0.1}, 'odometry_twist_noise = 0.1'),
    ({'odometry_twist_noise': (0.1, 0.1, 0.1)}, 'need 2 numbers'),
    ({'odometry_twist_noise': (0.1, math.inf)}, 'odometry_twist_noise = inf'),
    ({'seed': -1}, 'seed = -1'), ({'seed': 1.5}, 'seed = 1.5'),
])
def test_a_bad_sensor_spec_is_refused_naming_the_field(fields, named):
    with pytest.raises(ValueError, match=re.escape(named)):
        SensorSpec(**fields)
