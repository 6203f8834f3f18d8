# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fleet simulator: the robots of a fleet file in one process, on one clock (``fleet_file``)."""

from __future__ import annotations

import collections
import math
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from mr_dynamics_msgs.msg import RobotState, WheelCommand
from mr_dynamics_msgs.srv import Reset, SetPose, Step
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool
from tf2_msgs.msg import TFMessage

from .cmd_vel_bridge_node import ABSURD
from .simulator_node import SimulatorNode, TF_QOS
from .. import bridge, fleet, fleet_control, snapshot
from ..control import AXES, reachable_velocity
from ..node_params import SimulatorParams
from ..ros import cdr, conversions as conv
from ..sensors import SensorSpec
from ..simulation import CommandError

#: Subscriber counts are read this often [s, wall time]: a fleet has hundreds of publishers.
LISTENERS_PERIOD = 0.25
#: Simulator parameters that describe one robot: a fleet file gives them per robot.
PER_ROBOT = ('robot_file', 'joints', 'initial_pose', 'tf_frame_prefix')


class FleetNode(SimulatorNode):
    """
    Every robot of a fleet file, stepped together by kind.

    Robot ``NAME`` has the topics and services of a simulator in namespace ``/NAME`` (odom,
    joint_states, ground_truth, robot_state, wheel_commands, commands, cmd_vel; reset,
    set_pose) and TF frames ``NAME/odom`` -> ``NAME/base_link``; the fleet shares ``/clock``,
    ``/tf``, ``step``, ``pause`` and ``reset`` (all robots). A robot publishes at its own phase
    of the publishing period (that of its odometry, ``Fleet.phase``), so that each step
    publishes a share of the fleet: one ``/tf`` message per step with the transforms of that
    step's robots (and their wheels' with ``publish_wheel_tf``). Each robot's URDF, links
    prefixed ``NAME/``, is on ``NAME/robot_description``; ``/tf_static`` holds every robot's
    fixed joints in one message.
    """

    # --- set-up ---------------------------------------------------------------------------
    def _read_parameters(self, args: list[str] | None) -> None:
        p = self.params = self._own_parameters(args, ())
        given = [n for n in PER_ROBOT if getattr(p, n) != getattr(SimulatorParams(), n)]
        self._check(not given, f'{", ".join(given)}: per robot in a fleet; the fleet file '
                    f'{p.fleet_file} gives each robot its file and initial pose, and its name '
                    'is its namespace and TF prefix')
        self._check(p.publish_clock, 'publish_clock = false: a fleet keeps its own clock '
                    '(one /clock for all its robots)')
        self.publish_every = max(1, int(round(1.0 / (p.publish_rate * p.dt))))
        settings = fleet.FleetSettings(
            p.dt, p.integrator, p.command_timeout, p.timeout_behavior, self.publish_every,
            SensorSpec(p.encoder_resolution, p.joint_velocity_noise,
                       tuple(p.odometry_twist_noise), p.sensor_seed))
        self.sim = self.fleet = fleet.Fleet(fleet.read_fleet_file(p.fleet_file), settings)
        for model in {id(sim.model): sim.model for sim in self.fleet.sims}.values():
            self._check_dt(model, p.dt, p.integrator, p.unstable_dt)
        self.robot_source = p.fleet_file
        self.robot_kind = 'fleet of ' + ', '.join(sorted({s.model.kind for s in self.fleet.sims}))
        self.mode, self.rtf = p.mode, p.real_time_factor
        self.paused = self.mode == 'lockstep'
        self._set_clock_policy(p)
        self.world_frame = p.world_frame_id
        self.publish_tf = p.enable_odom_tf
        self.publish_clock = True
        self.following = False
        self.frames = [(f'{name}/{p.odom_frame_id}', f'{name}/{p.base_frame_id}')
                       for name in self.fleet.names]
        #: The robots of each phase (Fleet.phase): they publish at its steps, with its odometry.
        self.phases = [self.fleet.robots_of_phase(phase) for phase in range(self.publish_every)]

    def _make_interfaces(self) -> None:
        self._clock_cdr = cdr.ClockEncoder()
        self._joint_tf = [self._robot_joints(sim, f'{name}/', f'{name}/robot_description')
                          for name, sim in zip(self.fleet.names, self.fleet.sims)]
        self._publish_static(self._joint_tf)
        self._tf_cdr = [cdr.TFMessageEncoder([pair for i in robots
                                              for pair in self._tf_frames(i)])
                        for robots in self.phases]
        self._pub_clock = self.create_publisher(Clock, '/clock', 10)
        self._pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._robots = [self._robot_interfaces(i, name) for i, name in
                        enumerate(self.fleet.names)]
        self._pub_applied = None
        self._listening: list[list[dict[str, bool]]] = [[] for _ in self.phases]
        self._listeners_read = [-math.inf] * len(self.phases)
        self._make_services()
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    def _tf_frames(self, i: int) -> list[tuple[str, str]]:
        """Robot ``i``'s (parent, child) frames on /tf: odom -> base_link, then its wheels."""
        return (([self.frames[i]] if self.publish_tf else [])
                + (self._joint_tf[i].rotating_frames if self.params.publish_wheel_tf else []))

    def _robot_interfaces(self, i: int, name: str) -> dict[str, Any]:
        """Make the publishers, encoders and subscriptions of robot ``i`` under ``name/``."""
        sim, p = self.fleet.sims[i], self.params
        odom_frame, base_frame = self.frames[i]
        pub = {topic: self.create_publisher(kind, f'{name}/{topic}', 10) for topic, kind in (
            ('odom', Odometry), ('ground_truth', Odometry), ('joint_states', JointState),
            ('robot_state', RobotState))}
        self.create_subscription(WheelCommand, f'{name}/wheel_commands',
                                 self.robot_callback(i, self._take_wheel_command), 10)
        self.create_subscription(Float64MultiArray, f'{name}/commands', self.robot_callback(
            i, lambda j, m: self._accept_for(j, m.data, (), 'commands.data')), 10)
        return {
            'pub': pub,
            'odom': cdr.OdometryEncoder(odom_frame, base_frame,
                                        conv.diagonal_covariance(p.pose_covariance_diagonal),
                                        conv.diagonal_covariance(p.twist_covariance_diagonal)),
            'truth': cdr.OdometryEncoder(self.world_frame, base_frame),
            'joints': cdr.JointStateEncoder(sim.joint_names),
            'state': cdr.RobotStateEncoder(self.world_frame, base_frame, sim.model.kind,
                                           sim.joint_names, sim.model.state_names),
        }

    def robot_callback(self, i: int, take: Callable[[int, Any], None]) -> Callable[[Any], None]:
        """Return a subscription callback that hands robot ``i``'s messages to ``take``."""
        return lambda msg: take(i, msg)

    def _service_table(self) -> list[tuple[Any, str, Any]]:
        """Return the fleet's own services: reset (every robot), pause, step."""
        return [(Reset, 'reset', self._on_reset), (SetBool, 'pause', self._on_pause),
                (Step, 'step', self._on_step)]

    def _make_services(self) -> None:
        super()._make_services()
        group = ReentrantCallbackGroup()
        for i, name in enumerate(self.fleet.names):
            self._service_node.create_service(
                Reset, f'{name}/reset', self._on_robot_service(i, self._on_robot_reset),
                callback_group=group)
            self._service_node.create_service(
                SetPose, f'{name}/set_pose', self._on_robot_service(i, self._on_robot_pose),
                callback_group=group)

    def _on_robot_service(self, i: int, serve: Callable[[int, Any, Any], Any]
                          ) -> Callable[[Any, Any], Any]:
        return lambda request, response: serve(i, request, response)

    def _host_bridge(self, args: list[str] | None) -> FleetBridge:
        return FleetBridge(self)

    def companions(self) -> list[Any]:
        return []

    def _start_line(self) -> str:
        kinds = sorted({sim.model.kind for sim in self.fleet.sims})
        return (f'fleet of {len(self.fleet.names)} robots from {self.robot_source} '
                f'({", ".join(kinds)}), {len(self.fleet.groups)} group(s) stepped together; '
                f'dt = {self.params.dt * 1e3:g} ms {self.params.integrator}, mode {self.mode}'
                + (f' x{self.rtf:g}' if self.mode == 'realtime' else '')
                + ('; cmd_vel bridged for every robot' if self.bridge else ''))

    # --- commands -------------------------------------------------------------------------
    def _take_wheel_command(self, i: int, msg: WheelCommand) -> None:
        model = self.fleet.sims[i].model
        expected = WheelCommand.VOLTAGE if model.actuator_kind == 'dc_motor' else \
            WheelCommand.EFFORT
        if msg.mode != expected:
            self.reject(f'{self.fleet.names[i]}/wheel_commands: mode = {msg.mode} but this '
                        f'robot takes {"VOLTAGE" if expected else "EFFORT"}')
            return
        self._accept_for(i, msg.values, msg.joint_names, 'wheel_commands.values',
                         conv.time_to_ns(msg.header.stamp))

    def _accept_for(self, i: int, values: Any, names: Any, source: str,
                    stamp_ns: int = 0) -> None:
        source = f'{self.fleet.names[i]}/{source}'
        with self._lock, self.fleet.robot(i) as sim:
            try:
                u = sim.parse_command(values, tuple(names), source)
            except (CommandError, ValueError, TypeError) as err:
                self.reject(str(err))
                return
            if stamp_ns and sim.time_ns - stamp_ns > sim.command_timeout_ns:
                self.reject(f'{source}: stamp {stamp_ns / 1e9:.3f} s is older than '
                            f'command_timeout at sim time {sim.time_ns / 1e9:.3f} s')
                return
            clipped = sim.hold(u)
        if clipped:
            self.count_saturated(clipped)
            self._warn_throttled(f'{source}: {clipped} value(s) saturated at the actuator limits')

    # --- services -------------------------------------------------------------------------
    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        with self._lock:
            self.fleet.reset(reset_time=request.reset_time)
            self._publish_outputs(force=True)
        response.success, response.message = True, 'every robot reset to its initial state'
        return response

    def _on_robot_reset(self, i: int, request: Reset.Request,
                        response: Reset.Response) -> Reset.Response:
        if request.reset_time:
            response.success, response.message = False, (
                "reset_time: the robots of a fleet share one clock; call the fleet's reset")
            return response
        with self._lock:
            with self.fleet.robot(i) as sim:
                sim.reset()
            response.state = self._state_of(i)
        response.success, response.message = True, 'reset to the initial state'
        return response

    def _on_robot_pose(self, i: int, request: SetPose.Request,
                       response: SetPose.Response) -> SetPose.Response:
        problem = self._pose_problem(request, self.fleet.sims[i].model)
        if problem:
            response.success, response.message = False, problem
            return response
        q = request.pose.orientation
        with self._lock:
            with self.fleet.robot(i) as sim:
                sim.teleport(request.pose.position.x, request.pose.position.y,
                             conv.yaw_from_quaternion(q), request.zero_velocity)
            response.state = self._state_of(i)
        response.success, response.message = True, 'pose set'
        return response

    # --- loop -----------------------------------------------------------------------------
    def _advance(self) -> bool:
        """One step of every robot plus what falls due; call with the lock held."""
        if self.bridge is not None:
            self.bridge.tick(self.fleet.time_ns)
        for i in self.fleet.step():
            self.get_logger().error(f'{self.fleet.names[i]}: integration stopped: '
                                    f'{self.fleet.sims[i].fault}; call /{self.fleet.names[i]}'
                                    '/reset')
        self._counters['steps'] += 1
        self._publish_outputs()
        return True

    def _publish_outputs(self, force: bool = False) -> None:
        """
        Publish /clock when due and the outputs of the robots whose phase this step is.

        Each robot publishes every ``publish_every`` steps at its own phase, right after its
        odometry update, stamped with this step's sim time; with ``force`` every robot does.
        """
        step, t = self.fleet.step_count, self.fleet.time_ns
        if self._clock_due(step, force):
            self._pub_clock.publish(self._clock_cdr.encode(t))
        for phase in range(len(self.phases)) if force else (step % self.publish_every,):
            if self.phases[phase]:
                self._publish_phase(phase, t)

    def _publish_phase(self, phase: int, t: int) -> None:
        """Publish the outputs of the robots of ``phase`` at sim time ``t`` [ns]; one /tf."""
        poses = []
        wheels = self.params.publish_wheel_tf
        for i, listening in zip(self.phases[phase], self._listeners(phase)):
            robot, sim = self._robots[i], self.fleet.state(i)
            pose = sim.odometry_pose3d()
            if self.publish_tf:
                poses.append(pose)
            if wheels:
                poses += self._joint_tf[i].rotating_transforms(sim.joint_positions.tolist())
            pub = robot['pub']
            if listening['odom']:
                vx, vy, wz = sim.odometry_twist
                pub['odom'].publish(robot['odom'].encode(t, *pose, (vx, vy, 0.0),
                                                         (0.0, 0.0, wz)))
            if listening['joint_states']:
                u = sim.applied_input()
                pub['joint_states'].publish(robot['joints'].encode(
                    t, sim.joint_positions.tolist(), sim.joint_velocities.tolist(),
                    snapshot.wheel_efforts(sim, u)))
            if listening['ground_truth']:
                u = sim.applied_input()
                pub['ground_truth'].publish(robot['truth'].encode(
                    t, *sim.model.pose3d(sim.x), *sim.model.body_twist3d(sim.x, u)))
            if listening['robot_state']:
                pub['robot_state'].publish(robot['state'].encode(snapshot.take(sim)))
        if poses:
            self._pub_tf.publish(self._tf_cdr[phase].encode(t, poses))

    def _listeners(self, phase: int) -> list[dict[str, bool]]:
        """
        Per robot of ``phase``, which topics have subscribers.

        Re-read every LISTENERS_PERIOD, a phase at a time, so that no step reads them all.
        """
        now = time.monotonic()
        if now - self._listeners_read[phase] >= LISTENERS_PERIOD:
            self._listeners_read[phase] = now
            self._listening[phase] = [
                {topic: self._listened(pub) for topic, pub in self._robots[i]['pub'].items()}
                for i in self.phases[phase]]
        return self._listening[phase]

    def _state_of(self, i: int) -> RobotState:
        return conv.robot_state(snapshot.take(self.fleet.state(i)), self.world_frame,
                                self.frames[i][1])

    def _robot_state(self) -> RobotState:
        """Return a stamped, empty RobotState: a fleet has no single robot state to give."""
        state = RobotState()
        state.header.stamp = conv.stamp(self.fleet.time_ns)
        return state


