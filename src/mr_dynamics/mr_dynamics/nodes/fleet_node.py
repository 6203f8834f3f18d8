# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fleet simulator: the robots of a fleet file in one process, on one clock (``fleet_file``)."""

from __future__ import annotations

import collections
import contextlib
import math
import time
from typing import Any, Callable, Iterator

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
from .sim_api import SimulationApi
from .simulator_node import SimulatorNode, TF_QOS
from .. import bridge, config, fleet, fleet_control, snapshot
from ..control import AXES, reachable_velocity
from ..node_params import SimulatorParams
from ..ros import cdr, conversions as conv
from ..sensors import SensorSpec
from ..simulation import CommandError, Simulation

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

    Robots come and go through the simulation_interfaces SpawnEntity and DeleteEntity
    (:meth:`spawn`, :meth:`delete`): each has all of the above while it exists, and the
    tables the loop and the bridge use are rebuilt under the lock.

    The Foxglove view (SimulatorNode's) serves /tf, /tf_static and each robot's channels
    under ``NAME/`` while it exists; each robot's messages are logged as they are published,
    at its phase.
    """

    spawns = True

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
        self.robot_kind = self._fleet_kinds()
        self.mode, self.rtf = p.mode, p.real_time_factor
        self.paused = self.mode == 'lockstep'
        self._set_clock_policy(p)
        self.world_frame = p.world_frame_id
        self.publish_tf = p.enable_odom_tf
        self.publish_clock = True
        self.following = False

    def _make_interfaces(self) -> None:
        self._clock_cdr = cdr.ClockEncoder()
        self._pub_clock = self.create_publisher(Clock, '/clock', 10)
        self._pub_tf = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._pub_applied = None
        self._make_services()
        self._robot_services = ReentrantCallbackGroup()
        #: Per robot name, what it has in ROS (see _robot_interfaces).
        self._io = {name: self._robot_interfaces(name) for name in self.fleet.names}
        self._rebuild_tables()
        self._pub_static = self._publish_static(self._joint_tf)
        self.sim_api = SimulationApi(self, self._service_node)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)

    def _rebuild_tables(self) -> None:
        """
        Rebuild what the loop reads by fleet index: frames, phases, /tf encoders, listeners.

        Call at start-up and with the lock held after robots came or went.
        """
        io = [self._io[name] for name in self.fleet.names]
        self.frames = [robot['frames'] for robot in io]
        self._joint_tf = [robot['joint_tf'] for robot in io]
        self._robots = io
        #: The robots of each phase (Fleet.phase): they publish at its steps, with its odometry.
        self.phases = [self.fleet.robots_of_phase(phase) for phase in range(self.publish_every)]
        self._tf_cdr = [cdr.TFMessageEncoder([pair for i in robots
                                              for pair in self._tf_frames(i)])
                        for robots in self.phases]
        self._listening: list[list[dict[str, bool]]] = [[] for _ in self.phases]
        self._listeners_read = [-math.inf] * len(self.phases)

    def _tf_frames(self, i: int) -> list[tuple[str, str]]:
        """Robot ``i``'s (parent, child) frames on /tf: odom -> base_link, then its wheels."""
        return (([self.frames[i]] if self.publish_tf else [])
                + (self._joint_tf[i].rotating_frames if self.params.publish_wheel_tf else []))

    def _robot_interfaces(self, name: str) -> dict[str, Any]:
        """
        Make what robot ``name`` has under ``name/``; return it (see _destroy_interfaces).

        Publishers and their encoders, command subscriptions, reset and set_pose services,
        its URDF (latched) and its frames.
        """
        sim, p = self.fleet.state(self.fleet.index(name)), self.params
        odom_frame, base_frame = f'{name}/{p.odom_frame_id}', f'{name}/{p.base_frame_id}'
        latched = len(self._latched)
        joint_tf = self._robot_joints(sim, f'{name}/', f'{name}/robot_description')
        pub = {topic: self.create_publisher(kind, f'{name}/{topic}', 10) for topic, kind in (
            ('odom', Odometry), ('ground_truth', Odometry), ('joint_states', JointState),
            ('robot_state', RobotState))}
        subscriptions = [
            self.create_subscription(WheelCommand, f'{name}/wheel_commands',
                                     self.robot_callback(name, self._take_wheel_command), 10),
            self.create_subscription(Float64MultiArray, f'{name}/commands', self.robot_callback(
                name, lambda i, m: self._accept_for(i, m.data, (), 'commands.data')), 10)]
        services = [self._service_node.create_service(
            srv_type, f'{name}/{service}', self._on_robot_service(name, serve),
            callback_group=self._robot_services) for srv_type, service, serve in (
            (Reset, 'reset', self._on_robot_reset), (SetPose, 'set_pose', self._on_robot_pose))]
        return {
            'pub': pub,
            'odom': cdr.OdometryEncoder(odom_frame, base_frame,
                                        conv.diagonal_covariance(p.pose_covariance_diagonal),
                                        conv.diagonal_covariance(p.twist_covariance_diagonal)),
            'truth': cdr.OdometryEncoder(self.world_frame, base_frame),
            'joints': cdr.JointStateEncoder(sim.joint_names),
            'state': cdr.RobotStateEncoder(self.world_frame, base_frame, sim.model.kind,
                                           sim.joint_names, sim.model.state_names),
            'frames': (odom_frame, base_frame),
            'joint_tf': joint_tf,
            'latched': self._latched[latched:],
            'subscriptions': subscriptions,
            'services': services,
        }

    def _view_robots(self) -> list[tuple[str, str, dict[str, Any], str]]:
        """Per robot: its name, topic prefix ``NAME/``, publishers by root topic, odom frame."""
        return [self._view_robot(name) for name in self.fleet.names]

    def _view_robot(self, name: str) -> tuple[str, str, dict[str, Any], str]:
        robot = self._io[name]
        publishers = {f'/{topic}': publisher for topic, publisher in robot['pub'].items()}
        publishers.update(('/robot_description', pub) for pub, _ in robot['latched'])
        return name, f'{name}/', publishers, robot['frames'][0]

    def _destroy_interfaces(self, robot: dict[str, Any]) -> None:
        """Destroy every publisher, subscription and service of ``robot`` (_robot_interfaces)."""
        for publisher in robot['pub'].values():
            self.destroy_publisher(publisher)
        for publisher, message in robot['latched']:
            self._latched.remove((publisher, message))
            self.destroy_publisher(publisher)
        for subscription in robot['subscriptions']:
            self.destroy_subscription(subscription)
        for service in robot['services']:
            self._service_node.destroy_service(service)

    def robot_callback(self, name: str, take: Callable[[int, Any], None]
                       ) -> Callable[[Any], None]:
        """
        Return a subscription callback that hands robot ``name``'s messages to ``take``.

        ``take(i, message)`` gets the robot's fleet index at the time the message arrives
        (robots come and go); messages for a robot deleted meanwhile are dropped.
        """
        def callback(msg: Any) -> None:
            with self._lock:
                try:
                    i = self.fleet.index(name)
                except KeyError:
                    return
                take(i, msg)
        return callback

    def _service_table(self) -> list[tuple[Any, str, Any]]:
        """Return the fleet's own services: reset (every robot), pause, step."""
        return [(Reset, 'reset', self._on_reset), (SetBool, 'pause', self._on_pause),
                (Step, 'step', self._on_step)]

    def _on_robot_service(self, name: str, serve: Callable[[int, Any, Any], Any]
                          ) -> Callable[[Any, Any], Any]:
        """Return a service callback that serves robot ``name`` by its index at the call."""
        def callback(request: Any, response: Any) -> Any:
            with self._lock:
                try:
                    i = self.fleet.index(name)
                except KeyError:  # deleted between the request and the lock
                    response.success, response.message = False, f'{name}: deleted'
                    return response
                return serve(i, request, response)
        return callback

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
        self.reset_simulation(reset_state=True, reset_time=request.reset_time)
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
            if self.view is not None:  # its trail starts again
                self._robot_views[self.fleet.names[i]].trail.clear()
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

    def reset_simulation(self, reset_state: bool, reset_time: bool) -> None:
        """Every robot back to its initial state and/or the clock back to 0 (states kept)."""
        with self._lock:
            if reset_state:
                self.fleet.reset(reset_time=reset_time)
            elif reset_time:
                self.fleet.restart_time()
            self._restart_view()
            self._publish_outputs(force=True)

    # --- entities (simulation_interfaces; sim_api.ApiSimulator) ----------------------------
    def entities(self) -> list[str]:
        """Return the entity names: every robot, by its name (its namespace)."""
        return list(self.fleet.names)

    def _entity(self, name: str) -> Simulation:
        """Return robot ``name``'s Simulation, up to date, to read; KeyError if there is none."""
        return self.fleet.state(self.fleet.index(name))

    @contextlib.contextmanager
    def _changing_entity(self, name: str) -> Iterator[Simulation]:
        """Yield robot ``name``'s Simulation for a change, which goes back into the fleet."""
        with self.fleet.robot(self.fleet.index(name)) as sim:
            yield sim

    def spawn(self, name: str, robot: fleet.Robot, pose: Any, rename: bool) -> str:
        """
        Add ``robot`` as ``name`` at planar ``pose``, at rest, with its interfaces; its name.

        With ``rename`` an empty or taken name becomes a free ``robotN`` or ``<name>_N``.
        fleet.SpawnError for the name, the kind, the step, the pose or its ROS side.
        """
        problem = self._planar_pose_problem(pose, robot.model)
        if problem:
            raise fleet.SpawnError('pose', f'initial_pose: {problem}')
        p = self.params
        try:
            self._check_dt(robot.model, p.dt, p.integrator, p.unstable_dt)
        except config.ConfigError as err:
            raise fleet.SpawnError('step', f'{robot.source}: {err}') from None
        at = (pose.position.x, pose.position.y, conv.yaw_from_quaternion(pose.orientation))
        with self._lock:
            if rename and (not name or name in self.fleet.names):
                name = self.fleet.unique_name(f'{name}_' if name else 'robot')
            self.fleet.add(name, robot, at)
            try:
                self._io[name] = self._robot_interfaces(name)
            except Exception as err:  # its ROS side (URDF, publishers): the fleet unchanged
                self.fleet.remove(name)
                raise fleet.SpawnError('failed', f'{robot.source}: {err}') from None
            if self.view is not None:
                self._add_robot_view(*self._view_robot(name))
            self._robots_changed()
        self.get_logger().info(f'spawned {name}: {robot.model.kind} from {robot.source} at '
                               f'x = {at[0]:g} m, y = {at[1]:g} m, yaw = {at[2]:g} rad')
        return name

    def delete(self, name: str) -> None:
        """Remove robot ``name`` and everything it had in ROS; KeyError if there is none."""
        with self._lock:
            self.fleet.remove(name)
            if self.view is not None:
                self._remove_robot_view(name)
            self._destroy_interfaces(self._io.pop(name))
            self._robots_changed()
        self.get_logger().info(f'deleted {name}')

    def remove_spawned(self) -> None:
        """Delete every robot spawned since the start (the fleet file's stay)."""
        with self._lock:
            for name in list(self.fleet.spawned):
                self.delete(name)

    def _fleet_kinds(self) -> str:
        """Return 'fleet of KIND, ...' (the diagnostics' hardware_id)."""
        return 'fleet of ' + ', '.join(sorted({s.model.kind for s in self.fleet.sims}))

    def _robots_changed(self) -> None:
        """After robots came or went (lock held): the tables, the bridge's, /tf_static."""
        self.robot_kind = self._fleet_kinds()
        self._rebuild_tables()
        if self.bridge is not None:
            self.bridge.rebuild()
        if self._pub_static is not None:
            self._publish_static(self._joint_tf, self._pub_static)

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

    def _fast_steps(self, end: float) -> None:
        """Step the fleet until ``end``, an :meth:`_advance` (every robot) at a time."""
        self._advance_until(end)

    def _publish_outputs(self, force: bool = False) -> None:
        """
        Publish /clock when due and the outputs of the robots whose phase this step is.

        Each robot publishes every ``publish_every`` steps at its own phase, right after its
        odometry update, stamped with this step's sim time; with ``force`` every robot does.
        """
        step, t = self.fleet.step_count, self.fleet.time_ns
        clock = self._clock_due(step, force)
        messages = [(self._pub_clock, self._clock_cdr.encode(t))] if clock else []
        for phase in range(len(self.phases)) if force else (step % self.publish_every,):
            if self.phases[phase]:
                messages += self._phase_messages(phase, t)
        self._emit(messages)  # one batch per step
        if clock and self.view is not None and self.view.watched:
            self.view.broadcast_time(t)

    def _phase_messages(self, phase: int, t: int) -> list[tuple[Any, bytes]]:
        """
        Return the outputs of the robots of ``phase`` at sim time ``t`` [ns]; one /tf.

        The view gets the same bytes while a client watches, and each robot's trail pose when
        due (kept without clients, for the next one).
        """
        poses: list[Any] = []
        published: list[tuple[Any, bytes]] = []
        wheels = self.params.publish_wheel_tf
        view = self.view
        trails = view is not None and self._path_due_now(phase, t)
        for i, listening in zip(self.phases[phase], self._listeners(phase)):
            robot, sim = self._robots[i], self.fleet.state(i)
            if trails:
                self._log_path(self._robot_views[self.fleet.names[i]], t, sim)
            pose = sim.odometry_pose3d()
            if self.publish_tf:
                poses.append(pose)
            if wheels:
                poses += self._joint_tf[i].rotating_transforms(sim.joint_positions.tolist())
            pub = robot['pub']
            if listening['odom']:
                vx, vy, wz = sim.odometry_twist
                published.append((pub['odom'], robot['odom'].encode(
                    t, *pose, (vx, vy, 0.0), (0.0, 0.0, wz))))
            if listening['joint_states']:
                u = sim.applied_input()
                published.append((pub['joint_states'], robot['joints'].encode(
                    t, sim.joint_positions.tolist(), sim.joint_velocities.tolist(),
                    snapshot.wheel_efforts(sim, u))))
            if listening['ground_truth']:
                u = sim.applied_input()
                published.append((pub['ground_truth'], robot['truth'].encode(
                    t, *sim.model.pose3d(sim.x), *sim.model.body_twist3d(sim.x, u))))
            if listening['robot_state']:
                published.append((pub['robot_state'], robot['state'].encode(snapshot.take(sim))))
        if poses:
            published.append((self._pub_tf, self._tf_cdr[phase].encode(t, poses)))
        if view is not None and view.watched:
            self._log_messages(published, t)
        return published

    def _listeners(self, phase: int) -> list[dict[str, bool]]:
        """
        Per robot of ``phase``, which topics have subscribers (on DDS or in the view).

        Re-read every LISTENERS_PERIOD, a phase at a time, so that no step reads them all.
        """
        now = time.monotonic()
        if now - self._listeners_read[phase] >= LISTENERS_PERIOD:
            self._listeners_read[phase] = now
            self._listening[phase] = [
                {topic: self._wanted(pub) for topic, pub in self._robots[i]['pub'].items()}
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
    When robots come or go, :meth:`rebuild` remakes the group tables; each robot that stays
    keeps its controller's state (target, reference, integral) and its last cmd_vel time.
    """

    #: The GroupController arrays that are each robot's own state, a column per robot.
    STATE = ('reference', 'rate', 'integral', 'target', 'active')

    def __init__(self, node: FleetNode) -> None:
        self.node, self.fleet = node, node.fleet
        names = [n for n in bridge.BridgeParams.names() if node.has_parameter(n)]
        p = bridge.BridgeParams.from_dict({n: node.get_parameter(n).value for n in names})
        self.period_ns, self.timeout_ns = p.period_ns, p.ns(p.cmd_vel_timeout)
        self.stamped = p.enable_stamped_cmd_vel
        self._decoder = cdr.TwistDecoder(self.stamped)
        self._values = [{key: node.get_parameter(f'{axis}.{key}').value
                         for key in bridge.AXIS_PARAMETERS
                         if node.has_parameter(f'{axis}.{key}')} for axis in AXES]
        self._settings: dict[Any, list[bridge.AxisSettings]] = {}  # per model (shared)
        #: cmd_vel (robot name, its subscription's token, values) as they arrive; the loop
        #: thread holds the lock for a whole slice of steps in fast mode, so a callback never
        #: waits for it.
        self._arrived: collections.deque[tuple[str, object, list[float]]] = collections.deque()
        self._subscriptions: dict[str, Any] = {}
        self._tokens: dict[str, object] = {}  # per robot, its cmd_vel subscription's token
        self._refused: set[str] = set()  # robots already named in a warning
        self.controllers: list[fleet_control.GroupController] = []
        self.groups: list[Any] = []
        self._members: list[tuple[str, ...]] = []  # per group, its robots in column order
        self._where: dict[str, tuple[int, int]] = {}
        self.command_ns: list[np.ndarray] = []
        self.commanded: list[np.ndarray] = []
        self.rebuild()

    def rebuild(self) -> None:
        """
        Remake the group tables from the fleet's groups (lock held, or at start-up).

        cmd_vel subscriptions follow the robots; robots of kinds the law is not exact for are
        named in a warning once.
        """
        old = self._robot_states()
        previous = dict(zip(self._members, zip(self.controllers, self.command_ns,
                                               self.commanded)))
        self.controllers, self.groups, self._members, self._where = [], [], [], {}
        self.command_ns, self.commanded = [], []
        for group in self.fleet.groups:
            members = tuple(self.fleet.names[i] for i in self.fleet.members(group))
            model = group.sims[0].model
            if not fleet_control.supported(model):
                self._warn_unsupported([n for n in members if n not in self._refused], model)
                continue
            g = len(self.groups)
            tables = previous.get(members)  # the same robots as before: their tables as such
            controller, command_ns, commanded = tables or (
                fleet_control.GroupController([sim.model for sim in group.sims],
                                              [self._axes(sim.model) for sim in group.sims]),
                np.zeros(len(members), dtype=np.int64), np.zeros(len(members), dtype=bool))
            self.groups.append(group)
            self._members.append(members)
            self.controllers.append(controller)
            self.command_ns.append(command_ns)
            self.commanded.append(commanded)
            for j, name in enumerate(members):
                self._where[name] = (g, j)
                if tables is None and name in old:
                    self._restore(g, j, old[name])
        in_use = {sim.model for group in self.groups for sim in group.sims}
        self._settings = {m: axes for m, axes in self._settings.items() if m in in_use}
        kind = TwistStamped if self.stamped else Twist
        for name in set(self._subscriptions) - set(self._where):
            self.node.destroy_subscription(self._subscriptions.pop(name))
            del self._tokens[name]
        for name in set(self._where) - set(self._subscriptions):
            token = self._tokens[name] = object()  # this subscription's, not a namesake's
            self._subscriptions[name] = self.node.create_subscription(
                kind, f'{name}/cmd_vel',
                lambda data, name=name, token=token: self._on_cmd_vel(name, token, data), 10,
                raw=True)

    def _axes(self, model: Any) -> list[bridge.AxisSettings]:
        """Return the axis settings of ``model`` (made once per model: robots share them)."""
        if model not in self._settings:
            self._settings[model] = [
                bridge.axis_settings(model, a, self._values[a], reachable_velocity(model, a))
                for a in range(len(AXES))]
        return self._settings[model]

    def _warn_unsupported(self, names: list[str], model: Any) -> None:
        if not names:
            return
        self._refused.update(names)
        self.node.get_logger().warn(
            f'{", ".join(names)} ({model.kind}, {model.actuator_kind} actuator): no cmd_vel '
            '(the vectorised bridge has '
            f'{", ".join(f"{k} ({a})" for k, a in fleet_control.SUPPORTED)}); drive them by '
            'wheel_commands or commands')

    def _robot_states(self) -> dict[str, tuple[list[np.ndarray], int, bool]]:
        """Per robot: its controller's columns (STATE), last cmd_vel time and whether any."""
        return {name: ([getattr(self.controllers[g], key)[..., j].copy() for key in self.STATE],
                       int(self.command_ns[g][j]), bool(self.commanded[g][j]))
                for name, (g, j) in self._where.items()}

    def _restore(self, g: int, j: int, state: tuple[list[np.ndarray], int, bool]) -> None:
        columns, command_ns, commanded = state
        for key, column in zip(self.STATE, columns):
            getattr(self.controllers[g], key)[..., j] = column
        self.command_ns[g][j], self.commanded[g][j] = command_ns, commanded

    def _on_cmd_vel(self, name: str, token: object, data: bytes) -> None:
        """Check a robot's cmd_vel, read from its CDR (no message object: many robots)."""
        try:
            vx, vy, _, _, _, wz = self._decoder.decode(data)
        except ValueError as err:
            self.node.reject(f'{name}/cmd_vel: {err}')
            return
        values = [vx, vy, wz]
        for axis, value in zip(AXES, values):
            if not math.isfinite(value) or abs(value) > ABSURD:
                self.node.reject(f'{name}/cmd_vel: {axis} = {value!r} (not finite or beyond '
                                 f'{ABSURD:g})')
                return
        self._arrived.append((name, token, values))  # taken by the next step (no lock wait)

    def _take_arrived(self) -> None:
        """Take the cmd_vel that arrived since the last step (loop thread, lock held)."""
        while self._arrived:
            name, token, values = self._arrived.popleft()
            if self._tokens.get(name) is not token:
                continue  # its robot deleted meanwhile (and maybe another spawned as name)
            g, j = self._where[name]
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
