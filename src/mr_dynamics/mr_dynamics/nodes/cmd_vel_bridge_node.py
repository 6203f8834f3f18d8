# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""cmd_vel bridge: turns Twist commands into wheel torques (or voltages) by inverse dynamics."""

from __future__ import annotations

import collections
import math
import sys
import time
from typing import Any, Callable, ContextManager, Protocol

from geometry_msgs.msg import Twist, TwistStamped
from mr_dynamics_msgs.msg import RobotState, WheelCommand
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from .. import bridge, config
from ..config import ConfigError
from ..control import AXES, reachable_velocity, TwistReference
from ..ros import conversions as conv
from ..ros.params import declare_read_only, model_from_node, node_parameters
from ..ros.runner import run

ABSURD = 1e3  # |cmd_vel| components beyond this [m/s, rad/s] are rejected as garbage
STOPPED = 1e-3  # below this |twist| the robot counts as stopped [m/s, rad/s]
GRAPH_CHECK_PERIOD = 1.0  # cmd_vel publishers' types are checked this often [s, wall time]
#: The node name rmw gives an endpoint whose node it has not discovered yet.
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'
STOP = (0.0, 0.0, 0.0)  # the twist target without a fresh cmd_vel [m/s, m/s, rad/s]


class Host(Protocol):
    """A simulator hosting the bridge in its process: it ticks the bridge and takes its inputs."""

    lock: ContextManager[Any]
    apply_input: Callable[[Any], None]           # wheel inputs [N·m or V], from this step on
    apply_wheel_speeds: Callable[[Any], None]    # wheel-speed targets [rad/s] for the servo


