# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The nodes' pure logic: pacing, clock following, step requests, snapshots, throttling."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from mr_dynamics import integrators, models, pacing, snapshot
from mr_dynamics.node_params import SimulatorParams
from mr_dynamics.simulation import Simulation
from mr_dynamics.throttle import Throttle


def moving(kind):
    """A simulation of ``kind`` after 0.3 s under a third of its input limits, still held."""
    model = models.create(kind)
    sim = Simulation(model, model.wheel_joint_names, 1e-3, command_timeout=100.0)
    low, high = model.input_limits()
    u = np.where(np.isfinite(high), high / 3.0, 0.3)
    u[-1] *= 0.5  # turn as well as drive
    sim.hold(u)
    for _ in range(300):
        sim.step()
    return sim


@pytest.mark.parametrize('kind', models.KINDS)
def test_snapshot_acceleration_is_the_twist_rate_seen_by_integration(kind):
    sim = moving(kind)
    snap = snapshot.take(sim)
    u = sim.applied_input()
    h = 1e-5  # central difference of the integrated twist: O(h²) error
    later, earlier = (integrators.step(sim.model, sim.x, u, dt) for dt in (h, -h))

    def twist(x):
        linear, angular = sim.model.body_twist3d(x, u)
        return np.array([*linear, *angular])
    rate = (twist(later) - twist(earlier)) / (2 * h)
    accel = [*snap.linear_acceleration, *snap.angular_acceleration]
    np.testing.assert_allclose(accel, rate, rtol=1e-4, atol=1e-6)
    assert snap.time_ns == sim.time_ns == 300_000_000 and snap.step == 300
    assert snap.state == sim.x.tolist() and snap.kind == kind


@pytest.mark.parametrize('kind', models.KINDS)
def test_snapshot_wheel_data_match_the_model(kind):
    sim = moving(kind)
    snap = snapshot.take(sim)
    model, u = sim.model, sim.applied_input()
    assert snap.wheel_position == model.wheel_positions(sim.x).tolist()
    assert snap.wheel_velocity == model.wheel_speeds(sim.x, u).tolist()
    assert len(snap.wheel_effort) == len(model.wheel_joint_names)
    dc = model.actuator_kind == 'dc_motor'
    assert bool(snap.motor_current) == dc and bool(snap.motor_voltage) == dc
    assert bool(snap.slip_ratio) == (model.wheel_slip(sim.x) is not None)


def test_dc_motor_snapshot_reports_the_clipped_voltages_and_currents():
    model = models.create('diff_drive', actuator='dc_motor')
    sim = Simulation(model, model.wheel_joint_names, 1e-3, command_timeout=100.0)
    sim.hold(np.array([30.0, 6.0]))  # the first is beyond the 12 V supply
    snap = snapshot.take(sim)
    assert snap.motor_voltage == [12.0, 6.0]
    # At rest the current is V / R_a (quasi-static).
    np.testing.assert_allclose(snap.motor_current, [12.0 / 2.0, 6.0 / 2.0])


@pytest.mark.parametrize('clock, sim, expected', [
    (5_000_000, None, pacing.Follow(5_000_000, 0, 'first /clock')),
    (5_000_000, 2_000_000, pacing.Follow(None, 3)),
    (5_500_000, 2_000_000, pacing.Follow(None, 3)),  # never ahead of the clock
    (2_000_000, 2_000_000, pacing.Follow(None, 0)),
])
def test_follow_steps_up_to_the_clock(clock, sim, expected):
    assert pacing.follow(clock, sim, 1_000_000, max_lag_ns=10**9) == expected


def test_follow_reanchors_when_the_clock_goes_back_or_runs_away():
    back = pacing.follow(1_000_000_000, 12_000_000_000, 1_000_000, max_lag_ns=10**9)
    assert back.anchor_ns == 1_000_000_000 and back.steps == 0 and 'went back' in back.reason
    far = pacing.follow(9_000_000_000, 1_000_000_000, 1_000_000, max_lag_ns=10**9)
    assert far.anchor_ns == 9_000_000_000 and 'behind /clock by 8.000 s' in far.reason


def test_realtime_pacer_counts_overruns_and_reanchors_far_behind():
    pacer = pacing.RealtimePacer(0.001, start=10.0)
    deadline = pacer.next_deadline()
    assert deadline == pytest.approx(10.001)
    assert pacer.sleep_after(deadline, 10.0004) == pytest.approx(0.0006)
    assert pacer.overruns == 0
    deadline = pacer.next_deadline()
    assert pacer.sleep_after(deadline, deadline + 0.0015) == 0.0 and pacer.overruns == 1
    deadline = pacer.next_deadline()
    pacer.sleep_after(deadline, deadline + 1.0)  # suspended for a second
    assert pacer.overruns == 2 and pacer.next_deadline() == pytest.approx(deadline + 1.001)


def test_waited_lock_says_when_another_thread_waits_and_hands_over():
    lock = pacing.WaitedLock()
    order: list[str] = []
    with lock:
        with lock:  # re-entrant
            assert not lock.waited
        waiter = threading.Thread(target=lambda: (lock.__enter__(), order.append('waiter'),
                                                  lock.__exit__(None, None, None)))
        waiter.start()
        deadline = time.monotonic() + 5.0
        while not lock.waited and time.monotonic() < deadline:
            time.sleep(0.001)
        assert lock.waited and not order  # it waits, and has not got in
        order.append('holder')
    waiter.join(5.0)
    assert order == ['holder', 'waiter'] and not lock.waited


@pytest.mark.parametrize('steps, paused, busy, fragment', [
    (10, True, False, ''),
    (pacing.MAX_STEPS_PER_CALL, True, False, ''),
    (pacing.MAX_STEPS_PER_CALL + 1, True, False, 'more than the maximum'),
    (2 ** 32 - 1, True, False, 'a negative count arrives as 2^32 - 1'),
    (10, False, False, 'pause the simulator first'),
    (10, True, True, 'still running'),
])
def test_step_requests_are_bounded(steps, paused, busy, fragment):
    error = pacing.step_request_error(steps, paused, busy)
    assert (fragment in error) if fragment else error == ''


def test_throttle_lets_one_line_per_field_and_period_through():
    now = [0.0]
    throttle = Throttle(1.0, clock=lambda: now[0])
    assert throttle.allow('commands.data[a] = nan: bad')
    assert not throttle.allow('commands.data[a] = inf: bad')
    assert throttle.allow('commands.data[b] = nan: bad')  # another field
    now[0] = 0.999
    assert not throttle.allow('commands.data[a] = 1e9')
    now[0] = 1.0
    assert throttle.allow('commands.data[a] = 1e9')


@pytest.mark.parametrize('dt', [1e-12, 5e-7, 0.0, -1e-3])
def test_a_step_below_a_microsecond_is_refused_by_name(dt):
    with pytest.raises(ValueError, match=f'simulator.dt = {dt!r}: out of range, must be >= 1e-06'):
        SimulatorParams(dt=dt)


def test_rates_above_the_step_rate_are_named():
    assert SimulatorParams().rates_above_the_step_rate() == []
    assert SimulatorParams(dt=0.01).rates_above_the_step_rate() == [
        'clock_publish_rate = 1000 Hz']
    assert SimulatorParams(publish_rate=1e12).rates_above_the_step_rate() == [
        'publish_rate = 1e+12 Hz']
