# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""README claims about the nodes, each checked by a test that fails when the claim is false.

Real processes over DDS (issue 15, node side): log throttling per field, saturation counted
in diagnostics, step and pause in realtime mode, fast and realtime pacing, the simulator's
parameters (initial_pose, enable_odom_tf, publish_clock, hardware joint states, integrator),
SIGTERM, and the cmd_vel bridge's velocity limit.
"""

from __future__ import annotations

import math
import re
import signal
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from harness import call, Latest, spin_for, spin_until
from mr_dynamics import config, integrators
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset, Step
import numpy as np
import pytest
import rclpy
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool
from test_simulator import DIFF_DRIVE, Sim, start_lockstep
from tf2_msgs.msg import TFMessage

LOG_LINE = re.compile(r'^\[(\w+)\] \[(\d+\.\d+)\] \[[^\]]*\]: (.*)$')
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DT = 1e-3  # the simulator's default step [s]


def stamp_ns(stamp: Any) -> int:
    """Convert a builtin_interfaces/Time to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def yaw_of(orientation: Any) -> float:
    """Yaw [rad] of a quaternion about z."""
    return 2.0 * math.atan2(orientation.z, orientation.w)


def warnings_of(log: str, prefix: str) -> list[tuple[float, str]]:
    """(wall time [s], text) of each WARN line of a node's output starting with ``prefix``."""
    lines = []
    for line in log.splitlines():
        match = LOG_LINE.match(line)
        if match and match.group(1) == 'WARN' and match.group(3).startswith(prefix):
            lines.append((float(match.group(2)), match.group(3)))
    return lines


def simulation_status(diagnostics: Latest, ns: str) -> dict[str, str] | None:
    """Key-value pairs of the latest /diagnostics status of the simulator in ``ns``."""
    for array in reversed(diagnostics.messages):
        for status in array.status:
            if status.name == f'/{ns}/simulator: simulation':
                return {kv.key: kv.value for kv in status.values}
    return None


def stamped(messages: Latest, stamp: Any) -> Any:
    """Find the first message whose header carries ``stamp`` (None if none has)."""
    return next((m for m in messages.messages if m.header.stamp == stamp), None)


def clock_samples(node: Any) -> list[tuple[int, int]]:
    """Subscribe /clock; the list it fills with (publisher's wall time [ns], sim time [ns]).

    The wall time is the DDS source timestamp, taken by the simulator as it publishes, so
    delivery delays on this loaded machine do not enter the measured rate.
    """
    samples: list[tuple[int, int]] = []
    node.create_subscription(Clock, '/clock', lambda msg, info: samples.append(
        (info['source_timestamp'], stamp_ns(msg.clock))), RELIABLE)
    return samples


def sim_per_wall(samples: list[tuple[int, int]]) -> float:
    """Sim seconds per wall second: the least-squares slope of sim time over wall time."""
    wall, sim = np.array(samples, dtype=float).T
    return float(np.polyfit(wall - wall[0], sim - sim[0], 1)[0])


def measure_rate(node: Any, samples: list[tuple[int, int]], skip_ns: int,
                 window_ns: int) -> float:
    """Measure sim time over wall time from /clock over ``window_ns`` of wall time.

    The window opens once sim time has passed ``skip_ns`` (the start-up transient).
    """
    spin_until(node, lambda: samples and samples[-1][1] > skip_ns, 20.0)
    first = len(samples)
    spin_until(node, lambda: len(samples) > first
               and samples[-1][0] - samples[first][0] >= window_ns, 20.0 + window_ns / 1e9)
    return sim_per_wall(samples[first:])


# --- commands: rejections and saturation ----------------------------------------------------

