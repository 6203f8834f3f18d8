# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The cmd_vel bridge's pure logic: parameters, sim-time bookkeeping, state prediction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_dynamics import bridge, integrators, models
from mr_dynamics.bridge import BridgeParams, ClockEvent, StatePredictor, Timeline
from mr_dynamics.control import AXES, AxisLimits

MS = 1_000_000  # ns


# --- parameters ---------------------------------------------------------------------------
def test_the_defaults_are_valid():
    params = BridgeParams()
    assert params.period_ns == MS and params.ns(params.cmd_vel_timeout) == 500 * MS


@pytest.mark.parametrize('name, value', [
    ('rate', 0.0), ('rate', -5.0), ('rate', math.nan), ('rate', 1e9), ('rate', 'fast'),
    ('rate', True), ('cmd_vel_timeout', 0.0), ('cmd_vel_timeout', -1.0),
    ('cmd_vel_timeout', math.inf), ('transport_delay', -1e-3), ('transport_delay', 1.0),
    ('state_time_tolerance', 0.0), ('state_time_tolerance', -0.1),
    ('command_interface', 'torque')])
def test_a_bad_parameter_raises_one_line_naming_it_and_the_value(name, value):
    with pytest.raises(ValueError) as err:
        BridgeParams(**{name: value})
    text = str(err.value)
    assert f'{name} = {value!r}' in text and '\n' not in text


def test_the_tolerance_must_cover_the_transport_delay():
    with pytest.raises(ValueError, match=r'transport_delay = 0\.2: must be < '
                                         r'state_time_tolerance = 0\.1'):
        BridgeParams(transport_delay=0.2, state_time_tolerance=0.1)


@pytest.mark.parametrize('key, value', [
    ('max_velocity', 0.0), ('max_velocity', -1.0), ('min_velocity', 0.5),
    ('max_acceleration', 0.0), ('max_deceleration', -2.0), ('feedback_gain', -1.0),
    ('feedback_gain', math.inf), ('integral_gain', -0.1), ('max_velocity', 'fast')])
def test_a_bad_axis_value_raises_naming_the_parameter(key, value):
    model = models.create('diff_drive')
    with pytest.raises(ValueError) as err:
        bridge.axis_settings(model, 2, {key: value}, math.inf)
    assert f'angular.z.{key} = {value!r}: must be' in str(err.value)


def test_unset_velocity_limits_are_what_the_actuators_sustain():
    model = models.create('diff_drive')
    limits = bridge.axis_settings(model, 0, {}, 1.7).limits
    assert limits.clamp_velocity(999.0) == 1.7 and limits.clamp_velocity(-999.0) == -1.7
    assert limits.clamp_velocity(0.4) == 0.4


def test_set_velocity_limits_win_and_inf_means_none():
    model = models.create('diff_drive')
    own = bridge.axis_settings(model, 0, {'max_velocity': 0.5, 'min_velocity': -0.2}, 1.7)
    assert own.limits.clamp_velocity(9.0) == 0.5 and own.limits.clamp_velocity(-9.0) == -0.2
    reverse_only = bridge.axis_settings(model, 0, {'min_velocity': -0.2}, 1.7).limits
    assert reverse_only.clamp_velocity(9.0) == 1.7 and reverse_only.clamp_velocity(-9.0) == -0.2
    free = bridge.axis_settings(model, 0, {'max_velocity': math.inf}, 1.7).limits
    assert free.clamp_velocity(999.0) == 999.0
    unlimited = bridge.axis_settings(model, 0, {}, math.inf).limits
    assert unlimited.clamp_velocity(999.0) == 999.0


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_gets_finite_non_negative_default_gains(kind):
    model = models.create(kind)
    for axis in range(len(AXES)):
        settings = bridge.axis_settings(model, axis, {}, math.inf)
        assert 0.0 <= settings.gain < math.inf
        assert settings.integral_gain == pytest.approx(settings.gain ** 2 / 4.0)


def test_clipped_names_the_axis_and_both_values():
    limits = [AxisLimits(max_velocity=2.0), AxisLimits(), AxisLimits(max_velocity=1.0)]
    assert bridge.clipped([999.0, 5.0, -0.5], limits) == [('linear.x', 999.0, 2.0, 'm/s')]
    assert bridge.clipped([1.0, 0.0, -3.0], limits) == [('angular.z', -3.0, -1.0, 'rad/s')]
    assert bridge.clipped([2.0, 0.0, 1.0], limits) == []


# --- timeline -----------------------------------------------------------------------------
def run_clock(timeline: Timeline, start_ns: int, end_ns: int, step_ns: int) -> list[int]:
    """Readings from start to end (exclusive); the times of the ticks."""
    return [t for t in range(start_ns, end_ns, step_ns)
            if timeline.read(t) is ClockEvent.TICK]


@pytest.mark.parametrize('rate, clock_step_ns, ticks_per_second', [
    (1000.0, MS, 1000), (500.0, MS, 500), (833.0, MS, 833), (1000.0, 2 * MS, 500)])
