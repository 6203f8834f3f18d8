# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""cmd_vel bridge: turns Twist commands into wheel torques (or voltages) by inverse dynamics."""

from __future__ import annotations

from collections import deque
import math
import sys
import time
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from mr_dynamics_msgs.msg import RobotState, WheelCommand
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from .. import integrators
from ..control import (AXES, AxisLimits, default_gain, InverseDynamicsController,
                       TwistReference, with_default_acceleration)
from ..ros import conversions as conv
from ..ros.params import declare, model_from_node
from ..ros.runner import run

ABSURD = 1e3  # |cmd_vel| components beyond this [m/s, rad/s] are rejected as garbage
STOPPED = 1e-3  # below this |twist| the robot counts as stopped [m/s, rad/s]


class CmdVelBridge(Node):
    """Inverse-dynamics velocity controller between cmd_vel and the simulator's wheels."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('cmd_vel_bridge', automatically_declare_parameters_from_overrides=True)
        model, self.joints, _ = model_from_node(self, args)
        self.model = model
        self.rate = declare(self, 'rate', 1000.0, 'wheel command rate [Hz of sim time]')
        self.timeout_ns = int(declare(self, 'cmd_vel_timeout', 0.5, 'brake to zero when no '
                                      'cmd_vel came for this long (sim time) [s]') * 1e9)
        self.stamped = declare(self, 'enable_stamped_cmd_vel', False, 'cmd_vel is '
                               'TwistStamped (diff_drive_controller style) instead of Twist')
        limits, gains, integral = [], [], []
        for i, axis in enumerate(AXES):
            limits.append(with_default_acceleration(AxisLimits(*(float(declare(
                self, f'{axis}.{name}', math.nan, f'{axis} {name.replace("_", " ")} (NaN: '
                'none; an unset acceleration is Nav2 velocity_smoother\'s 2.5 m/s², 3.2 rad/s², '
                'at most '
                'half what the actuators give) '
                '[m/s, rad/s, /s]')) for name in (
                    'max_velocity', 'min_velocity', 'max_acceleration', 'max_deceleration'))),
                model, i))
            k = float(declare(self, f'{axis}.feedback_gain', math.nan, f'{axis} velocity '
                              'feedback gain [1/s] (NaN: derived from the model)'))
            gains.append(default_gain(model, i) if math.isnan(k) else k)
            ki = float(declare(self, f'{axis}.integral_gain', math.nan, f'{axis} integral '
                               'gain [1/s²] (NaN: gain²/4, critically damped)'))
            integral.append(gains[-1] ** 2 / 4.0 if math.isnan(ki) else ki)
        if not (self.rate > 0.0 and self.timeout_ns > 0):
            raise ValueError(f'rate = {self.rate!r} and cmd_vel_timeout must be > 0')
        self.controller = InverseDynamicsController(model, gains, integral)
        self.reference = TwistReference(limits)
        self._predict = integrators.model_stepper(model, 'rk4')
        self.mode = (WheelCommand.VOLTAGE if getattr(getattr(model, 'actuator', None), 'kind',
                                                     '') == 'dc_motor' else WheelCommand.EFFORT)
        self._target = np.zeros(3)
        self._cmd_ns: int | None = None
        self._x: np.ndarray | None = None
        self._x_ns = 0
        self._u = np.zeros(len(model.input_names))
        self._sent: deque[tuple[int, np.ndarray]] = deque()
        self.delay_ns = int(declare(self, 'transport_delay', 0.001, 'time from sending a '
                                    'wheel command to the simulator applying it, used to '
                                    'predict the state between robot_state messages [s]') * 1e9)
        self._last_tick_ns: int | None = None
        self._active = False
        self._new_state = True
        self._last_warned: dict[str, float] = {}
        self.interface = declare(self, 'command_interface', 'effort', 'effort: wheel torques '
                                 '(or voltages) on wheel_commands by inverse dynamics; velocity: '
                                 'wheel speeds by inverse kinematics on joint_commands_topic, '
                                 'for the simulator\'s velocity servo (velocity_servo_gain > 0)')
        if self.interface not in ('effort', 'velocity') or (
                self.interface == 'velocity' and not hasattr(model, 'inverse_kinematics')):
            raise ValueError(f'command_interface = {self.interface!r}: must be effort, or '
                             'velocity for a kind with inverse_kinematics (diff drives, omni3, '
                             'mecanum4)')
        self._pub_velocity = self.create_publisher(JointState, declare(
            self, 'joint_commands_topic', '/robot_joint_commands', 'where velocity commands '
            'go (command_interface: velocity)'), 10)
        self._pub = self.create_publisher(WheelCommand, 'wheel_commands', 10)
        self._pub_limited = (self.create_publisher(TwistStamped, 'cmd_vel_out', 10) if declare(
            self, 'publish_limited_velocity', False, 'publish the limited reference twist on '
            'cmd_vel_out at every tick (as diff_drive_controller does)') else None)
        msg_type = TwistStamped if self.stamped else Twist
        self.create_subscription(msg_type, 'cmd_vel', self._on_cmd_vel, 10)
        self.create_subscription(RobotState, 'robot_state', self._on_state, 10)
        # On sim time the loop ticks on /clock itself (one callback per tick instead of a clock
        # update plus a timer); on wall time, a timer.
        self.period_ns = int(round(1e9 / self.rate))
        self._next_tick_ns = 0
        self._sim_now_ns = 0
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        if self.sim_time:
            # This node reads /clock itself, so rclpy's own /clock subscription (a second
            # Python callback per tick) is switched off; the node's clock then runs on wall time
            # and is used for nothing but log stamps.
            self._time_source.ros_time_is_active = False
            self.create_subscription(Clock, '/clock', self._on_clock, QoSProfile(
                depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        else:
            self.create_timer(1.0 / self.rate, lambda: self._on_tick(self._now_ns()))
        axes = [a for a, ok in zip(AXES, self.controller.controllable) if ok]
        self.get_logger().info(
            f'{model.kind}: cmd_vel ({msg_type.__name__}) -> wheel_commands '
            f'[{"V" if self.mode == WheelCommand.VOLTAGE else "N·m"}] at {self.rate:g} Hz; '
            f'controls {", ".join(axes)}; gains {np.round(gains, 2).tolist()} 1/s; '
            f'acceleration limits {[round(lim.max_acceleration, 2) for lim in limits]}')

    # --- inputs ---------------------------------------------------------------------------
    def _warn(self, message: str) -> None:
        key, now = message.split(' = ')[0], time.monotonic()
        if now - self._last_warned.get(key, -1e9) >= 1.0:
            self._last_warned[key] = now
            self.get_logger().warn(message)

    def _now_ns(self) -> int:
        """Now [ns]: the latest /clock on sim time, else the node's clock."""
        return self._sim_now_ns if self.sim_time else self.get_clock().now().nanoseconds

    def _on_cmd_vel(self, msg: Any) -> None:
        twist, now = (msg.twist if self.stamped else msg), self._now_ns()
        values = {'linear.x': twist.linear.x, 'linear.y': twist.linear.y,
                  'angular.z': twist.angular.z}
        for name, value in values.items():
            if not math.isfinite(value) or abs(value) > ABSURD:
                self._warn(f'rejected cmd_vel: {name} = {value!r} (not finite or beyond '
                           f'{ABSURD:g})')
                return
        stamp_ns = conv.time_to_ns(msg.header.stamp) if self.stamped else 0
        if stamp_ns and now - stamp_ns > self.timeout_ns:
            self._warn(f'rejected cmd_vel: stamp = {stamp_ns / 1e9:.3f} s is older than '
                       f'cmd_vel_timeout at {now / 1e9:.3f} s (stamps must be in sim time)')
            return
        self._target = np.array(list(values.values())) * self.controller.controllable
        self._cmd_ns = now

    def _on_state(self, msg: RobotState) -> None:
        if tuple(msg.state_names) != self.model.state_names:
            self._warn(f'robot_state: state_names = {list(msg.state_names)} do not match '
                       f'{self.model.kind} {list(self.model.state_names)}: same robot file?')
            return
        self._x = np.array(msg.state)
        self._x_ns = conv.time_to_ns(msg.header.stamp)
        self._new_state = True  # re-linearise the inverse model at the next tick

    # --- control --------------------------------------------------------------------------
    def _input_at(self, t_ns: int) -> np.ndarray:
        """The input the simulator applied at sim time t: the last one sent before t - delay."""
        due = t_ns - self.delay_ns
        for sent_ns, u in reversed(self._sent):
            if sent_ns <= due:
                return u
        return self._sent[0][1] if self._sent else self._u

    def _predicted_state(self, now_ns: int) -> np.ndarray:
        """The last state received, advanced to now by replaying the inputs this bridge sent
        (each applied ``transport_delay`` after sending), in steps of at most 1 ms."""
        while self._x_ns < now_ns:
            dt_ns = min(now_ns - self._x_ns, 1_000_000)
            self._x = self._predict(self._x, self._input_at(self._x_ns), dt_ns * 1e-9)
            self._x_ns += dt_ns
        return self._x

    def _on_clock(self, msg: Clock) -> None:
        now = self._sim_now_ns = conv.time_to_ns(msg.clock)
        if now >= self._next_tick_ns:
            self._next_tick_ns = now + self.period_ns - self.period_ns // 2  # tolerate jitter
            self._on_tick(now)

    def _on_tick(self, now: int) -> None:
        if self._x is None or now == 0:
            return
        dt = 0.0 if self._last_tick_ns is None else (now - self._last_tick_ns) * 1e-9
        self._last_tick_ns = now
        if dt <= 0.0:
            return
        dt = min(dt, 0.1)
        fresh = self._cmd_ns is not None and now - self._cmd_ns <= self.timeout_ns
        x = self._predicted_state(now) if self.interface == 'effort' else self._x
        twist = np.array(self.model.body_twist(x, self._u if self.controller.kinematic
                                               else None))
        if fresh and not self._active:  # (re)start from where the robot is
            self.reference.reset(twist * self.controller.controllable)
            self.controller.reset()
            self._active = True
        if not self._active:
            return
        target = self._target if fresh else np.zeros(3)
        self.reference.update(target, dt)
        if not fresh and not self.reference.value.any() and np.all(np.abs(twist) < STOPPED):
            self._u = np.zeros(len(self.model.input_names))
            # One last zero command, then stop commanding.
            self._publish_velocity(now) if self.interface == 'velocity' else self._publish(now)
            self._active = False
            return
        if self.interface == 'velocity':
            self._publish_velocity(now)
            return
        self._u = self.controller.compute(x, self.reference.value, self.reference.rate, dt,
                                          fresh_matrix=self._new_state)
        self._new_state = False
        if self.controller.unreachable:
            self._warn(f'cmd_vel: angular.z = {self.reference.value[2]:.3f} rad/s is not '
                       f'reachable at linear.x = {self.reference.value[0]:.3f} m/s (steering '
                       'limit, or no speed); steering clamped')
        self._publish(now)
        if self._pub_limited is not None:
            out = TwistStamped()
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(now, 1_000_000_000)
            out.twist.linear.x, out.twist.linear.y, out.twist.angular.z = \
                (float(v) for v in self.reference.value)
            self._pub_limited.publish(out)

    def _publish_velocity(self, now_ns: int) -> None:
        """Wheel speeds of the reference twist (inverse kinematics) for the velocity servo."""
        msg = JointState(name=list(self.joints),
                         velocity=self.model.inverse_kinematics(self.reference.value).tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        self._pub_velocity.publish(msg)

    def _publish(self, now_ns: int) -> None:
        self._sent.append((now_ns, self._u))
        while self._sent and self._sent[0][0] < now_ns - 200_000_000:  # keep 0.2 s
            self._sent.popleft()
        msg = WheelCommand(mode=self.mode, values=self._u.tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        self._pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run mr_dynamics cmd_vel_bridge``; runs on sim time by default."""
    argv = list(sys.argv if args is None else args)
    # use_sim_time defaults to true; a later -p use_sim_time:=false on the command line wins.
    run('cmd_vel_bridge', CmdVelBridge,
        [argv[0] if argv else 'cmd_vel_bridge', '--ros-args', '-p', 'use_sim_time:=true', '--',
         *argv[1:]])
