# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Simulator node: integrates a robot model at a fixed step and publishes it to ROS."""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import gc
import math
import os
import sys
import threading
import time
from typing import Any, Callable, Iterator, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset, SetPose, Step
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool
from tf2_msgs.msg import TFMessage

from .cmd_vel_bridge_node import CmdVelBridge
from .sim_api import SimulationApi
from .. import bridge, config, pacing, snapshot, stability, urdf, wheel_tf
from ..node_params import SimulatorParams
from ..ros import cdr, conversions as conv
from ..ros.foxglove_view import FoxgloveServerError, FoxgloveView, PathTrail, ROBOT_CHANNELS, \
    SHARED_CHANNELS
from ..ros.offloop import MAX_QUEUED_BATCHES, OffloopPublisher
from ..ros.params import model_from_node, node_parameters
from ..ros.runner import run
from ..sensors import SensorSpec
from ..simulation import CommandError, Simulation
from ..throttle import Throttle

TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
CLOCK_IN_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
#: robot_description and /tf_static, as robot_state_publisher: the last message kept for late
#: subscribers.
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CHUNK_PAUSE = 1e-4  # [s] between the chunks of a long step: the other callbacks get the lock
FAST_SLICE = 0.005  # [s] of wall time stepped at a time in fast mode (services wait <= 2)
# Publish steps whose messages fast mode sends back to back, at most: readers woken by the first
# take the rest awake (a wake-up is most of a publish's cost, for publisher and reader alike).
# Each topic gets this many messages at once: well within the depth of 10 of a default reader.
FAST_BURST = 4
PATH_PERIOD_NS = 500_000_000  # [ns] of sim time between the path trail's poses (2 Hz)
PATH_POINTS = 1200  # poses the trail keeps (10 min at 2 Hz)
PATH_SPACING = 0.01  # [m] between the trail's poses, at least
#: [s, wall] between checks of the ROS graph (other /clock publishers, a node of the same
#: name): a graph query holds the interpreter for milliseconds in a large graph (a fleet).
GRAPH_CHECK_PERIOD = 5.0
#: [s, wall] the service thread waits for a request before looking again; stop() wakes it, so
#: it does not poll (each wake-up rebuilds the wait set in Python, holding the interpreter).
SERVICE_WAIT = 10.0


@dataclasses.dataclass
class RobotView:
    """
    One robot's part of the Foxglove view: the ``topics`` of its ROBOT_CHANNELS.

    ``publishers`` are those whose messages it shows; ``teleop`` is the DDS publisher of what
    clients send on ``cmd_vel_topic`` (made at the first message), ``shown`` the cmd_vel
    subscription held while a client watches it.
    """

    topics: list[str]
    publishers: list[Any]
    path_topic: str
    cmd_vel_topic: str
    trail: PathTrail
    teleop: Any = None
    shown: Any = None