class FleetBridge:
    """
    cmd_vel for every robot of the fleet (``cmd_vel_bridge:=true``), vectorised per group.

    The bridge's parameters (the cmd_vel_bridge table, given to the fleet simulator) apply to
    every robot; each robot's unset limits and gains come from its own model. Ticked before
    each step, like the hosted bridge, so control is synchronous with the steps in every mode.
    """

    def __init__(self, node: FleetNode) -> None:
        self.node, self.fleet = node, node.fleet
        names = [n for n in bridge.BridgeParams.names() if node.has_parameter(n)]
        p = bridge.BridgeParams.from_dict({n: node.get_parameter(n).value for n in names})
        self.period_ns, self.timeout_ns = p.period_ns, p.ns(p.cmd_vel_timeout)
        self.stamped = p.enable_stamped_cmd_vel
        values = [{key: node.get_parameter(f'{axis}.{key}').value
                   for key in bridge.AXIS_PARAMETERS if node.has_parameter(f'{axis}.{key}')}
                  for axis in AXES]
        self.controllers, self.groups = [], []
        self._where: dict[int, tuple[int, int]] = {}
        for group in self.fleet.groups:
            members = self.fleet.members(group)
            if not fleet_control.supported(group.sims[0].model):
                model = group.sims[0].model
                node.get_logger().warn(
                    f'{", ".join(self.fleet.names[i] for i in members)} ({model.kind}, '
                    f'{model.actuator_kind} actuator): no cmd_vel (the vectorised bridge has '
                    f'{", ".join(f"{k} ({a})" for k, a in fleet_control.SUPPORTED)}); drive '
                    'them by wheel_commands or commands')
                continue
            g = len(self.groups)
            self.groups.append(group)
            settings: dict[int, list[bridge.AxisSettings]] = {}  # per model (shared by robots)
            for sim in group.sims:
                if id(sim.model) not in settings:
                    settings[id(sim.model)] = [
                        bridge.axis_settings(sim.model, a, values[a],
                                             reachable_velocity(sim.model, a))
                        for a in range(len(AXES))]
            axes = [settings[id(sim.model)] for sim in group.sims]
            self.controllers.append(fleet_control.GroupController(
                [sim.model for sim in group.sims], axes))
            for j, i in enumerate(members):
                self._where[i] = (g, j)
        #: cmd_vel (robot, values) as they arrive; the loop thread holds the lock for a whole
        #: slice of steps in fast mode, so a callback never waits for it.
        self._arrived: collections.deque[tuple[int, list[float]]] = collections.deque()
        self.command_ns = [np.zeros(c.size, dtype=np.int64) for c in self.controllers]
        self.commanded = [np.zeros(c.size, dtype=bool) for c in self.controllers]
        kind = TwistStamped if self.stamped else Twist
        for i in self._where:
            node.create_subscription(kind, f'{self.fleet.names[i]}/cmd_vel',
                                     node.robot_callback(i, self._on_cmd_vel), 10)

    def _on_cmd_vel(self, i: int, msg: Any) -> None:
        twist = msg.twist if self.stamped else msg
        values = [twist.linear.x, twist.linear.y, twist.angular.z]
        for axis, value in zip(AXES, values):
            if not math.isfinite(value) or abs(value) > ABSURD:
                self.node.reject(f'{self.fleet.names[i]}/cmd_vel: {axis} = {value!r} (not '
                                 f'finite or beyond {ABSURD:g})')
                return
        self._arrived.append((i, values))  # taken by the next step (no wait for the lock)

    def _take_arrived(self) -> None:
        """Take the cmd_vel that arrived since the last step (loop thread, lock held)."""
        while self._arrived:
            i, values = self._arrived.popleft()
            g, j = self._where[i]
            controller = self.controllers[g]
            controller.target[:, j] = np.array(values) * controller.controllable[:, j]
            self.command_ns[g][j] = self.fleet.time_ns
            self.commanded[g][j] = True

    def tick(self, now_ns: int) -> None:
        """Control every robot for the step at ``now_ns`` (on the bridge's ticks)."""
        self._take_arrived()
        if now_ns % self.period_ns:
            return
        dt = self.period_ns * 1e-9
        for g, (group, c) in enumerate(zip(self.groups, self.controllers)):
            fresh = self.commanded[g] & (now_ns - self.command_ns[g] <= self.timeout_ns)
            control = c.control(group.x, fresh, dt)
            if control is not None:
                driven, u = control
                self.node.count_saturated(group.hold(driven & group.running, u, now_ns))
