# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Simulator node: integrates a robot model at a fixed step and publishes it to ROS."""

from __future__ import annotations

import gc
import os
import sys
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset, SetPose, Step
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from tf2_msgs.msg import TFMessage

from .. import config, integrators
from ..models.base import yaw_quaternion
from ..ros import conversions as conv
from ..ros.params import declare, model_from_node
from ..ros.runner import run
from ..simulation import CommandError, Simulation

MODES = ('realtime', 'fast', 'lockstep')
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class SimulatorNode(Node):
    """Fixed-step dynamics of one robot, with odometry, joint states, TF, clock and services."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('simulator', automatically_declare_parameters_from_overrides=True)
        self._lock = threading.RLock()
        self._last_warned: dict[str, float] = {}
        self._fault_logged = False
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._read_parameters(args)
        self._counters = {'rejected_commands': 0, 'saturated_values': 0, 'step_overruns': 0,
                          'steps': 0}
        self._make_interfaces()
        self._rtf_window = (time.perf_counter(), 0)
        self._measured_rtf = 0.0
        self._thread = threading.Thread(target=self._run, name='sim_loop', daemon=True)

    # --- set-up ---------------------------------------------------------------------------
    def _read_parameters(self, args: list[str] | None) -> None:
        model, joints, _ = model_from_node(self, args)
        p = {
            'dt': declare(self, 'dt', 0.001, 'integration step [s]'),
            'integrator': declare(self, 'integrator', 'rk4', 'integration method: euler | rk4'),
            'mode': declare(self, 'mode', 'realtime', 'realtime | fast | lockstep (paused, '
                            'advanced by the step service)'),
            'rtf': declare(self, 'real_time_factor', 1.0, 'sim seconds per wall second '
                           '(realtime mode)'),
            'timeout': declare(self, 'command_timeout', 0.5, 'commands older than this (sim '
                               'time) are dropped: zero torque / voltage [s]'),
            'rate': declare(self, 'publish_rate', 100.0, 'odom, joint_states, TF and state '
                            'rate [Hz of sim time]'),
            'clock_rate': declare(self, 'clock_publish_rate', 1000.0, '/clock rate [Hz of sim '
                                  'time]'),
            'initial_pose': declare(self, 'initial_pose', [0.0, 0.0, 0.0], 'x [m], y [m], '
                                    'yaw [rad] in the world frame'),
        }
        self._check(p['mode'] in MODES, f'mode = {p["mode"]!r}: must be one of '
                    f'{", ".join(MODES)}')
        self._check(p['rtf'] > 0.0, f'real_time_factor = {p["rtf"]!r}: must be > 0')
        self._check(p['rate'] > 0.0 and p['clock_rate'] > 0.0,
                    'publish_rate and clock_publish_rate must be > 0 [Hz]')
        self._check(p['timeout'] > 0.0, f'command_timeout = {p["timeout"]!r}: must be > 0 [s]')
        self._check(len(p['initial_pose']) == 3, f'initial_pose = {list(p["initial_pose"])!r}: '
                    'need [x, y, yaw]')
        integrators.stepper(p['integrator'])
        servo = declare(self, 'velocity_servo_gain', 0.0, 'wheel velocity servo gain for '
                        'velocity joint commands [input unit per rad/s]; 0: velocity commands '
                        'are rejected')
        self.publish_every = max(1, int(round(1.0 / (p['rate'] * p['dt']))))
        self.sim = Simulation(model, joints, p['dt'], p['integrator'], p['timeout'],
                              tuple(float(v) for v in p['initial_pose']), servo,
                              odometry_every=self.publish_every)
        self.mode, self.rtf = p['mode'], p['rtf']
        self.paused = self.mode == 'lockstep'
        self.clock_every = max(1, int(round(1.0 / (p['clock_rate'] * p['dt']))))
        prefix = declare(self, 'tf_frame_prefix', '', 'prefix of the odom and base frames '
                         '(multi-robot), e.g. robot1/')
        self.odom_frame = prefix + declare(self, 'odom_frame_id', 'odom', 'odometry frame')
        self.base_frame = prefix + declare(self, 'base_frame_id', 'base_link', 'robot frame')
        self.world_frame = declare(self, 'world_frame_id', 'world', 'ground-truth frame')
        self.publish_tf = declare(self, 'enable_odom_tf', True, 'broadcast odom -> base on /tf')
        self.publish_clock = declare(self, 'publish_clock', True, 'publish /clock (one '
                                     'simulator per ROS graph should)')
        self.loop_priority = int(declare(self, 'loop_priority', 0, 'SCHED_FIFO priority of '
                                         'the realtime loop thread (1-99; needs CAP_SYS_NICE); '
                                         '0: normal scheduling'))
        self.pose_cov = self._diagonal('pose_covariance_diagonal', 1e-3)
        self.twist_cov = self._diagonal('twist_covariance_diagonal', 1e-3)

    def _diagonal(self, name: str, default: float) -> list[float]:
        values = declare(self, name, [default] * 6, 'covariance diagonal (x, y, z, rotX, rotY, '
                         'rotZ)')
        self._check(len(values) == 6 and all(v >= 0.0 for v in values),
                    f'{name} = {list(values)!r}: need 6 values >= 0')
        return [float(v) for v in values]

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        if not ok:
            raise config.ConfigError(message)

    def _make_interfaces(self) -> None:
        self._odom_msg = conv.odometry_message(self.odom_frame, self.base_frame, self.pose_cov,
                                               self.twist_cov)
        self._truth_msg = conv.odometry_message(self.world_frame, self.base_frame, [0.0] * 6,
                                                [0.0] * 6)
        self._tf_msg = TFMessage(transforms=[conv.transform_from_odometry(self._odom_msg)])
        self._pub_clock = self.create_publisher(Clock, '/clock', 10)
        self._pub_odom = self.create_publisher(Odometry, 'odom', 10)
        self._pub_truth = self.create_publisher(Odometry, 'ground_truth', 10)
        self._pub_joints = self.create_publisher(JointState, 'joint_states', 10)
        self._pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pub_state = self.create_publisher(RobotState, 'robot_state', 10)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        hw_topic = declare(self, 'hardware_joint_states_topic', '/robot_joint_states',
                           'JointStateTopicSystem state topic (sensor-data QoS); empty: off')
        self._pub_hw = (self.create_publisher(JointState, hw_topic, qos_profile_sensor_data)
                        if hw_topic else None)
        self.create_subscription(WheelCommand, 'wheel_commands', self._on_wheel_command, 10)
        cmd_topic = declare(self, 'joint_commands_topic', '/robot_joint_commands',
                            'JointStateTopicSystem command topic (effort by joint name)')
        self.create_subscription(JointState, cmd_topic, self._on_joint_command, 10)
        self.create_subscription(Float64MultiArray, 'commands', self._on_array_command, 10)
        self.create_service(Reset, 'reset', self._on_reset)
        self.create_service(SetPose, 'set_pose', self._on_set_pose)
        self.create_service(SetBool, 'pause', self._on_pause)
        self.create_service(Step, 'step', self._on_step)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    def start(self) -> None:
        """Start the simulation loop thread.

        A short GIL switch interval lets the loop thread take the interpreter back promptly
        after each sleep, and freezing the start-up objects keeps garbage collection short.
        """
        sys.setswitchinterval(2e-4)
        gc.freeze()
        m = self.sim.model
        self.get_logger().info(
            f'{m.kind} ({m.actuator.kind if hasattr(m, "actuator") else "no actuator"}), inputs '
            f'{", ".join(m.input_names)} [{m.input_unit}], dt = {self.sim.dt * 1e3:g} ms '
            f'{self.sim.method}, mode {self.mode}'
            + (f' x{self.rtf:g}' if self.mode == 'realtime' else ''))
        self._thread.start()

    def stop(self) -> None:
        """Stop and join the loop thread."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    # --- commands -------------------------------------------------------------------------
    def _warn_throttled(self, message: str) -> None:
        """Log ``message`` at most once per second per kind (the text before ' = ')."""
        key, now = message.split(' = ')[0], time.monotonic()
        if now - self._last_warned.get(key, -1e9) >= 1.0:
            self._last_warned[key] = now
            self.get_logger().warn(message)

    def _reject(self, message: str) -> None:
        self._counters['rejected_commands'] += 1
        self._warn_throttled(f'rejected {message}')

    def _accept(self, values: Any, names: Any, source: str, stamp_ns: int = 0) -> None:
        with self._lock:
            try:
                u = self.sim.parse_command(values, tuple(names), source)
            except (CommandError, ValueError, TypeError) as err:
                self._reject(str(err))
                return
            if stamp_ns and self.sim.time_ns - stamp_ns > self.sim.command_timeout_ns:
                self._reject(f'{source}: stamp {stamp_ns / 1e9:.3f} s is older than '
                             f'command_timeout at sim time {self.sim.time_ns / 1e9:.3f} s')
                return
            clipped = self.sim.hold(u)
        if clipped:
            self._counters['saturated_values'] += clipped
            self._warn_throttled(f'{source}: {clipped} value(s) saturated at the actuator limits')

    def _input_mode(self) -> int:
        kind = getattr(getattr(self.sim.model, 'actuator', None), 'kind', 'torque')
        return WheelCommand.VOLTAGE if kind == 'dc_motor' else WheelCommand.EFFORT

    def _on_wheel_command(self, msg: WheelCommand) -> None:
        expected = self._input_mode()
        if msg.mode != expected:
            names = {WheelCommand.EFFORT: 'EFFORT', WheelCommand.VOLTAGE: 'VOLTAGE'}
            self._reject(f'wheel_commands: mode = {msg.mode} ({names.get(msg.mode, "unknown")}) '
                         f'but this robot takes {names[expected]}')
            return
        self._accept(msg.values, msg.joint_names, 'wheel_commands.values',
                     conv.time_to_ns(msg.header.stamp))

    def _on_joint_command(self, msg: JointState) -> None:
        if msg.velocity and self.sim.accepts_velocity:
            with self._lock:
                try:
                    base = self.sim.velocity_target
                    target = self.sim.parse_command(
                        msg.velocity, tuple(msg.name), 'joint_command.velocity',
                        base if base is not None else np.zeros(len(self.sim.joint_names)))
                    self.sim.hold_velocity(target)
                except (CommandError, ValueError, TypeError) as err:
                    self._reject(str(err))
            return
        if not msg.effort:
            self._reject('joint command: no effort values' + (
                '' if self.sim.accepts_velocity else
                ' (velocity commands need velocity_servo_gain > 0)'))
            return
        self._accept(msg.effort, msg.name, 'joint_command.effort')

    def _on_array_command(self, msg: Float64MultiArray) -> None:
        self._accept(msg.data, (), 'commands.data')

    # --- services -------------------------------------------------------------------------
    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        with self._lock:
            self.sim.reset(reset_time=request.reset_time)
            self._publish_outputs(force=True)
            response.state = self._robot_state()
        response.success, response.message = True, 'reset to the initial state'
        return response

    def _on_set_pose(self, request: SetPose.Request,
                     response: SetPose.Response) -> SetPose.Response:
        q = request.pose.orientation
        p = request.pose.position
        norm = (q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) ** 0.5
        values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
        if not all(np.isfinite(values)) or norm < 1e-9:
            response.success, response.message = False, (
                f'set_pose: pose {values} must be finite with a non-zero quaternion')
            return response
        with self._lock:
            self.sim.teleport(p.x, p.y, conv.yaw_from_quaternion(q), request.zero_velocity)
            self._publish_outputs(force=True)
            response.state = self._robot_state()
        response.success, response.message = True, 'pose set'
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        with self._lock:
            self.paused = bool(request.data)
            self._rtf_window = (time.perf_counter(), self.sim.step_count)
        self._wake.set()
        response.success, response.message = True, 'paused' if self.paused else 'running'
        return response

    def _on_step(self, request: Step.Request, response: Step.Response) -> Step.Response:
        with self._lock:
            if not self.paused:
                response.success, response.message = False, 'step: pause the simulator first'
            else:
                for _ in range(request.steps):
                    if not self._advance():
                        break
                response.success = not self.sim.fault
                response.message = self.sim.fault or f'advanced {request.steps} steps'
            response.step = self.sim.step_count
            response.sim_time = conv.sim_time(self.sim.step_count, self.sim.dt_ns)
            response.state = self._robot_state()
        return response

    # --- loop -----------------------------------------------------------------------------
    def _advance(self) -> bool:
        """One step plus whatever publishing falls due; call with the lock held."""
        if not self.sim.step():
            if self.sim.fault and not self._fault_logged:
                self._fault_logged = True
                self.get_logger().error(f'integration stopped: {self.sim.fault}; call reset')
            return False
        self._fault_logged = False
        self._counters['steps'] += 1
        self._publish_outputs()
        return True

    def _raise_priority(self) -> None:
        """Run this (the loop) thread under SCHED_FIFO if asked, for prompt wake-ups."""
        if self.loop_priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.loop_priority))
        except (OSError, AttributeError) as err:
            self.get_logger().warn(f'loop_priority = {self.loop_priority}: not applied ({err})')

    def _run(self) -> None:
        self._raise_priority()
        while not self._stop.is_set():
            if self.paused or self.sim.fault:
                self._wake.wait(0.05)
                self._wake.clear()
                continue
            if self.mode == 'fast':
                with self._lock:
                    for _ in range(self.publish_every):
                        if self.paused or not self._advance():
                            break
                time.sleep(0)
                continue
            self._run_realtime()

    def _run_realtime(self) -> None:
        """Step on absolute wall deadlines t0 + k·dt/rtf (no drift) until paused or stopped."""
        period = self.sim.dt / self.rtf
        start, k = time.perf_counter(), 0
        while not (self._stop.is_set() or self.paused or self.sim.fault):
            k += 1
            deadline = start + k * period
            with self._lock:
                if self.paused:
                    break
                self._advance()
            now = time.perf_counter()
            if now > deadline + period:
                self._counters['step_overruns'] += 1
                if now > deadline + 100 * period:  # far behind (e.g. suspended): re-anchor
                    start, k = now, 0
                continue
            if deadline > now:
                time.sleep(deadline - now)

    # --- outputs --------------------------------------------------------------------------
    def _publish_outputs(self, force: bool = False) -> None:
        """Publish what falls due at this step; messages nobody subscribes to are not built."""
        step = self.sim.step_count
        if self.publish_clock and (force or step % self.clock_every == 0):
            self._pub_clock.publish(Clock(clock=conv.sim_time(step, self.sim.dt_ns)))
        if not force and step % self.publish_every:
            return
        sim, model = self.sim, self.sim.model
        stamp = conv.sim_time(step, sim.dt_ns)
        u = sim.applied_input()
        wheel_speeds = model.wheel_speeds(sim.x, u)
        if self._listened(self._pub_odom) or self.publish_tf:
            px, py, yaw = sim.odometry.pose()
            vx, vy, wz = sim.odometry.twist
            odom = conv.fill_odometry(self._odom_msg, stamp, (px, py, 0.0),
                                      yaw_quaternion(yaw), (vx, vy, 0.0), (0.0, 0.0, wz))
            self._pub_odom.publish(odom)
            if self.publish_tf:
                conv.fill_transform(self._tf_msg.transforms[0], odom)
                self._pub_tf.publish(self._tf_msg)
        hardware = self._pub_hw is not None and self._listened(self._pub_hw)
        if hardware or self._listened(self._pub_joints):
            joints = conv.joint_state(stamp, sim.joint_names, model.wheel_positions(sim.x),
                                      wheel_speeds, self._efforts(u))
            self._pub_joints.publish(joints)
            if hardware:
                self._pub_hw.publish(joints)
        if self._listened(self._pub_truth):
            self._pub_truth.publish(self._ground_truth(stamp, u))
        if self._listened(self._pub_state):
            self._pub_state.publish(self._robot_state())

    @staticmethod
    def _listened(publisher: Any) -> bool:
        return publisher.get_subscription_count() > 0

    def _efforts(self, u: np.ndarray) -> np.ndarray:
        torques = self.sim.model.wheel_torques(self.sim.x, u)
        return torques if torques.size else np.zeros(len(self.sim.joint_names))

    def _ground_truth(self, stamp: Any, u: np.ndarray) -> Odometry:
        model, x = self.sim.model, self.sim.x
        return conv.fill_odometry(self._truth_msg, stamp, *model.pose3d(x),
                                  *model.body_twist3d(x, u))

    def _robot_state(self) -> RobotState:
        sim, model = self.sim, self.sim.model
        x, u = sim.x, sim.applied_input()
        msg = RobotState()
        msg.header.stamp = conv.sim_time(sim.step_count, sim.dt_ns)
        msg.header.frame_id = self.world_frame
        msg.child_frame_id = self.base_frame
        msg.model_kind = model.kind
        msg.step = sim.step_count
        conv.set_pose(msg.pose, *model.pose3d(x))
        conv.set_twist(msg.twist, *model.body_twist3d(x, u))
        if np.all(np.isfinite(x)):
            dx = model.f(x, u)
            twist_rate = model.body_twist(dx, None) if 'v' in model.state_names else (0, 0, 0)
            msg.accel.linear.x, msg.accel.linear.y = float(twist_rate[0]), float(twist_rate[1])
            msg.accel.angular.z = float(twist_rate[2])
            msg.kinetic_energy = float(model.kinetic_energy(x, u))
            msg.dissipated_power = float(model.power(x, u)[1])
        msg.joint_names = list(sim.joint_names)
        msg.wheel_position = model.wheel_positions(x).tolist()
        msg.wheel_velocity = model.wheel_speeds(x, u).tolist()
        msg.wheel_effort = self._efforts(u).tolist()
        if self._input_mode() == WheelCommand.VOLTAGE:
            low, high = model.input_limits()
            msg.motor_voltage = np.clip(u, low, high).tolist()
            msg.motor_current = model.motor_currents(x, u).tolist()
        slip = model.wheel_slip(x) if np.all(np.isfinite(x)) else None
        if slip is not None:
            msg.slip_ratio, msg.slip_angle = slip[0], slip[1]
            msg.contact_force = [Vector3(x=fx, y=fy, z=fz) for fx, fy, fz in slip[2]]
        msg.state_names = list(model.state_names)
        msg.state = x.tolist()
        return msg

    def _publish_diagnostics(self) -> None:
        now = time.perf_counter()
        with self._lock:
            t0, s0 = self._rtf_window
            steps = self.sim.step_count - s0
            self._rtf_window = (now, self.sim.step_count)
            fault = self.sim.fault
        self._measured_rtf = steps * self.sim.dt / max(now - t0, 1e-9)
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: simulation',
                                  hardware_id=self.sim.model.kind)
        status.level = DiagnosticStatus.ERROR if fault else (
            DiagnosticStatus.WARN if self._counters['rejected_commands'] else DiagnosticStatus.OK)
        status.message = fault or ('paused' if self.paused else 'running')
        values = {'real_time_factor': f'{self._measured_rtf:.4f}',
                  'sim_time': f'{self.sim.time_ns / 1e9:.3f}', **{
                      k: str(v) for k, v in self._counters.items()}}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = conv.sim_time(self.sim.step_count, self.sim.dt_ns)
        self._pub_diag.publish(array)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run mr_dynamics simulator``."""
    run('simulator', SimulatorNode, args)