def test_rejections_are_logged_at_most_once_per_second_per_field(launch, test_node):
    proc = start_lockstep(launch, 'flood', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'flood')
    diagnostics = Latest()
    test_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    sim.hold([0.2, 0.1])  # the simulator takes commands from this publisher
    bad_values = (math.nan, math.inf, -math.inf)  # one field, three texts
    started = time.monotonic()
    for i in range(200):  # about 0.5 s: one field flooded ...
        sim.command([bad_values[i % 3], 0.1])
        if i in (100, 120, 140, 160, 180):  # ... and another kind inside the flood
            sim.command([0.1, 0.1], mode=WheelCommand.VOLTAGE)
        rclpy.spin_once(test_node, timeout_sec=0.0)
        time.sleep(max(0.0, started + 0.0025 * (i + 1) - time.monotonic()))
    sim.hold([0.3, 0.2])  # same publisher, in order: every bad command before it is handled
    span = time.monotonic() - started
    status = spin_until(test_node, lambda: (s := simulation_status(diagnostics, 'flood'))
                        and int(s['rejected_commands']) >= 20 and s, 10.0)
    log = proc.output()
    field = warnings_of(log, 'rejected wheel_commands.values[left_wheel_joint] = ')
    mode = warnings_of(log, 'rejected wheel_commands: mode = 1 (VOLTAGE)')
    print(f'{status["rejected_commands"]} rejections in {span:.2f} s logged as '
          f'{len(field)} + {len(mode)} lines')
    for lines in (field, mode):
        assert 1 <= len(lines) <= 1 + int(span)  # at most one per second of wall time
        gaps = np.diff([t for t, _ in lines])
        assert np.all(gaps >= 0.99), gaps
    assert any(text.endswith('= nan: not a finite number') for _, text in field)
    # The other kind got its own line while the flooded field's throttle was closed.
    first_mode = mode[0][0]
    before = [t for t, _ in field if t <= first_mode]
    assert before and first_mode - before[-1] < 1.0
    assert sim.step(0).state.wheel_effort.tolist() == [0.3, 0.2]


def test_saturation_applies_the_effort_limit_and_is_counted(launch, test_node):
    start_lockstep(launch, 'sat', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'sat')
    diagnostics = Latest()
    test_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    model, _ = config.load_robot(DIFF_DRIVE)
    low, high = model.input_limits()  # the robot file's torque.effort_limit
    before = spin_until(test_node, lambda: simulation_status(diagnostics, 'sat'), 10.0)
    assert before['saturated_values'] == '0'
    assert sim.step(0).state.wheel_effort.tolist() == [0.0, 0.0]

    def new_command_held():
        sim.command([50.0, -50.0])
        effort = sim.step(0).state.wheel_effort.tolist()
        return effort != [0.0, 0.0] and effort
    # The first change from zero is the new command: it is held at the limits.
    assert spin_until(test_node, new_command_held) == [high[0], low[1]]
    # And it is what the dynamics integrate.
    _, X = integrators.simulate(model, model.default_state(), np.array([high[0], low[1]]),
                                DT, 100 * DT)
    np.testing.assert_allclose(sim.step(100).state.state, X[-1], rtol=0, atol=1e-9)
    counted = spin_until(test_node, lambda: (s := simulation_status(diagnostics, 'sat'))
                         and int(s['saturated_values']) > 0 and s, 10.0)
    assert int(counted['saturated_values']) % 2 == 0  # two wheels clipped per command
    assert counted['rejected_commands'] == '0'  # saturated, not rejected


# --- step and pause, pacing -----------------------------------------------------------------

def test_step_is_refused_while_running_and_pause_false_resumes(launch, test_node):
    launch('simulator', '-r', '__ns:=/run', '--params-file', DIFF_DRIVE)
    sim = Sim(test_node, 'run')
    spin_until(test_node, lambda: sim.truth.last
               and stamp_ns(sim.truth.last.header.stamp) > 200_000_000, 15.0)
    refused = call(test_node, sim.step_client, Step.Request(steps=10))
    assert not refused.success and 'pause the simulator first' in refused.message
    assert call(test_node, sim.pause_client, SetBool.Request(data=True)).message == 'paused'
    paused = sim.step(0)  # accepted now
    count = len(sim.truth.messages)
    spin_for(test_node, 0.5)  # running, the simulator would advance 0.5 s in this window
    assert sim.step(0).sim_time == paused.sim_time
    assert all(stamp_ns(m.header.stamp) <= stamp_ns(paused.sim_time)
               for m in sim.truth.messages[count:])
    stepped = sim.step(100)
    assert stamp_ns(stepped.sim_time) == stamp_ns(paused.sim_time) + 100_000_000
    assert call(test_node, sim.pause_client, SetBool.Request(data=False)).message == 'running'
    resumed_from = stamp_ns(stepped.sim_time)
    spin_until(test_node, lambda: stamp_ns(sim.truth.last.header.stamp)
               > resumed_from + 300_000_000, 10.0)
    refused = call(test_node, sim.step_client, Step.Request(steps=1))
    assert not refused.success and refused.step > stepped.step