def test_ticks_keep_the_rate_on_average(rate, clock_step_ns, ticks_per_second):
    timeline = Timeline(period_ns=int(1e9 / rate), tolerance_ns=100 * MS)
    assert not timeline.started
    ticks = run_clock(timeline, clock_step_ns, 1000 * MS + clock_step_ns, clock_step_ns)
    assert timeline.started and abs(len(ticks) - ticks_per_second) <= 1
    assert np.diff(ticks).min() >= 0.75 * min(timeline.period_ns, clock_step_ns)


def test_early_readings_of_a_jittery_clock_still_tick():
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    readings = [k * MS + (-200_000 if k % 2 else 150_000) for k in range(1, 101)]
    assert sum(timeline.read(t) is ClockEvent.TICK for t in readings) == 100


def test_a_clock_jump_back_restarts_the_ticks_at_once():
    """A restarted simulator (12.3 s before) is driven within one period of its new clock."""
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    run_clock(timeline, MS, 12_300 * MS, MS)
    assert timeline.read(MS) is ClockEvent.JUMP
    assert (timeline.jumped_from_ns, timeline.jumped_to_ns) == (12_299 * MS, MS)
    assert timeline.read(2 * MS) is ClockEvent.TICK and timeline.dt == 0.0  # first tick
    assert timeline.read(3 * MS) is ClockEvent.TICK and timeline.dt == pytest.approx(1e-3)
    assert timeline.steady and not timeline.repeated_jump


def test_a_reset_to_time_zero_is_a_jump():
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    run_clock(timeline, MS, 5000 * MS, MS)
    assert timeline.read(0) is ClockEvent.JUMP
    assert run_clock(timeline, MS, 4 * MS, MS) == [MS, 2 * MS, 3 * MS]


def test_two_clocks_are_not_steady_until_one_runs_on_alone():
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    run_clock(timeline, MS, 2000 * MS, MS)
    events = []
    for k in range(20):  # a second clock, 1.5 s behind, interleaved
        events += [timeline.read((2000 + k) * MS), timeline.read((500 + k) * MS)]
    # After the first jump one tick may pass; from the second on, none.
    assert ClockEvent.TICK not in events[3:] and not timeline.steady
    assert timeline.repeated_jump and timeline.jumps == 20
    ticks = run_clock(timeline, 600 * MS, 700 * MS, MS)  # the second clock alone
    assert timeline.steady and ticks[0] == 600 * MS + (bridge.STEADY_READINGS - 1) * MS


def test_a_forward_jump_ticks_with_a_bounded_interval():
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    run_clock(timeline, MS, 10 * MS, MS)
    assert timeline.read(5000 * MS) is ClockEvent.TICK and timeline.dt == bridge.MAX_TICK


def test_robot_state_agrees_within_the_tolerance_on_either_side():
    timeline = Timeline(period_ns=MS, tolerance_ns=200 * MS)
    timeline.read(7000 * MS)
    assert timeline.agrees(6800 * MS) and timeline.agrees(7200 * MS)
    assert not timeline.agrees(6799 * MS) and not timeline.agrees(12000 * MS)
    assert not timeline.agrees(2000 * MS)


def test_a_disagreement_counts_only_once_it_lasts_the_tolerance():
    timeline = Timeline(period_ns=MS, tolerance_ns=200 * MS)
    timeline.read(7000 * MS)
    assert not timeline.acts_on(2000 * MS) and timeline.agreeing  # one stale state: skipped
    assert timeline.acts_on(7000 * MS) and timeline.agreeing
    for t in range(7001, 7203):
        timeline.read(t * MS)
        acts = timeline.acts_on(2000 * MS)
    assert not acts and not timeline.agreeing  # > 200 ms of disagreement: reported
    assert timeline.acts_on(7201 * MS) and timeline.agreeing  # agrees again at once
    timeline.read(7300 * MS)
    timeline.acts_on(9000 * MS)
    timeline.read(7600 * MS)
    timeline.acts_on(9000 * MS)
    assert not timeline.agreeing
    timeline.read(0)  # a jump back starts over
    assert timeline.agreeing


def test_states_in_flight_from_before_a_jump_are_recognised():
    timeline = Timeline(period_ns=MS, tolerance_ns=200 * MS)
    run_clock(timeline, MS, 5000 * MS, MS)
    assert not timeline.from_before_jump(4990 * MS)  # no jump yet
    timeline.read(0)
    assert timeline.from_before_jump(4990 * MS)
    assert not timeline.from_before_jump(10 * MS)  # the new timeline's
    assert not timeline.from_before_jump(9000 * MS)  # beyond the old clock: another timeline
    run_clock(timeline, MS, 300 * MS, MS)
    assert not timeline.from_before_jump(4990 * MS)  # long after the jump: a real mismatch