class SimulatorNode(Node):
    """Fixed-step dynamics of one robot, with odometry, joint states, TF, clock and services."""

    #: Whether it adds and removes entities (simulation_interfaces SpawnEntity/DeleteEntity).
    spawns = False

    def __init__(self, args: list[str] | None = None, **node_options: Any) -> None:
        """``node_options`` go to rclpy's Node (e.g. ``context``, ``parameter_overrides``)."""
        super().__init__('simulator', automatically_declare_parameters_from_overrides=True,
                         **node_options)
        self._lock = pacing.WaitedLock()
        self._throttle = Throttle(1.0)
        self._fault_logged = False
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._clock_in_ns: int | None = None  # latest /clock received (following mode)
        self._stepping = False
        self._interrupt_steps = False
        self._graph_problem = ''
        self._graph_checked = -math.inf  # time.monotonic() of the last graph check
        self._read_parameters(args)
        self._counters = {'rejected_commands': 0, 'saturated_values': 0, 'step_overruns': 0,
                          'steps': 0, 'clock_reanchors': 0}
        #: robot_description and /tf_static: (publisher, the CDR it sent once).
        self._latched: list[tuple[Any, bytes]] = []
        self.view: FoxgloveView | None = None  # started once the interfaces and bridge exist
        #: Per robot name, its part of the view; publisher -> its channel's topic.
        self._robot_views: dict[str, RobotView] = {}
        self._view_topics: dict[Any, str] = {}
        #: Per publishing phase, the sim time [ns] its robots' next trail poses are due.
        self._path_due: dict[int, int] = {}
        self._make_interfaces()
        self.bridge = self._host_bridge(args) if self.params.cmd_vel_bridge else None
        if self.params.foxglove_port != 0:
            self._start_view()
        self._warned_external = False
        # In a fast slice: the messages made and not yet published, and how many publish steps
        # made them (None outside a slice: messages go out at once).
        self._held: list[tuple[Any, bytes]] | None = None
        #: In a fast slice: per publisher, whether DDS has a subscriber (None: ask each time).
        self._subscribed: dict[Any, bool] | None = None
        self._bursts = 0
        # With a SCHED_FIFO loop, real-time steps' messages go out from a publishing thread
        # without the interpreter lock: a send waiting on a consumer never delays a step.
        self._offloop: OffloopPublisher | None = None
        self._offloop_on = False
        self._dropped_reported = 0
        self._rtf_window = (time.perf_counter(), 0)
        self._measured_rtf = 0.0
        self._thread = threading.Thread(target=self._run, name='sim_loop', daemon=True)

    # --- set-up ---------------------------------------------------------------------------
    def _own_parameters(self, args: list[str] | None,
                        robot_prefixes: tuple[str, ...]) -> SimulatorParams:
        """Read the node's parameters; a hosted bridge's are accepted (and left to it)."""
        hosting = self.has_parameter('cmd_vel_bridge') and \
            self.get_parameter('cmd_vel_bridge').value is True
        return node_parameters(
            self, SimulatorParams, args,
            other_prefixes=robot_prefixes + (bridge.AXIS_PREFIXES if hosting else ()),
            others=bridge.BridgeParams.names() if hosting else ())

    def _read_parameters(self, args: list[str] | None) -> None:
        p = self.params = self._own_parameters(args, ('model.',))
        model, joints, self.robot_source = model_from_node(self, args, p.robot_file, p.joints)
        self.robot_kind = model.kind
        self._check_dt(model, p.dt, p.integrator, p.unstable_dt)
        self.publish_every = max(1, int(round(1.0 / (p.publish_rate * p.dt))))
        self.sim = Simulation(model, joints, p.dt, p.integrator, p.command_timeout,
                              tuple(p.initial_pose),
                              (p.velocity_servo_gain or None) if p.velocity_commands else 0.0,
                              odometry_every=self.publish_every,
                              timeout_behavior=p.timeout_behavior,
                              velocity_servo_time_constant=p.velocity_servo_time_constant,
                              speed_limit=stability.speed_bound(model),
                              sensors=SensorSpec(p.encoder_resolution, p.joint_velocity_noise,
                                                 tuple(p.odometry_twist_noise), p.sensor_seed))
        for rate in p.rates_above_the_step_rate():
            self.get_logger().warn(f'{rate}: above the step rate 1/dt = {1.0 / p.dt:g} Hz; '
                                   'published at every step')
        self.mode, self.rtf = p.mode, p.real_time_factor
        self.paused = self.mode == 'lockstep'
        self._set_clock_policy(p)
        self.odom_frame = p.tf_frame_prefix + p.odom_frame_id
        self.base_frame = p.tf_frame_prefix + p.base_frame_id
        self.world_frame = p.world_frame_id
        self.publish_tf = p.enable_odom_tf
        self.publish_clock = p.publish_clock
        self.following = not p.publish_clock and self.mode != 'lockstep'

    def _set_clock_policy(self, p: SimulatorParams) -> None:
        """
        Set when /clock goes out: each ``clock_publish_rate`` tick, capped in fast mode.

        In fast mode at most ``fast_clock_wall_rate`` times per wall second: at 50x real time
        a 1 kHz sim-time clock would be 50 kHz of messages, more than any subscriber (or the
        publisher) keeps up with; a time-source subscriber needs only the latest time.
        """
        self.clock_every = max(1, int(round(1.0 / (p.clock_publish_rate * p.dt))))
        capped = self.mode == 'fast' and p.fast_clock_wall_rate > 0.0
        self._clock_wall_period = 1.0 / p.fast_clock_wall_rate if capped else 0.0
        self._next_clock_wall = 0.0

    def _clock_due(self, step: int, force: bool) -> bool:
        """Whether /clock goes out at step ``step`` (always when ``force``; uncapped if paused)."""
        if force:
            return True
        if step % self.clock_every:
            return False
        if not self._clock_wall_period or self.paused:
            return True
        now = time.perf_counter()
        if now < self._next_clock_wall:
            return False
        self._next_clock_wall = now + self._clock_wall_period
        return True

    def _check_dt(self, model: Any, dt: float, method: str, policy: str) -> None:
        """
        Refuse (or, by choice, warn about) a step beyond the integrator's stiffness limit.

        The limit is the integrator's for this robot; warn about a step that only slowly
        amplifies oscillations.
        """
        stiff = stability.max_stable_dt(model, method, oscillatory=False)
        if dt > stiff:
            message = (f'dt = {dt:g}: beyond the {method} stability limit {stiff:.3g} s of this '
                       f'{model.kind} (the integration would diverge); use dt <= {stiff:.3g}')
            self._check(policy == 'warn', message + ' or set unstable_dt:=warn')
            self.get_logger().warn(message)
            return
        limit = stability.max_stable_dt(model, method)
        if dt > limit:
            self.get_logger().warn(
                f"dt = {dt:g}: {method} slowly amplifies this {model.kind}'s lightly damped "
                f'modes at high speed (stable below {limit:.3g} s); rk4 does not')

    @staticmethod
    def _check(ok: bool, message: str) -> None:
        if not ok:
            raise config.ConfigError(message)

    def _make_interfaces(self) -> None:
        p = self.params
        # The hot messages go out as CDR bytes made here (ros.cdr: several times cheaper than
        # building and serialising rclpy messages; test/ros/test_cdr.py proves them equal).
        self._clock_cdr = cdr.ClockEncoder()
        self._odom_cdr = cdr.OdometryEncoder(
            self.odom_frame, self.base_frame, conv.diagonal_covariance(p.pose_covariance_diagonal),
            conv.diagonal_covariance(p.twist_covariance_diagonal))
        self._truth_cdr = cdr.OdometryEncoder(self.world_frame, self.base_frame)
        self._joint_tf = self._robot_joints(self.sim, p.tf_frame_prefix, 'robot_description')
        self._pub_static = self._publish_static([self._joint_tf])
        self._tf_cdr = cdr.TFMessageEncoder(
            ([(self.odom_frame, self.base_frame)] if self.publish_tf else [])
            + (self._joint_tf.rotating_frames if p.publish_wheel_tf else []))
        self._joints_cdr = cdr.JointStateEncoder(self.sim.joint_names)
        self._state_cdr = cdr.RobotStateEncoder(self.world_frame, self.base_frame,
                                                self.sim.model.kind, self.sim.joint_names,
                                                self.sim.model.state_names)
        self._applied_cdr = cdr.WheelCommandEncoder(self._input_mode(), self.sim.command_names())
        self._pub_clock = self.create_publisher(Clock, '/clock', 10) if self.publish_clock \
            else None
        self._pub_odom = self.create_publisher(Odometry, 'odom', 10)
        self._pub_truth = self.create_publisher(Odometry, 'ground_truth', 10)
        self._pub_joints = self.create_publisher(JointState, 'joint_states', 10)
        self._pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pub_state = self.create_publisher(RobotState, 'robot_state', 10)
        self._pub_applied = self.create_publisher(WheelCommand, 'applied_commands', 100)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        hw_topic = p.hardware_joint_states_topic
        self._pub_hw = (self.create_publisher(JointState, hw_topic, qos_profile_sensor_data)
                        if hw_topic else None)
        self.create_subscription(WheelCommand, 'wheel_commands', self._on_wheel_command, 10)
        self.create_subscription(JointState, p.joint_commands_topic, self._on_joint_command, 10)
        self.create_subscription(Float64MultiArray, 'commands', self._on_array_command, 10)
        if self.following:
            self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_IN_QOS)
        self._make_services()
        self.sim_api = SimulationApi(self, self._service_node)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    def _robot_joints(self, sim: Simulation, prefix: str, topic: str
                      ) -> wheel_tf.JointTransforms:
        """
        Return the URDF joints of ``sim``'s robot, its links prefixed with ``prefix``.

        Its root link is ``prefix`` + base_frame_id, so that odom -> base frame reaches the
        wheels. With ``publish_robot_description`` the URDF goes out once on ``topic``, latched.
        """
        try:
            text = urdf.robot_urdf(sim.model, sim.joint_names, prefix, self.params.base_frame_id)
        except ValueError as err:
            raise config.ConfigError(f'base_frame_id = {self.params.base_frame_id!r}: cannot be '
                                     f'the root link of the robot_description: {err}') from None
        if self.params.publish_robot_description:
            publisher = self.create_publisher(String, topic, LATCHED_QOS)
            message = serialize_message(String(data=text))
            publisher.publish(message)
            self._latched.append((publisher, message))
        return wheel_tf.joint_transforms(text, sim.joint_names)

    def _publish_static(self, robots: Sequence[wheel_tf.JointTransforms],
                        publisher: Any = None) -> Any:
        """
        Publish the robots' fixed joints on /tf_static in one latched message; the publisher.

        Made at the first call (None when there is nothing to publish); a fleet whose robots
        change publishes the new set on it.
        """
        p = self.params
        frames = [pair for joints in robots for pair in joints.fixed_frames]
        if publisher is None:
            if not (p.publish_robot_description and frames):
                return None
            publisher = self.create_publisher(TFMessage, '/tf_static', LATCHED_QOS)
        transforms = [t for joints in robots for t in joints.fixed_transforms]
        message = cdr.TFMessageEncoder(frames).encode(self.sim.time_ns, transforms)
        publisher.publish(message)
        self._latched = [(pub, data) for pub, data in self._latched if pub is not publisher]
        self._latched.append((publisher, message))
        if self.view is not None:
            self._log_latched([publisher])
        return publisher

    def _host_bridge(self, args: list[str] | None) -> CmdVelBridge:
        """Make the cmd_vel bridge node of this process, ticked by the loop before each step."""
        hosted = CmdVelBridge(args, host=self, host_parameters=SimulatorParams.names(),
                              context=self.context, namespace=self.get_namespace())
        model = self.sim.model
        if hosted.get_name() == self.get_name():
            raise config.ConfigError(
                f'-r __node:={self.get_name()} renames both nodes of this process (the simulator '
                'and its hosted cmd_vel_bridge): rename the simulator alone with '
                f'-r simulator:__node:={self.get_name()}')
        if hosted.model.state_names != model.state_names or \
                hosted.model.params != model.params:
            raise config.ConfigError(
                f'cmd_vel_bridge: its robot ({hosted.model.kind}) is not the simulator robot '
                f'({model.kind}): a hosted bridge drives the simulated robot; give both nodes '
                'the same robot')
        if hosted.interface == 'velocity' and not self.sim.velocity_commands:
            raise config.ConfigError('cmd_vel_bridge.command_interface = velocity: this '
                                     'simulator takes no velocity commands '
                                     '(velocity_commands is false)')
        return hosted

    # --- the Foxglove view ----------------------------------------------------------------
    def _start_view(self) -> None:
        """
        Serve the Foxglove live view on ``foxglove_host:foxglove_port`` (sets :attr:`view`).

        Its channels are /tf, /tf_static and each robot's (:meth:`_add_robot_view`). A port
        that cannot be bound only warns: the simulator runs on without the view.
        """
        p = self.params
        self._cmd_vel_type = TwistStamped if self.bridge is not None and self.bridge.stamped \
            else Twist
        try:
            self.view = FoxgloveView(p.foxglove_host, p.foxglove_port,
                                     on_client_message=self._on_view_message, client_topics={},
                                     warn=self.get_logger().warning)
        except FoxgloveServerError as error:
            self.get_logger().warning(f'{error}: running without the Foxglove view '
                                      '(foxglove_port:=0 turns it off)')
            return
        shared = {'/tf': self._pub_tf, '/tf_static': self._pub_static}
        for root, type_name, latched in SHARED_CHANNELS:
            publisher = shared[root]
            if publisher is not None:
                self.view.add_channel(publisher.topic_name, type_name, latched)
                self._view_topics[publisher] = publisher.topic_name
        self._log_latched([self._pub_static])
        for name, relative, publishers, odom_frame in self._view_robots():
            self._add_robot_view(name, relative, publishers, odom_frame)
        self.get_logger().info(f'Foxglove live view on {self.view.url} (open it in Foxglove: '
                               'Open connection, Foxglove WebSocket)')

    def _view_robots(self) -> list[tuple[str, str, dict[str, Any], str]]:
        """
        Per robot: its name, topic prefix, publishers by root topic name, odom frame.

        The root names are those of ROBOT_CHANNELS; a robot without one of them (no
        robot_description) leaves it out.
        """
        publishers = {'/odom': self._pub_odom, '/ground_truth': self._pub_truth,
                      '/joint_states': self._pub_joints, '/robot_state': self._pub_state}
        publishers.update(('/robot_description', pub) for pub, _ in self._latched
                          if pub is not self._pub_static)
        return [(self.entities()[0], '', publishers, self.odom_frame)]

    def _add_robot_view(self, name: str, relative: str, publishers: dict[str, Any],
                        odom_frame: str) -> None:
        """
        Serve robot ``name``'s channels: its ``publishers``' topics, ``path`` and ``cmd_vel``.

        ``relative`` prefixes its path and cmd_vel topics ('' alone, ``NAME/`` in a fleet).
        Clients may publish cmd_vel of the type the bridge takes. Its robot_description is
        sent at once.
        """
        view = self.view
        robot = RobotView([], list(publishers.values()),
                          self.resolve_topic_name(relative + 'path'),
                          self.resolve_topic_name(relative + 'cmd_vel'),
                          PathTrail(PATH_POINTS, PATH_SPACING, odom_frame))
        for root, type_name, latched in ROBOT_CHANNELS:
            if root == '/path':
                topic = robot.path_topic
            elif root == '/cmd_vel':
                topic, type_name = robot.cmd_vel_topic, _type_name(self._cmd_vel_type)
            elif root in publishers:
                topic = self._view_topics[publishers[root]] = publishers[root].topic_name
            else:
                continue
            view.add_channel(topic, type_name, latched)
            robot.topics.append(topic)
        view.add_client_topic(robot.cmd_vel_topic, (_type_name(self._cmd_vel_type),))
        self._robot_views[name] = robot
        self._log_latched(robot.publishers)

    def _remove_robot_view(self, name: str) -> None:
        """Stop serving robot ``name``'s channels (lock held, before its publishers go)."""
        robot = self._robot_views.pop(name)
        self.view.remove_client_topic(robot.cmd_vel_topic)
        for topic in robot.topics:
            self.view.remove_channel(topic)
        for publisher in robot.publishers:
            self._view_topics.pop(publisher, None)
        if robot.teleop is not None:
            self.destroy_publisher(robot.teleop)
        if robot.shown is not None:
            self.destroy_subscription(robot.shown)
            robot.shown = None  # a callback still in flight shows nothing

    def _log_latched(self, publishers: Sequence[Any] | None = None) -> None:
        """Send the latched messages (of ``publishers``; default: all) that have channels."""
        for publisher, message in self._latched:
            topic = self._view_topics.get(publisher)
            if topic is not None and (publishers is None or publisher in publishers):
                self.view.log(topic, message, self.sim.time_ns)

    def _restart_view(self) -> None:
        """After the sim time went back: a new view session, the trails emptied, latched sent."""
        if self.view is None:
            return
        self.view.restart_session()
        for robot in self._robot_views.values():
            robot.trail.clear()
        self._path_due.clear()
        self._log_latched()

    def _on_view_message(self, topic: str, type_name: str, data: bytes) -> None:
        """
        Publish a Foxglove client's cmd_vel (Teleop) unchanged to DDS (server thread).

        Bytes that do not decode as the cmd_vel type, or a non-finite twist, are refused by
        field and value and dropped.
        """
        problem = _twist_problem(data, self._cmd_vel_type)
        if problem:
            self._warn_throttled(f'Foxglove {topic}: {problem}; message dropped')
            return
        with self._lock:  # robots may come and go meanwhile
            robot = next((r for r in self._robot_views.values() if r.cmd_vel_topic == topic),
                         None)
            if robot is None:
                return
            if robot.teleop is None:
                robot.teleop = self.create_publisher(self._cmd_vel_type, topic, 10)
            robot.teleop.publish(data)

    def _watch_cmd_vel(self) -> None:
        """Subscribe to each robot's cmd_vel while a view client watches it, and only then."""
        with self._lock:
            for robot in self._robot_views.values():
                watched = self.view.subscribed(robot.cmd_vel_topic)
                if watched and robot.shown is None:
                    robot.shown = self.create_subscription(
                        self._cmd_vel_type, robot.cmd_vel_topic,
                        functools.partial(self._on_cmd_vel_seen, robot), 10, raw=True)
                elif not watched and robot.shown is not None:
                    self.destroy_subscription(robot.shown)
                    robot.shown = None

    def _on_cmd_vel_seen(self, robot: RobotView, data: bytes) -> None:
        """Show the view what cmd_vel carries (what the bridge receives), at the sim time."""
        if robot.shown is not None:  # not removed since
            self.view.log(robot.cmd_vel_topic, data, self.sim.time_ns)

    def _log_messages(self, messages: list[tuple[Any, bytes]], t: int) -> None:
        """Hand the view the messages just published (the bytes made for DDS) at ``t`` [ns]."""
        view = self.view
        for publisher, data in messages:
            topic = self._view_topics.get(publisher)
            if topic is not None:
                view.log(topic, data, t)

    def _path_due_now(self, phase: int, t: int) -> bool:
        """Whether the trail poses of ``phase``'s robots are due at ``t`` [ns]; then the next."""
        if t < self._path_due.get(phase, t):
            return False
        self._path_due[phase] = t + PATH_PERIOD_NS
        return True

    def _log_path(self, robot: RobotView, t: int, sim: Simulation) -> None:
        """Add ``sim``'s odometry pose to ``robot``'s trail; send the trail to its subscribers."""
        robot.trail.add(t, *sim.odometry_pose3d())
        if self.view.watched and self.view.subscribed(robot.path_topic):
            self.view.log(robot.path_topic, robot.trail.cdr(t), t)

    @property
    def lock(self) -> pacing.WaitedLock:
        """Return the lock the loop holds while stepping (a hosted bridge takes it too)."""
        return self._lock

    def apply_input(self, u: Sequence[float]) -> None:
        """Hold a hosted bridge's input from this step on (lock held; a bad one refused)."""
        try:
            clipped = self.sim.hold(u)
        except CommandError as err:
            self.reject(f'cmd_vel bridge: {err}')
            return
        self._publish_applied()
        self.count_saturated(clipped)

    def apply_wheel_speeds(self, speeds: np.ndarray) -> None:
        """Servo the wheels to a hosted bridge's speeds [rad/s] (lock held; bad ones refused)."""
        try:
            self.sim.hold_velocity(speeds)
        except CommandError as err:
            self.reject(f'cmd_vel bridge: {err}')

    def companions(self) -> list[Node]:
        """Other nodes of this process, for the executor (a hosted bridge)."""
        return [self.bridge] if self.bridge is not None else []

    def _make_services(self) -> None:
        """
        Create the services on a node of their own, spun by a multi-threaded executor.

        The executor runs in its own thread: a long ``step`` call then never blocks commands,
        diagnostics, ``pause`` or shutdown (the main executor, rclpy's EventsExecutor, runs
        callbacks to completion).
        """
        self._service_node = rclpy.create_node(
            f'{self.get_name()}_services', namespace=self.get_namespace(),
            context=self.context, use_global_arguments=False)
        group = ReentrantCallbackGroup()
        for srv_type, name, callback in self._service_table():
            self._service_node.create_service(srv_type, name, callback, callback_group=group)
        self._service_executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self._service_executor.add_node(self._service_node)
        self._service_thread = threading.Thread(target=self._spin_services, name='services',
                                                daemon=True)

    def _service_table(self) -> list[tuple[Any, str, Any]]:
        """(type, name, callback) of the services."""
        return [(Reset, 'reset', self._on_reset), (SetPose, 'set_pose', self._on_set_pose),
                (SetBool, 'pause', self._on_pause), (Step, 'step', self._on_step)]

    def _spin_services(self) -> None:
        """Serve until stopped; a service callback that raises is logged, the others go on."""
        while not self._stop.is_set() and self.context.ok():
            try:
                self._service_executor.spin_once(timeout_sec=SERVICE_WAIT)
            except Exception as err:  # a bug in one callback must not end every service
                if self._stop.is_set() or not self.context.ok():
                    return
                self.get_logger().error(f'a service callback failed: {type(err).__name__}: '
                                        f'{err}')

    def start(self) -> None:
        """
        Start the simulation loop thread and the services.

        A short GIL switch interval lets the loop thread take the interpreter back promptly
        after each sleep, and freezing the start-up objects keeps garbage collection short.
        """
        sys.setswitchinterval(2e-4)
        gc.freeze()
        self.get_logger().info(self._start_line())
        self._thread.start()
        self._service_thread.start()

    def _start_line(self) -> str:
        """Return the start-up log line: robot, parameters in force, inputs, step and mode."""
        m = self.sim.model
        inputs = ', '.join(f'{name} [{unit}]'
                           for name, unit in zip(m.input_names, m.input_units))
        changed = ', '.join(config.non_defaults(m.params)) or 'none'
        return (f'{m.kind} from {self.robot_source}; parameters that differ from the {m.kind} '
                f'defaults: {changed}; inputs {inputs}; dt = {self.sim.dt * 1e3:g} ms '
                f'{self.sim.method}, mode {self.mode}'
                + (f' x{self.rtf:g}' if self.mode == 'realtime' else '')
                + ('; following /clock' if self.following else ''))

    def stop(self) -> None:
        """Stop and join the loop and service threads."""
        self._stop.set()
        self._wake.set()
        self._service_executor.wake()
        for thread in (self._thread, self._service_thread):
            if thread.is_alive():
                thread.join(timeout=2.0)
        if self._offloop is not None:
            self._offloop.close()
        if self.view is not None:
            self.view.close()
        self._service_executor.shutdown()
        if getattr(self, 'sim_api', None) is not None:
            self.sim_api.destroy()
        self._service_node.destroy_node()

    # --- commands -------------------------------------------------------------------------
    def _warn_throttled(self, message: str) -> None:
        """Log ``message`` at most once per second per field (the text before ' = ')."""
        if self._throttle.allow(message):
            self.get_logger().warn(message)

    def reject(self, message: str) -> None:
        """Count a rejected command and log why (at most once a second per text)."""
        self._counters['rejected_commands'] += 1
        self._warn_throttled(f'rejected {message}')

    def count_saturated(self, count: int) -> None:
        """Count ``count`` command values saturated at the actuator limits."""
        self._counters['saturated_values'] += count

    def _accept(self, values: Any, names: Any, source: str, stamp_ns: int = 0) -> None:
        with self._lock:
            try:
                u = self.sim.parse_command(values, tuple(names), source)
            except (CommandError, ValueError, TypeError) as err:
                self.reject(str(err))
                return
            if stamp_ns and self.sim.time_ns - stamp_ns > self.sim.command_timeout_ns:
                self.reject(f'{source}: stamp {stamp_ns / 1e9:.3f} s is older than '
                            f'command_timeout at sim time {self.sim.time_ns / 1e9:.3f} s')
                return
            clipped = self.sim.hold(u)
            self._publish_applied()
        if clipped:
            self.count_saturated(clipped)
            self._warn_throttled(f'{source}: {clipped} value(s) saturated at the actuator limits')

    def _publish_applied(self) -> None:
        """
        Publish the command just held, stamped with the sim time of the first step it acts on.

        The input history of a run, exactly as the steps saw it (saturated): replayed into a
        lockstep simulator it reproduces the run bit for bit.
        """
        if self._listened(self._pub_applied):
            self._emit([(self._pub_applied, self._applied_cdr.encode(
                self.sim.time_ns, self.sim.command.tolist()))])

    def _input_mode(self) -> int:
        return WheelCommand.VOLTAGE if self.sim.model.actuator_kind == 'dc_motor' \
            else WheelCommand.EFFORT

    def _on_wheel_command(self, msg: WheelCommand) -> None:
        if self.mode == 'fast' and not self._warned_external:
            self._warned_external = True
            self.get_logger().warn(
                'wheel_commands arrive over DDS in fast mode: a controller in another process '
                'lags the steps, so its commands act at whatever sim time is current; host the '
                'bridge here (-p cmd_vel_bridge:=true) for commands synchronous with the steps')
        expected = self._input_mode()
        if msg.mode != expected:
            names = {WheelCommand.EFFORT: 'EFFORT', WheelCommand.VOLTAGE: 'VOLTAGE'}
            self.reject(f'wheel_commands: mode = {msg.mode} ({names.get(msg.mode, "unknown")}) '
                        f'but this robot takes {names[expected]}')
            return
        self._accept(msg.values, msg.joint_names, 'wheel_commands.values',
                     conv.time_to_ns(msg.header.stamp))

    def _on_joint_command(self, msg: JointState) -> None:
        if msg.velocity and self.sim.velocity_commands:
            with self._lock:
                try:
                    base = self.sim.velocity_target
                    target = self.sim.parse_command(
                        msg.velocity, tuple(msg.name), 'joint_command.velocity',
                        base if base is not None else np.zeros(len(self.sim.joint_names)))
                    self.sim.hold_velocity(target)
                except (CommandError, ValueError, TypeError) as err:
                    self.reject(str(err))
            return
        if not msg.effort:
            self.reject('joint command: no effort values' + (
                '' if self.sim.velocity_commands else
                f' (this {self.sim.model.kind} takes no velocity commands)'))
            return
        self._accept(msg.effort, msg.name, 'joint_command.effort')

    def _on_array_command(self, msg: Float64MultiArray) -> None:
        self._accept(msg.data, (), 'commands.data')

    def _on_clock(self, msg: Clock) -> None:
        self._clock_in_ns = conv.time_to_ns(msg.clock)
        self._wake.set()

    # --- services -------------------------------------------------------------------------
    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        with self._lock:
            self.reset_simulation(reset_state=True, reset_time=request.reset_time)
            response.state = self._robot_state()
        response.success, response.message = True, 'reset to the initial state' + (
            ' (time kept: it follows /clock)' if request.reset_time and self.following else '')
        return response

    def reset_simulation(self, reset_state: bool, reset_time: bool) -> None:
        """Back to the initial state and/or to sim time 0 (time kept when following /clock)."""
        with self._lock:
            if reset_state:
                self.sim.reset(reset_time=reset_time and not self.following)
                self._fault_logged = False  # a fault at the next step is a new one
            elif reset_time and not self.following:
                self.sim.anchor(0)
            self._restart_view()
            self._publish_outputs(force=True)

    @staticmethod
    def _pose_problem(request: SetPose.Request, model: Any) -> str:
        """Why ``request`` cannot teleport ``model`` ('' if it can), for the set_pose service."""
        problem = SimulatorNode._planar_pose_problem(request.pose, model)
        return f'set_pose: {problem}' if problem else ''

    @staticmethod
    def _planar_pose_problem(pose: Any, model: Any) -> str:
        """Why ``pose`` (geometry_msgs/Pose) cannot teleport ``model`` ('' if it can)."""
        q = pose.orientation
        p = pose.position
        norm = (q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) ** 0.5
        values = [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
        roll, pitch = conv.roll_pitch_from_quaternion(q) if norm > 0.0 else (0.0, 0.0)
        if not all(np.isfinite(values)) or norm < 1e-9:
            return f'pose {values} must be finite with a non-zero quaternion'
        if abs(p.z) > 1e-9 or max(abs(roll), abs(pitch)) > 1e-9:
            lean = '' if model.planar else ' (a lean is kept as it is)'
            return (f'position.z = {p.z:g}, roll = {roll:g}, pitch = {pitch:g}: must '
                    f'be 0: it moves the {model.kind} on the ground plane (x, y, yaw){lean}')
        return ''

    def _on_set_pose(self, request: SetPose.Request,
                     response: SetPose.Response) -> SetPose.Response:
        with self._lock:  # the state returned is the one the pose was set to
            problem = self.teleport(request.pose, request.zero_velocity)
            if problem:
                response.success, response.message = False, problem
                return response
            response.state = self._robot_state()
        response.success, response.message = True, 'pose set'
        return response

    def teleport(self, pose: Any, zero_velocity: bool) -> str:
        """Move the robot to ``pose`` (geometry_msgs/Pose); why not ('' when done: set_pose)."""
        problem = self._planar_pose_problem(pose, self.sim.model)
        if problem:
            return f'set_pose: {problem}'
        with self._lock:
            self.sim.teleport(pose.position.x, pose.position.y,
                              conv.yaw_from_quaternion(pose.orientation), zero_velocity)
            self._publish_outputs(force=True)
        return ''

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.set_paused(bool(request.data))
        response.success, response.message = True, 'paused' if self.paused else 'running'
        return response

    def set_paused(self, paused: bool) -> None:
        """Pause (interrupting a running step call) or run the loop."""
        with self._lock:
            self._interrupt_steps = self._stepping
            self.paused = paused
            if paused:
                self._offloop_on = False  # the loop leaves real time before its next step
            self._rtf_window = (time.perf_counter(), self._counters['steps'])
            if self.paused and self.publish_clock:
                self._send([(self._pub_clock, self._clock_cdr.encode(self.sim.time_ns))])
        self._wake.set()
        if paused:
            self._drain_offloop()  # the last steps' messages are out before the reply

    def _on_step(self, request: Step.Request, response: Step.Response) -> Step.Response:
        done, refused, fault = self.run_steps(request.steps)
        with self._lock:
            response.message = refused or fault or (
                f'advanced {done} steps' if done == request.steps else
                f'step: interrupted after {done} of {request.steps} steps')
            response.success = not (refused or fault) and done == request.steps
            response.step = self.sim.step_count
            response.sim_time = conv.stamp(self.sim.time_ns)
            response.state = self._robot_state()
        return response

    def run_steps(self, steps: int, progress: Callable[[int], bool] | None = None,
                  chunk: int = pacing.STEP_CHUNK,
                  refusal: Callable[[int, bool, bool], str] = pacing.step_request_error
                  ) -> tuple[int, str, str]:
        """
        Advance ``steps`` while paused: (steps done, why refused, the fault that stopped them).

        ``refusal(steps, paused, busy)`` says, in the caller's words, why the request is
        refused ('' to take it). ``progress(done)`` is called after every ``chunk`` steps and
        at the end; it returns False to stop early. A pause interrupts (fewer steps done).
        """
        with self._lock:
            refused = refusal(steps, self.paused, self._stepping)
            self._stepping = self._stepping or not refused
            self._interrupt_steps = False
        if refused:
            return 0, refused, ''
        done = self._step_in_chunks(steps, progress, chunk)
        with self._lock:
            self._stepping = False
            return done, '', self.sim.fault

    def _step_in_chunks(self, steps: int, progress: Callable[[int], bool] | None,
                        chunk: int) -> int:
        """
        Advance up to ``steps``, releasing the lock every ``chunk`` steps.

        Other callbacks run in between. Stops on a fault, on shutdown, when ``pause`` is
        called or when ``progress`` returns False.
        """
        done = 0
        while done < steps:
            with self._lock:
                if self._interrupt_steps or self._stop.is_set():
                    break
                for _ in range(min(chunk, steps - done)):
                    if not self._advance():
                        return done
                    done += 1
            if progress is not None and not progress(done):
                break
            # A lock is not fair: without a pause this thread takes it straight back, and the
            # callbacks waiting for it (diagnostics, commands, pause) can starve under load.
            time.sleep(CHUNK_PAUSE)
        return done

    # --- loop -----------------------------------------------------------------------------
    def _advance(self) -> bool:
        """One step plus whatever publishing falls due; call with the lock held."""
        if self.bridge is not None:
            self.bridge.tick(self.sim.time_ns, self.sim.x,
                             self.sim.step_count % self.publish_every == 0)
        if not self.sim.step():
            self._report_stop()
            return False
        self._fault_logged = False
        self._counters['steps'] += 1
        self._publish_outputs()
        return True

    def _report_stop(self) -> None:
        """Log a step's fault once, with /clock at the time it stopped (a capped one may lag)."""
        if self.sim.fault and not self._fault_logged:
            self._fault_logged = True
            self.get_logger().error(f'integration stopped: {self.sim.fault}; call reset')
            if self.publish_clock:
                self._send([(self._pub_clock, self._clock_cdr.encode(self.sim.time_ns))])

    def _advance_until(self, end: float) -> None:
        """:meth:`_advance` until ``end`` (``time.perf_counter()`` [s]) or a fault."""
        while self._advance() and time.perf_counter() < end:
            pass

    def _fast_steps(self, end: float) -> None:
        """
        Step until ``end`` (``time.perf_counter()`` [s]) or a fault; call with the lock held.

        The steps of :meth:`_advance`, in a tight loop between the steps that publish (a hosted
        bridge ticks every step: then one :meth:`_advance` at a time). A pause takes the lock,
        so none comes in between.
        """
        if self.bridge is not None:
            self._advance_until(end)
            return
        sim, step, clock = self.sim, self.sim.step, time.perf_counter
        every, publish_clock = self.publish_every, self.publish_clock
        done = 0
        try:
            while True:
                if not step():  # after a good step in this slice, a new fault is logged
                    self._fault_logged = self._fault_logged and not done
                    self._report_stop()
                    return
                done += 1
                count = sim.step_count
                outputs = not count % every
                clock_due = publish_clock and self._clock_due(count, False)
                if outputs or clock_due:
                    self._publish_step(clock_due, outputs)
                if clock() >= end:
                    self._fault_logged = False
                    return
        finally:
            self._counters['steps'] += done

    def _raise_priority(self) -> None:
        """
        Run this (the loop) thread under SCHED_FIFO if asked, for prompt wake-ups.

        Such a loop preempts every other thread of its core, also a consumer's thread holding
        a lock a send needs; so its real-time steps' messages are published off the loop (the
        publishing thread is started first, under normal scheduling). Measured: without
        SCHED_FIFO the publishing thread gains nothing (README, benchmarks).
        """
        priority = self.params.loop_priority
        if priority <= 0:
            return
        publisher = OffloopPublisher(self.get_logger().error)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (OSError, AttributeError) as err:
            publisher.close()
            self.get_logger().warn(f'loop_priority = {priority}: not applied ({err})')
            return
        self._offloop = publisher

    def _run(self) -> None:
        self._raise_priority()
        if self.following:
            self.get_logger().info('publish_clock is false: waiting for /clock and following it')
        while not self._stop.is_set():
            if self.paused or self.sim.fault:
                self._wake.wait(0.05)
                self._wake.clear()
            elif self.following:
                self._follow_clock()
            elif self.mode == 'fast':
                self._run_fast_slice()
            else:
                self._run_realtime()

    def _run_fast_slice(self) -> None:
        """
        Step as fast as possible for ``FAST_SLICE`` of wall time, then let a waiting thread in.

        Each hand-over of the interpreter to another thread costs far more than a step, so
        the services wait at most one slice (two, if they came in as it ended); with none
        waiting the next slice follows at once. The slice's messages go out in order, in bursts
        of at most ``FAST_BURST`` publish steps (a /clock ends one), and all of them before
        the slice ends: before a service, a pause or a fault report sees the state.
        """
        end = time.perf_counter() + FAST_SLICE
        with self._lock:
            self._held, self._subscribed = [], {}
            try:
                if not self.paused:
                    self._fast_steps(end)
            finally:
                self._release_held()
                self._held = self._subscribed = None
        if self._lock.waited:  # a command, a service or the diagnostics: let it in
            time.sleep(0)

    def _follow_clock(self) -> None:
        """Step up to the latest /clock received (never past it); wait when none comes."""
        self._wake.wait(0.1)
        self._wake.clear()
        clock_ns = self._clock_in_ns
        if clock_ns is None:
            return
        with self._lock:
            started = self.sim.time_ns if self._counters['clock_reanchors'] else None
            plan = pacing.follow(clock_ns, started, self.sim.dt_ns, max_lag_ns=1_000_000_000)
            if plan.anchor_ns is not None:
                self._counters['clock_reanchors'] += 1
                self.sim.anchor(plan.anchor_ns)
                self.get_logger().info(f'timeline set to /clock {plan.anchor_ns / 1e9:.3f} s '
                                       f'({plan.reason})')
            for _ in range(plan.steps):
                if self.paused or not self._advance():
                    break

    def _run_realtime(self) -> None:
        """
        Step on absolute wall deadlines t0 + k·dt/rtf (no drift) until paused or stopped.

        The steps' messages are published by the off-loop publisher meanwhile; all of them are
        out before this returns.
        """
        pacer = pacing.RealtimePacer(self.sim.dt / self.rtf, time.perf_counter())
        self._offloop_on = self._offloop is not None
        try:
            while not (self._stop.is_set() or self.paused or self.sim.fault):
                deadline = pacer.next_deadline()
                with self._lock:
                    if self.paused:
                        break
                    self._advance()
                overruns = pacer.overruns
                pause = pacer.sleep_after(deadline, time.perf_counter())
                self._counters['step_overruns'] += pacer.overruns - overruns
                if pause > 0.0:
                    time.sleep(pause)
        finally:
            self._offloop_on = False
            self._drain_offloop()

    # --- outputs --------------------------------------------------------------------------
    def _publish_outputs(self, force: bool = False) -> None:
        """
        Publish what falls due at this step; messages nobody subscribes to are not built.

        The step's messages are built first, then published back to back (held for a burst in
        a fast slice): a reader still awake from the first takes the next without a wake-up.
        """
        step = self.sim.step_count
        clock = self.publish_clock and self._clock_due(step, force)
        outputs = force or not step % self.publish_every
        if clock or outputs:
            self._publish_step(clock, outputs)

    def _publish_step(self, clock: bool, outputs: bool) -> None:
        """Publish /clock and (or) the outputs at this step, and show them in the view."""
        t = self.sim.time_ns
        messages = [(self._pub_clock, self._clock_cdr.encode(t))] if clock else []
        if outputs:
            messages += self._output_messages()
        if messages:
            self._send(messages, publish_step=outputs, release=clock)
        if self.view is not None:
            self._log_view(messages, t)

    def _log_view(self, messages: list[tuple[Any, bytes]], t: int) -> None:
        """Hand the view this step's messages (if a client watches), the trail and the time."""
        if self.view.watched:
            self._log_messages(messages, t)
        if self._path_due_now(0, t):
            for robot in self._robot_views.values():  # the one robot
                self._log_path(robot, t, self.sim)
        self.view.broadcast_time(t)

    def _send(self, messages: list[tuple[Any, bytes]], publish_step: bool = False,
              release: bool = True) -> None:
        """
        Publish ``(publisher, CDR bytes)`` pairs now, or hold them during a fast slice.

        Held messages go out, in order, with a ``release`` (a /clock: it leaves when it is
        due, and never ahead of the outputs made before it) or once ``FAST_BURST`` publish
        steps' worth are held.
        """
        held = self._held
        if held is None:
            self._emit(messages)
            return
        held += messages
        self._bursts += publish_step
        if release or self._bursts >= FAST_BURST:
            self._release_held()

    def _emit(self, messages: list[tuple[Any, bytes]]) -> None:
        """
        Publish ``(publisher, CDR bytes)`` pairs in order: off the loop in real time.

        Out of real time they go out at once, after whatever the publishing thread still holds,
        so that no message overtakes an earlier one.
        """
        if self._offloop is not None:
            if self._offloop_on:
                self._offloop.submit(messages)
                return
            self._drain_offloop()
        for publisher, data in messages:
            publisher.publish(data)

    @property
    def offloop_publisher(self) -> OffloopPublisher | None:
        """Return the thread publishing real-time steps' messages (``loop_priority`` > 0)."""
        return self._offloop

    def _drain_offloop(self) -> None:
        """Wait until the messages handed to the publishing thread are out (if it runs)."""
        if self._offloop is not None and not self._offloop.drain():
            self._warn_throttled('the publishing thread = still sending after 5 s (a consumer '
                                 'holding the sends back?); going on')

    def _release_held(self) -> None:
        """Publish the held messages back to back, in order (holding goes on, with none)."""
        held, self._held, self._bursts = self._held or [], [], 0
        for publisher, data in held:
            publisher.publish(data)

    def _output_messages(self) -> list[tuple[Any, bytes]]:
        """Return (publisher, CDR) of the odometry, TF, joints, truth and state someone takes."""
        sim = self.sim
        model, t = sim.model, sim.time_ns
        u = sim.applied_input()
        out = []
        if self._wanted(self._pub_odom) or self.publish_tf:
            vx, vy, wz = sim.odometry_twist
            pose = sim.odometry_pose3d()
            odom = self._odom_cdr.encode(t, *pose, (vx, vy, 0.0), (0.0, 0.0, wz))
            out.append((self._pub_odom, odom))
        if self.publish_tf or self.params.publish_wheel_tf:  # decided apart from odom's gate
            frames = [pose] if self.publish_tf else []
            out.append((self._pub_tf, self._tf_cdr.encode(t, frames + self._wheel_poses())))
        hardware = self._pub_hw is not None and self._listened(self._pub_hw)
        efforts = None
        if hardware or self._wanted(self._pub_joints):
            efforts = snapshot.wheel_efforts(sim, u)
            joints = self._joints_cdr.encode(t, sim.joint_positions.tolist(),
                                             sim.joint_velocities.tolist(), efforts)
            out.append((self._pub_joints, joints))
            if hardware:
                out.append((self._pub_hw, joints))
        if self._wanted(self._pub_truth):
            out.append((self._pub_truth, self._truth_cdr.encode(
                t, *model.pose3d(sim.x), *model.body_twist3d(sim.x, u))))
        if self._wanted(self._pub_state):
            out.append((self._pub_state,
                        self._state_cdr.encode(snapshot.take(sim, u, efforts))))
        return out

    def _wheel_poses(self) -> list[wheel_tf.Transform]:
        """Return the wheel and steering links at the joint_states positions (publish_wheel_tf)."""
        if not self.params.publish_wheel_tf:
            return []
        return self._joint_tf.rotating_transforms(self.sim.joint_positions.tolist())

    def _listened(self, publisher: Any) -> bool:
        """
        Whether DDS has a subscriber to ``publisher``'s topic.

        Asked once per fast slice (a call takes 0.6 µs, and fast mode builds 5000 messages a
        second): a subscriber that comes or goes is seen at the next slice, 5 ms later.
        """
        known = self._subscribed
        if known is None:
            return publisher.get_subscription_count() > 0
        if publisher not in known:
            known[publisher] = publisher.get_subscription_count() > 0
        return known[publisher]

    def _wanted(self, publisher: Any) -> bool:
        """Whether DDS or the Foxglove view has a subscriber to ``publisher``'s topic."""
        if self._listened(publisher):
            return True
        view = self.view
        return view is not None and view.watched and view.subscribed(self._view_topics[publisher])

    # --- entities (simulation_interfaces; sim_api.ApiSimulator) ----------------------------
    def entities(self) -> list[str]:
        """Return the entity names: the robot, named after the namespace (or the node)."""
        return [self.get_namespace().strip('/') or self.get_name()]

    def _entity(self, name: str) -> Simulation:
        """Return the Simulation of entity ``name``, to read; KeyError if there is none."""
        if name not in self.entities():
            raise KeyError(name)
        return self.sim

    @contextlib.contextmanager
    def _changing_entity(self, name: str) -> Iterator[Simulation]:
        """Yield the Simulation of entity ``name`` for a change; publish its outputs after it."""
        yield self._entity(name)
        self._publish_outputs(force=True)

    def entity_ground_truth(self, name: str) -> tuple[int, Any, Any]:
        """Return (sim time [ns], model.pose3d, model.body_twist3d) of entity ``name`` now."""
        with self._lock:
            sim = self._entity(name)
            return (sim.time_ns, sim.model.pose3d(sim.x),
                    sim.model.body_twist3d(sim.x, sim.applied_input()))

    def set_entity_state(self, name: str, pose: Any, twist: tuple[float, float, float]) -> str:
        """
        Move entity ``name`` to planar ``pose`` with body ``twist`` (vx, vy, wz); why not.

        '' when done; ValueError naming a twist component the kind cannot have.
        """
        with self._lock:
            problem = self._planar_pose_problem(pose, self._entity(name).model)
            if not problem:
                with self._changing_entity(name) as sim:
                    self._place(sim, pose, twist)
            return problem

    @staticmethod
    def _place(sim: Simulation, pose: Any, twist: tuple[float, float, float]) -> None:
        """
        Put ``sim``'s robot at planar ``pose`` moving with body ``twist``; odometry from there.

        The model's ``with_twist`` sets the velocity states; its ValueError changes nothing.
        """
        model = sim.model
        px, py, yaw = pose.position.x, pose.position.y, conv.yaw_from_quaternion(pose.orientation)
        sim.x = model.with_twist(model.with_pose(sim.x, px, py, yaw), twist)
        sim.teleport(px, py, yaw, zero_velocity=False)

    def _robot_state(self) -> RobotState:
        return conv.robot_state(snapshot.take(self.sim), self.world_frame, self.base_frame)

    # --- diagnostics ----------------------------------------------------------------------
    def _check_graph(self) -> str:
        """
        Another /clock publisher, or another node of this name: '' if neither.

        Looked up every GRAPH_CHECK_PERIOD; the last finding is returned in between.
        """
        now = time.monotonic()
        if now - self._graph_checked < GRAPH_CHECK_PERIOD:
            return self._graph_problem
        self._graph_checked = now
        problems = []
        clocks = self.count_publishers('/clock') - (1 if self.publish_clock else 0)
        if self.publish_clock and clocks > 0:
            problems.append(f'{clocks} other /clock publisher(s): two simulators publish '
                            'clocks (set publish_clock:=false on all but one)')
        me = (self.get_name(), self.get_namespace())
        if self.get_node_names_and_namespaces().count(me) > 1:
            problems.append(f'another node is called {self.get_fully_qualified_name()} '
                            '(two simulators in one namespace?)')
        problem = '; '.join(problems)
        if problem and problem != self._graph_problem:
            self.get_logger().error(problem)
        self._graph_problem = problem
        return problem

    def _report_dropped_outputs(self) -> int:
        """Warn of the steps' outputs the off-loop publisher dropped since the last call."""
        total = self._offloop.dropped if self._offloop is not None else 0
        new = total - self._dropped_reported
        if new:
            self.get_logger().warn(
                f'the outputs of {new} steps were dropped: the publishing thread fell more than '
                f'{MAX_QUEUED_BATCHES} steps behind (a consumer holding the sends back, or more '
                'messages than one thread sends in real time)')
        self._dropped_reported = total
        return new

    def _publish_diagnostics(self) -> None:
        if self.view is not None:
            self._watch_cmd_vel()
        now = time.perf_counter()
        with self._lock:
            t0, s0 = self._rtf_window
            steps = self._counters['steps'] - s0
            self._rtf_window = (now, self._counters['steps'])
            fault = self.sim.fault
        graph = self._check_graph()
        dropped = self._report_dropped_outputs()
        self._measured_rtf = steps * self.sim.dt / max(now - t0, 1e-9)
        status = DiagnosticStatus(name=f'{self.get_fully_qualified_name()}: simulation',
                                  hardware_id=self.robot_kind)
        status.level = DiagnosticStatus.ERROR if fault or graph else (
            DiagnosticStatus.WARN if self._counters['rejected_commands'] or dropped
            else DiagnosticStatus.OK)
        status.message = fault or graph or ('paused' if self.paused else 'running')
        values = {'real_time_factor': f'{self._measured_rtf:.4f}',
                  'sim_time': f'{self.sim.time_ns / 1e9:.3f}',
                  'outputs_dropped': str(self._dropped_reported), **{
                      k: str(v) for k, v in self._counters.items()}}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = conv.stamp(self.sim.time_ns)
        self._emit([(self._pub_diag, serialize_message(array))])


def _twist_problem(data: bytes, kind: Any) -> str:
    """Why CDR ``data`` is not a finite Twist/TwistStamped of type ``kind`` ('' if it is)."""
    try:
        message = deserialize_message(data, kind)
    except Exception as error:  # rclpy raises several types for malformed CDR
        return f'{len(data)} bytes do not decode as {_type_name(kind)} ({error})'
    twist = message.twist if kind is TwistStamped else message
    for part in ('linear', 'angular'):
        for axis in 'xyz':
            value = getattr(getattr(twist, part), axis)
            if not math.isfinite(value):
                return f'{part}.{axis} = {value!r}: not finite'
    return ''


def _type_name(message_type: Any) -> str:
    """Return ``pkg/msg/Name`` of an rclpy message class."""
    return f'{message_type.__module__.split(".")[0]}/msg/{message_type.__name__}'


def make_simulator(args: list[str] | None = None) -> SimulatorNode:
    """Make the simulator of one robot, or of a fleet when ``fleet_file`` is given."""
    probe = rclpy.create_node('simulator', automatically_declare_parameters_from_overrides=True)
    fleet_file = probe.get_parameter('fleet_file').value if probe.has_parameter('fleet_file') \
        else ''
    probe.destroy_node()
    if fleet_file:
        from .fleet_node import FleetNode
        return FleetNode(args)
    return SimulatorNode(args)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run mr_dynamics simulator``."""
    run('simulator', make_simulator, args)