class CmdVelBridge(Node):
    """
    Inverse-dynamics velocity controller between cmd_vel and the simulator's wheels.

    On its own it reads robot_state and /clock and publishes wheel_commands over DDS. Hosted
    by a simulator (``host``), the simulator calls :meth:`tick` before each step with the
    exact state and sim time, and the input goes straight into the step: the control ticks are
    then synchronous with the simulation in every mode (realtime, fast, lockstep).
    """

    def __init__(self, args: list[str] | None = None, host: Host | None = None,
                 host_parameters: tuple[str, ...] = (), **node_options: Any) -> None:
        """
        ``node_options`` go to rclpy's Node (e.g. ``context``, ``parameter_overrides``).

        ``host_parameters``: the host's parameter names, accepted here and ignored.
        """
        super().__init__('cmd_vel_bridge', automatically_declare_parameters_from_overrides=True,
                         **node_options)
        self.host = host
        #: Hosted: the latest cmd_vel, taken by the next tick (the loop thread holds the host's
        #: lock for a whole slice of steps in fast mode; a callback never waits for it).
        self._arrived: collections.deque[Any] = collections.deque(maxlen=1)
        p = node_parameters(self, bridge.BridgeParams, args,
                            other_prefixes=('model.', *bridge.AXIS_PREFIXES),
                            others=host_parameters)
        unknown = bridge.unknown_axis_parameters(list(self.get_parameters_by_prefix('')))
        if unknown:
            raise ConfigError(f'unknown parameter(s) {", ".join(unknown)}; per axis: '
                              f'{", ".join(bridge.AXIS_PARAMETERS)}')
        model, self.joints, source = model_from_node(self, args, p.robot_file, p.joints)
        self.model = model
        self.stamped = p.enable_stamped_cmd_vel
        axes = [self._axis_settings(i) for i in range(len(AXES))]
        self.controller = bridge.make_controller(model, axes)
        self.reference = TwistReference([a.limits for a in axes])
        self.timeout_ns = p.ns(p.cmd_vel_timeout)
        self.timeline = bridge.Timeline(p.period_ns, p.ns(p.state_time_tolerance))
        # Hosted, the state is the simulator's own at the tick: no delay to predict over.
        delay = 0 if host else p.ns(p.transport_delay)
        self.predictor = bridge.StatePredictor(
            model, delay, p.ns(p.state_time_tolerance) + delay)
        self.mode = (WheelCommand.VOLTAGE if model.actuator_kind == 'dc_motor'
                     else WheelCommand.EFFORT)
        self.interface = p.command_interface
        if self.interface == 'velocity' and not hasattr(model, 'inverse_kinematics'):
            raise ValueError(f'command_interface = {self.interface!r}: must be effort, or '
                             'velocity for a kind with inverse_kinematics (diff drives, omni3, '
                             'mecanum4)')
        #: 1.0 on the twist axes the controller commands, 0.0 on the others.
        self._controllable = [float(on) for on in self.controller.controllable]
        self._target = [0.0, 0.0, 0.0]
        self._cmd_ns: int | None = None
        self._u: list[float] = [0.0] * len(model.input_names)
        self._active = False
        self._new_state = True
        self._last_warned: dict[str, float] = {}
        self._warned_publishers: set[tuple[str, str]] = set()
        self._pub_limited = (self.create_publisher(TwistStamped, 'cmd_vel_out', 10)
                             if p.publish_limited_velocity else None)
        msg_type = TwistStamped if self.stamped else Twist
        self._cmd_sub = self.create_subscription(msg_type, 'cmd_vel', self._on_cmd_vel, 10)
        self.sim_time = host is not None or bool(self.get_parameter('use_sim_time').value)
        self._state_topic = 'the host simulator' if host else self._make_dds_interfaces(p)
        self.create_timer(GRAPH_CHECK_PERIOD, self._check_cmd_vel_publishers)
        controlled = [a for a, ok in zip(AXES, self.controller.controllable) if ok]
        self.get_logger().info(
            f'{model.kind} from {source}; parameters that differ from the {model.kind} defaults: '
            f'{", ".join(config.non_defaults(model.params)) or "none"}; '
            f'cmd_vel ({msg_type.__name__}) -> '
            + ("the host simulator's inputs, ticked with its steps"
               if host else 'wheel_commands')
            + f' [{"V" if self.mode == WheelCommand.VOLTAGE else "N·m"}] at {p.rate:g} Hz; '
            f'controls {", ".join(controlled)}; '
            + ('balanced by a gain-scheduled LQR; ' if model.balancing else
               f'gains {np.round([a.gain for a in axes], 2).tolist()} 1/s; ')
            + 'velocity limits '
            f'{[round(a.limits.max_velocity, 3) for a in axes]}; acceleration limits '
            f'{[round(a.limits.max_acceleration, 2) for a in axes]}')

    def _make_dds_interfaces(self, p: bridge.BridgeParams) -> str:
        """Wheel command publishers, robot_state and clock subscriptions; the state's topic."""
        self._pub_velocity = self.create_publisher(JointState, p.joint_commands_topic, 10)
        self._pub = self.create_publisher(WheelCommand, 'wheel_commands', 10)
        state_sub = self.create_subscription(RobotState, 'robot_state', self._on_state, 10)
        if self.sim_time:
            # On sim time the loop ticks on /clock itself (one callback per tick instead of a
            # clock update plus a timer), so rclpy's own /clock subscription is switched off;
            # the node's clock then runs on wall time and serves log stamps and the graph check.
            self._time_source.ros_time_is_active = False
            self.create_subscription(Clock, '/clock', self._on_clock, QoSProfile(
                depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        else:
            self.create_timer(1.0 / p.rate, lambda: self._on_time(
                self.get_clock().now().nanoseconds))
        return state_sub.topic_name

    def _axis_settings(self, axis: int) -> bridge.AxisSettings:
        name = AXES[axis]
        values = {}
        for key, (description, requirement) in bridge.AXIS_PARAMETERS.items():
            values[key] = declare_read_only(
                self, f'{name}.{key}', math.nan, f'{name} {description} '
                f'[{bridge.axis_unit(key, axis)}], {requirement} or NaN')
        # A balanced robot reaches its speeds through the balance loop (a yaw rate through a
        # lean), not by its actuators alone: no default velocity limit.
        reachable = math.inf if self.model.balancing else reachable_velocity(self.model, axis)
        return bridge.axis_settings(self.model, axis, values, reachable)

    # --- inputs ---------------------------------------------------------------------------
    def _warn(self, message: str, info: bool = False) -> None:
        """Log ``message`` at most once per second per key (its text before ' = ')."""
        key, now = message.split(' = ')[0], time.monotonic()
        if now - self._last_warned.get(key, -1e9) >= 1.0:
            self._last_warned[key] = now
            if info:  # (rclpy binds one severity to each logging call site)
                self.get_logger().info(message)
            else:
                self.get_logger().warn(message)

    def _on_cmd_vel(self, msg: Any) -> None:
        if self.host is None:
            self._take_cmd_vel(msg)
        else:
            self._arrived.append(msg)

    def _take_cmd_vel(self, msg: Any) -> None:
        twist, now = (msg.twist if self.stamped else msg), self.timeline.now_ns
        values = {'linear.x': twist.linear.x, 'linear.y': twist.linear.y,
                  'angular.z': twist.angular.z}
        for name, value in values.items():
            if not math.isfinite(value) or abs(value) > ABSURD:
                self._warn(f'rejected cmd_vel: {name} = {value!r} (not finite or beyond '
                           f'{ABSURD:g})')
                return
        if self.sim_time and not self.timeline.started:
            self._warn('cmd_vel: no /clock received yet (use_sim_time is true): is a simulator '
                       'publishing /clock? Not commanding')
        stamp_ns = conv.time_to_ns(msg.header.stamp) if self.stamped else 0
        if stamp_ns and now - stamp_ns > self.timeout_ns:
            self._warn(f'rejected cmd_vel: stamp = {stamp_ns / 1e9:.3f} s is older than '
                       f'cmd_vel_timeout at {now / 1e9:.3f} s (stamps must be in sim time)')
            return
        self._target = [v * on for v, on in zip(values.values(), self._controllable)]
        for axis, commanded, limited, unit in bridge.clipped(self._target,
                                                             self.reference.limits):
            self._warn(f'cmd_vel {axis} = {commanded:g} {unit}: clipped to {limited:.4g} {unit} '
                       f'({axis}.max_velocity / min_velocity; unset: what the actuators '
                       'sustain)')
        self._cmd_ns = now

    def _on_state(self, msg: RobotState) -> None:
        if tuple(msg.state_names) != self.model.state_names:
            self._warn(f'robot_state: state_names = {list(msg.state_names)} do not match '
                       f'{self.model.kind} {list(self.model.state_names)}: same robot file?')
            return
        stamp_ns = conv.time_to_ns(msg.header.stamp)
        if self.timeline.from_before_jump(stamp_ns):
            return  # still in flight from the old timeline
        self.predictor.measure(msg.state, stamp_ns)
        self._new_state = True  # re-linearise the inverse model at the next tick

    def _check_cmd_vel_publishers(self) -> None:
        """Warn once per publisher of cmd_vel whose message type this bridge ignores."""
        topic = self._cmd_sub.topic_name
        for info in self.get_publishers_info_by_topic(topic):
            if info.node_name == UNKNOWN_NODE_NAME:
                continue  # its node not discovered yet: named (and warned about) next second
            node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
            key = (node, info.topic_type)
            message = bridge.cmd_vel_type_message(topic, node, info.topic_type, self.stamped)
            if message is not None and key not in self._warned_publishers:
                self._warned_publishers.add(key)
                self.get_logger().warn(message)

    # --- time -----------------------------------------------------------------------------
    def tick(self, now_ns: int, x: Any, relinearise: bool) -> None:
        """
        Hosted: the robot is in state ``x`` at sim time ``now_ns``, before its next step.

        ``relinearise``: update the inverse model's matrix at this state (the host does it at
        its robot_state rate, as robot_state messages would).
        """
        self.predictor.measure(x, now_ns)
        self._new_state = self._new_state or relinearise
        if self._arrived:  # as if taken between the last step and this one
            self._take_cmd_vel(self._arrived.popleft())
        self._on_time(now_ns)

    def _on_clock(self, msg: Clock) -> None:
        self._on_time(conv.time_to_ns(msg.clock))

    def _on_time(self, now_ns: int) -> None:
        event = self.timeline.read(now_ns)
        if event is bridge.ClockEvent.JUMP:
            self._restart_timeline()
        elif event is bridge.ClockEvent.TICK:
            self._on_tick(now_ns, self.timeline.dt)

    def _restart_timeline(self) -> None:
        """
        Start over after a jump back of the clock.

        The state, the inputs sent, the reference and the integral are forgotten; the last
        cmd_vel keeps its age on the new timeline.
        """
        jump = self.timeline
        if self._cmd_ns is not None:
            self._cmd_ns += jump.jumped_to_ns - (jump.jumped_from_ns or 0)
        self.predictor.reset()
        self.reference.reset(STOP)
        self.controller.reset()
        self._u = [0.0] * len(self.model.input_names)
        self._active, self._new_state = False, True
        publishers = self.count_publishers('/clock') if self.sim_time else 0
        self._warn(bridge.jump_message(jump, publishers), info=not jump.repeated_jump)

    def _on_timeline(self, now_ns: int) -> bool:
        """
        Whether the robot_state acted on is on the timeline of this clock.

        On a change, log one line (not throttled: a change takes a tolerance to count); on
        losing it, brake once if commanding.
        """
        stamp_ns = self.predictor.measured_ns
        before = self.timeline.agreeing
        acts = self.timeline.acts_on(stamp_ns)
        if self.timeline.agreeing != before:
            if acts:
                self.get_logger().info(bridge.agreement_message(stamp_ns, now_ns))
            else:
                self.get_logger().warn(bridge.mismatch_message(
                    stamp_ns, now_ns, self.timeline.tolerance_ns, self.sim_time))
                if self._active:
                    self._brake()
        return acts

    # --- control --------------------------------------------------------------------------
    def _on_tick(self, now: int, dt: float) -> None:
        fresh = self._cmd_ns is not None and now - self._cmd_ns <= self.timeout_ns
        if self.predictor.x is None:
            if fresh and now - self.timeline.jumped_to_ns > self.timeline.tolerance_ns:
                self._warn(f'cmd_vel: no robot_state on {self._state_topic} yet: is '
                           'a simulator running in this namespace? Not commanding')
            return
        if not self._on_timeline(now) or dt <= 0.0:
            return
        x = self.predictor.predict(now) if self.interface == 'effort' else self.predictor.x
        twist = self.model.body_twist(x, self._u if self.model.kinematic else None)
        if (fresh or self.model.balancing) and not self._active:  # (re)start from here
            self.reference.reset([t * on for t, on in zip(twist, self._controllable)])
            self.controller.reset()
            self._active = True
        if not self._active:
            return
        self.reference.update(self._target if fresh else STOP, dt)
        if not (fresh or self.model.balancing) and not any(self.reference.value) and \
                all(abs(t) < STOPPED for t in twist):
            self._u = [0.0] * len(self.model.input_names)
            # One last zero command, then stop commanding.
            self._publish_velocity(now) if self.interface == 'velocity' else self._publish(now)
            self._active = False
            return
        if self.interface == 'velocity':
            self._publish_velocity(now)
            return
        u = self.controller.compute(x, self.reference.value, self.reference.rate, dt,
                                    fresh_matrix=self._new_state)
        self._u = [float(v) for v in u]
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
                self.reference.value
            self._pub_limited.publish(out)

    def _brake(self) -> None:
        """One zero command, stamped zero ("now" for the simulator, whatever its timeline)."""
        self._u = [0.0] * len(self.model.input_names)
        self.reference.reset(STOP)
        self._active = False
        if self.interface == 'velocity':
            self._publish_velocity(self.timeline.now_ns, stamped=False)
        else:
            self._publish(self.timeline.now_ns, stamped=False)

    def _publish_velocity(self, now_ns: int, stamped: bool = True) -> None:
        """Wheel speeds of the reference twist (inverse kinematics) for the velocity servo."""
        speeds = self.model.inverse_kinematics(self.reference.value)
        if self.host is not None:
            self.host.apply_wheel_speeds(speeds)
            return
        msg = JointState(name=list(self.joints), velocity=speeds.tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns if stamped else 0,
                                                                1_000_000_000)
        self._pub_velocity.publish(msg)

    def _publish(self, now_ns: int, stamped: bool = True) -> None:
        """Send ``_u``, sent at ``now_ns``; stamped with it, or zero ("now" on arrival)."""
        self.predictor.record(now_ns, self._u)
        if self.host is not None:
            self.host.apply_input(self._u)
            return
        msg = WheelCommand(mode=self.mode, values=self._u)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns if stamped else 0,
                                                                1_000_000_000)
        self._pub.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run mr_dynamics cmd_vel_bridge``; runs on sim time by default."""
    argv = list(sys.argv if args is None else args)
    # use_sim_time defaults to true; a later -p use_sim_time:=false on the command line wins.
    run('cmd_vel_bridge', CmdVelBridge,
        [argv[0] if argv else 'cmd_vel_bridge', '--ros-args', '-p', 'use_sim_time:=true', '--',
         *argv[1:]])