def test_fast_mode_runs_faster_than_real_time_with_a_wall_capped_clock(launch, test_node):
    launch('simulator', '-r', '__ns:=/fast', '--params-file', DIFF_DRIVE, '-p', 'mode:=fast',
           '-p', 'fast_clock_wall_rate:=200.0')
    samples = clock_samples(test_node)
    rate = measure_rate(test_node, samples, skip_ns=500_000_000, window_ns=2_000_000_000)
    print(f'fast mode: {rate:.2f} sim s per wall s')
    assert rate > 1.5
    window = samples[len(samples) // 2:]
    # At most 200 per wall second, counted over the window: the receive times of single
    # messages jitter (seen: two 4.898 ms apart under load), their rate does not.
    wall_span = (window[-1][0] - window[0][0]) / 1e9
    assert (len(window) - 1) / wall_span <= 200.0 * 1.01
    assert all(sim % 1_000_000 == 0 for _, sim in window)  # each on a 1 kHz clock tick
    assert np.all(np.diff([sim for _, sim in window]) > 0)
    # Pausing publishes the time it stops at; a requested step then ticks 1 ms (uncapped).
    sim = Sim(test_node, 'fast')
    assert call(test_node, sim.pause_client, SetBool.Request(data=True)).message == 'paused'
    spin_for(test_node, 0.3)
    paused_at = samples[-1][1]
    stepped = sim.step(3)
    spin_until(test_node, lambda: samples[-1][1] == stamp_ns(stepped.sim_time), 5.0)
    assert stamp_ns(stepped.sim_time) == paused_at + 3_000_000
    assert [t for _, t in samples[-3:]] == [paused_at + k * 1_000_000 for k in (1, 2, 3)]


def test_realtime_mode_holds_the_real_time_factor(launch, test_node):
    launch('simulator', '-r', '__ns:=/rtf', '--params-file', DIFF_DRIVE,
           '-p', 'real_time_factor:=2.0', '-p', 'clock_publish_rate:=100.0')
    samples = clock_samples(test_node)
    rate = measure_rate(test_node, samples, skip_ns=500_000_000, window_ns=3_000_000_000)
    print(f'realtime x2: {rate:.4f} sim s per wall s')
    assert rate == pytest.approx(2.0, rel=0.02)


# --- simulator parameters -------------------------------------------------------------------

def test_initial_pose_places_the_robot_in_ground_truth_and_odometry(launch, test_node):
    start_lockstep(launch, 'start', '-p', 'initial_pose:=[1.5, -0.5, 0.7]',
                   '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'start')
    response = sim.step(10)  # at rest: no command, one publish period
    truth = spin_until(test_node, lambda: stamped(sim.truth, response.sim_time))
    odom = spin_until(test_node, lambda: stamped(sim.odom, response.sim_time))
    for msg in (truth, odom):
        position = msg.pose.pose.position
        assert (position.x, position.y) == pytest.approx((1.5, -0.5), abs=1e-12)
        assert yaw_of(msg.pose.pose.orientation) == pytest.approx(0.7, abs=1e-12)
    sim.hold([0.2, 0.2])
    moved = sim.step(300).state.pose.position
    dx, dy = moved.x - 1.5, moved.y + 0.5
    assert dx > 0.005 and dy / dx == pytest.approx(math.tan(0.7), rel=1e-6)  # heading 0.7
    back = call(test_node, sim.reset_client, Reset.Request(reset_time=False)).state
    assert (back.pose.position.x, back.pose.position.y) == (1.5, -0.5)


def test_enable_odom_tf_false_stops_tf(launch, test_node):
    start_lockstep(launch, 'tfon', '-p', 'tf_frame_prefix:=on/', '-p', 'publish_clock:=false')
    start_lockstep(launch, 'tfoff', '-p', 'enable_odom_tf:=false')
    on, off = Sim(test_node, 'tfon'), Sim(test_node, 'tfoff')
    tfs = Latest()
    tf_sub = test_node.create_subscription(TFMessage, '/tf', tfs, RELIABLE)
    on.step(0)
    off.step(0)
    spin_until(test_node, lambda: tf_sub.get_publisher_count() >= 2)  # both matched
    stamp = on.step(100).sim_time
    assert off.step(100).sim_time == stamp
    spin_until(test_node, lambda: any(t.header.stamp == stamp and t.child_frame_id ==
                                      'on/base_link' for m in tfs.messages
                                      for t in m.transforms))
    spin_until(test_node, lambda: stamped(off.odom, stamp))  # tfoff published this period
    spin_for(test_node, 0.2)  # a /tf sent with that odom would be here by now
    frames = {(t.header.frame_id, t.child_frame_id) for m in tfs.messages for t in m.transforms}
    assert frames == {('on/odom', 'on/base_link')}


def test_publish_clock_false_in_lockstep_publishes_no_clock(launch, test_node):
    start_lockstep(launch, 'noclock', '-p', 'publish_clock:=false')
    sim = Sim(test_node, 'noclock')
    clocks = Latest()
    test_node.create_subscription(Clock, '/clock', clocks, RELIABLE)
    stamp = sim.step(100).sim_time  # would publish 100 /clock messages at 1 kHz
    spin_until(test_node, lambda: stamped(sim.odom, stamp))
    publishers = {(info.node_namespace, info.node_name)
                  for info in test_node.get_publishers_info_by_topic('/clock')}
    assert ('/noclock', 'simulator') not in publishers
    assert ('/noclock', 'simulator') in {(info.node_namespace, info.node_name) for info in
                                         test_node.get_publishers_info_by_topic('/tf')}
    spin_for(test_node, 0.2)
    assert not [m for m in clocks.messages if 0 < stamp_ns(m.clock) <= stamp_ns(stamp)]


def test_robot_joint_states_carry_the_joint_states_with_sensor_data_qos(launch, test_node):
    start_lockstep(launch, 'hw', '-p', 'command_timeout:=100.0')
    sim = Sim(test_node, 'hw')
    hardware = Latest()
    test_node.create_subscription(JointState, '/robot_joint_states', hardware,
                                  qos_profile_sensor_data)
    sim.hold([0.1, 0.2])
    states = {}
    for _ in range(20):
        response = sim.step(10)
        states[stamp_ns(response.sim_time)] = response.state
    spin_until(test_node, lambda: stamped(sim.joints, response.sim_time))
    # Best effort: a sample may be lost on the way, so not every one is waited for.
    spin_until(test_node, lambda: len(hardware.messages) >= 10, 5.0)
    for msg in hardware.messages:
        state = states[stamp_ns(msg.header.stamp)]
        joints = stamped(sim.joints, msg.header.stamp)
        assert list(msg.name) == list(joints.name) == ['left_wheel_joint', 'right_wheel_joint']
        assert list(msg.position) == list(joints.position) == list(state.wheel_position)
        assert list(msg.velocity) == list(joints.velocity) == list(state.wheel_velocity)
        assert list(msg.effort) == list(joints.effort) == [0.1, 0.2]
    assert hardware.last.position[0] > 0.0  # the wheels turned
    # Discovery reports reliability and durability (not the history depth).
    for topic, reliability in (('/robot_joint_states', qos_profile_sensor_data.reliability),
                               ('/hw/joint_states', ReliabilityPolicy.RELIABLE)):
        qos, = [info.qos_profile for info in test_node.get_publishers_info_by_topic(topic)
                if info.node_namespace == '/hw']
        assert qos.reliability == reliability, topic
        assert qos.durability == qos_profile_sensor_data.durability, topic


def test_the_integrator_parameter_changes_the_numbers(launch, test_node):
    start_lockstep(launch, 'euler', '-p', 'integrator:=euler', '-p', 'command_timeout:=100.0')
    start_lockstep(launch, 'default', '-p', 'publish_clock:=false', '-p',
                   'command_timeout:=100.0')
    model, _ = config.load_robot(DIFF_DRIVE)
    u = [0.1, 0.15]
    expected = {method: integrators.simulate(model, model.default_state(), u, DT, 0.8,
                                             method=method)[1][-1]
                for method in ('euler', 'rk4')}
    assert np.max(np.abs(expected['euler'] - expected['rk4'])) > 1e-4  # far beyond 1e-9
    for ns, method in (('euler', 'euler'), ('default', 'rk4')):
        sim = Sim(test_node, ns)
        sim.hold(u)
        state = np.array(sim.step(800).state.state)
        np.testing.assert_allclose(state, expected[method], rtol=0, atol=1e-9)


# --- shutdown -------------------------------------------------------------------------------

def test_sigterm_shuts_the_simulator_down_with_exit_code_0(launch, test_node):
    proc = launch('simulator', '-r', '__ns:=/term', '--params-file', DIFF_DRIVE)
    states = Latest()
    test_node.create_subscription(RobotState, '/term/robot_state', states, 10)
    spin_until(test_node, lambda: states.last and states.last.step >= 100, 15.0)
    started = time.monotonic()
    proc.proc.send_signal(signal.SIGTERM)
    assert proc.proc.wait(10.0) == 0
    assert time.monotonic() - started < 5.0
    assert 'Traceback' not in proc.output()


# --- the cmd_vel bridge ---------------------------------------------------------------------

def test_bridge_limits_a_huge_cmd_vel_to_the_velocity_limit(launch, test_node):
    launch('simulator', '-r', '__ns:=/lim', '--params-file', DIFF_DRIVE)
    # A gentle ramp: where it ends the robot overshoots when the bridge misses /clock ticks on
    # this loaded machine and the simulator holds the accelerating torque (seen: up to 2.4 %
    # at 0.5 m/s², 3.8 % at the default 2.5 m/s²).
    bridge = launch('cmd_vel_bridge', '-r', '__ns:=/lim', '--params-file', DIFF_DRIVE,
                    '-p', 'linear.x.max_velocity:=0.3', '-p', 'linear.x.max_acceleration:=0.5',
                    '-p', 'publish_limited_velocity:=true')
    cmd_vel = test_node.create_publisher(Twist, '/lim/cmd_vel', 10)
    states, references = Latest(), Latest()
    test_node.create_subscription(RobotState, '/lim/robot_state', states, 100)
    test_node.create_subscription(TwistStamped, '/lim/cmd_vel_out', references, 1000)
    spin_until(test_node, lambda: states.last is not None, 15.0)
    spin_until(test_node, lambda: cmd_vel.get_subscription_count() > 0, 15.0)
    huge = Twist()
    huge.linear.x = 500.0
    start = stamp_ns(states.last.header.stamp)
    first = len(states.messages)

    def driven_for_2_s():
        cmd_vel.publish(huge)  # once per spin: every 20 ms or sooner (Nav2: 20 Hz)
        return stamp_ns(states.last.header.stamp) - start > 2_000_000_000
    spin_until(test_node, driven_for_2_s, 30.0)
    speeds = np.array([m.twist.linear.x for m in states.messages[first:]])
    limited = np.array([m.twist.linear.x for m in references.messages])
    print(f'under a 500 m/s cmd_vel: reference max {limited.max():.6f} m/s; robot max '
          f'{speeds.max():.4f} m/s, last {speeds[-1]:.4f} m/s')
    assert limited.size > 100 and limited.max() <= 0.3  # the limit itself, exactly
    assert speeds.max() <= 0.3 * 1.05  # the robot: at most the ramp-end transient
    assert speeds[-1] == pytest.approx(0.3, abs=0.003)
    assert 'cmd_vel linear.x = 500 m/s: clipped to 0.3 m/s' in bridge.output()