# --- state prediction ---------------------------------------------------------------------
def test_prediction_replays_the_sent_inputs_after_the_transport_delay():
    model = models.create('diff_drive')
    predictor = StatePredictor(model, delay_ns=2 * MS, history_ns=300 * MS)
    x0 = model.moving_state((0.2, 0.0, 0.5))
    u1, u2 = np.array([0.3, 0.1]), np.array([-0.2, 0.2])
    predictor.measure(x0, 100 * MS)
    predictor.record(100 * MS, u1)
    predictor.record(105 * MS, u2)
    predicted = predictor.predict(110 * MS)
    advance = integrators.model_stepper(model, 'rk4')
    x = x0
    for u in [np.zeros(2)] * 2 + [u1] * 5 + [u2] * 3:  # u1 applied at 102 ms, u2 at 107 ms
        x = advance(x, u, 1e-3)
    np.testing.assert_allclose(predicted, x, rtol=0, atol=1e-12)
    assert predictor.x_ns == 110 * MS and predictor.measured_ns == 100 * MS


def test_the_input_in_force_outlives_the_history_window():
    model = models.create('diff_drive')
    predictor = StatePredictor(model, delay_ns=MS, history_ns=50 * MS)
    for k in range(200):
        predictor.record(k * MS, np.array([k, k], dtype=float))
    assert not any(predictor.input_at(10 * MS))  # older entries are gone ...
    assert predictor.input_at(152 * MS)[0] == 151  # ... the window is kept
    predictor.record(400 * MS, np.array([1.0, 1.0]))  # after a silence longer than the window
    assert predictor.input_at(300 * MS)[0] == 199  # the last command is still the one in force


def test_reset_forgets_the_state_and_the_inputs():
    model = models.create('diff_drive')
    predictor = StatePredictor(model, delay_ns=MS, history_ns=50 * MS)
    predictor.measure(model.default_state(), 10 * MS)
    predictor.record(10 * MS, np.array([1.0, 1.0]))
    predictor.reset()
    assert predictor.x is None and not any(predictor.input_at(20 * MS))
    with pytest.raises(ValueError, match='no measured state'):
        predictor.predict(20 * MS)


def test_prediction_refuses_to_run_past_its_history():
    model = models.create('diff_drive')
    predictor = StatePredictor(model, delay_ns=MS, history_ns=50 * MS)
    predictor.measure(model.default_state(), 0)
    with pytest.raises(ValueError, match='more than'):
        predictor.predict(5000 * MS)


@pytest.mark.parametrize('kind', models.KINDS)
def test_a_robot_at_rest_with_no_input_is_predicted_at_rest(kind):
    model = models.create(kind)
    predictor = StatePredictor(model, delay_ns=MS, history_ns=300 * MS)
    predictor.measure(model.default_state(), 0)
    np.testing.assert_allclose(predictor.predict(200 * MS), model.default_state(), atol=1e-12)


# --- log lines ----------------------------------------------------------------------------
def test_a_mismatch_line_names_both_times_and_the_likely_cause():
    ahead = bridge.mismatch_message(12_000 * MS, 7000 * MS, 200 * MS, sim_time=True)
    assert '12.000 s' in ahead and '7.000 s' in ahead and '5.000 s ahead of' in ahead
    assert 'does not follow /clock' in ahead and 'two clocks' in ahead
    behind = bridge.mismatch_message(2000 * MS, 7000 * MS, 200 * MS, sim_time=True)
    assert '5.000 s behind' in behind and 'stopped publishing robot_state' in behind
    wall = bridge.mismatch_message(2000 * MS, 1_700_000_000_000 * MS, 200 * MS, sim_time=False)
    assert 'use_sim_time' in wall


def test_jump_lines_tell_a_restart_from_two_clocks():
    timeline = Timeline(period_ns=MS, tolerance_ns=100 * MS)
    run_clock(timeline, MS, 3000 * MS, MS)
    timeline.read(MS)
    restart = bridge.jump_message(timeline, 1)
    assert 'jumped back from 2.999 s' in restart and 'restarted' in restart
    timeline.read(2999 * MS)
    timeline.read(2 * MS)
    assert 'two clocks' in bridge.jump_message(timeline, 2)


@pytest.mark.parametrize('stamped, published, fix', [
    (True, 'geometry_msgs/msg/Twist', 'enable_stamped_cmd_vel:=false'),
    (False, 'geometry_msgs/msg/TwistStamped', 'enable_stamped_cmd_vel:=true'),
    (False, 'std_msgs/msg/String', 'publish geometry_msgs/msg/Twist')])
def test_a_cmd_vel_publisher_of_the_other_type_gets_a_warning(stamped, published, fix):
    text = bridge.cmd_vel_type_message('/r/cmd_vel', '/teleop', published, stamped)
    assert text is not None and fix in text and '/teleop' in text and 'ignored' in text
    assert bridge.cmd_vel_type_message('/r/cmd_vel', '/nav', bridge.CMD_VEL_TYPES[stamped],
                                       stamped) is None
