# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The standard simulator API (``simulation_interfaces``) of a simulator: one robot, or a fleet.

Each handler is registered with the features it implements, so GetSimulatorFeatures lists
exactly what is served. The handlers are thin: they ask the simulator for what it has through
the declared interface :class:`ApiSimulator` (its entities, their ground truth and state, spawn
and delete when it ``spawns``), which the simulator of one robot and the fleet implement.
"""

from __future__ import annotations

import functools
import math
import re
from typing import Any, Callable, Protocol, Sequence

from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import DeleteEntity, GetEntities, GetEntityState, \
    GetSimulationState, GetSimulatorFeatures, ResetSimulation, SetEntityState, \
    SetSimulationState, SpawnEntity, StepSimulation

from .. import fleet, pacing
from ..ros import conversions as conv

F = SimulatorFeatures
#: What GetSimulatorFeatures' custom_info points to.
CUSTOM_INFO = ('mr_dynamics simulator: see README.md, section "The simulator node", the '
               'simulation_interfaces services (one robot, or a fleet with spawn and delete)')
UNIT_TOLERANCE = 1e-6  # largest | |q| - 1 | a SetEntityState or SpawnEntity quaternion may have
#: Feedback messages a SimulateSteps goal gets, about: after every step (the .action's "after
#: each complete step") for goals of up to this many steps; longer goals every
#: ceil(steps / FEEDBACK_MESSAGES) steps, at most ``pacing.STEP_CHUNK`` apart, and at the end.
#: A feedback costs about 0.4 ms, some 30 steps of a diff_drive: one per step made a
#: 1000-step goal 10 to 30 times slower (measured 340-480 ms against 14-37 ms).
FEEDBACK_MESSAGES = 100
#: SpawnEntity result code for each fleet.SpawnError reason.
SPAWN_CODES = {'name_invalid': SpawnEntity.Response.NAME_INVALID,
               'name_taken': SpawnEntity.Response.NAME_NOT_UNIQUE,
               'no_resource': SpawnEntity.Response.NO_RESOURCE,
               'format': SpawnEntity.Response.UNSUPPORTED_FORMAT,
               'parse': SpawnEntity.Response.RESOURCE_PARSE_ERROR,
               'kind': Result.RESULT_FEATURE_UNSUPPORTED,
               'step': Result.RESULT_OPERATION_FAILED,
               'pose': SpawnEntity.Response.INVALID_POSE,
               'failed': Result.RESULT_OPERATION_FAILED}
TWIST_AXES = ('linear.x', 'linear.y', 'linear.z', 'angular.x', 'angular.y', 'angular.z')
GroundTruth = tuple[int, Any, Any]  # sim time [ns], Model.pose3d, Model.body_twist3d


class ApiSimulator(Protocol):
    """
    What the API asks of a simulator (SimulatorNode: one entity; FleetNode: many).

    ``entity_ground_truth`` and ``set_entity_state`` raise KeyError for an unknown entity;
    ``set_entity_state`` returns why the pose cannot be set ('' when set) and raises
    ValueError naming a twist component the entity's kind cannot have. Only a simulator
    that ``spawns`` is asked to ``spawn``, ``delete`` and ``remove_spawned``.
    """

    paused: bool
    following: bool
    world_frame: str
    spawns: bool
    sim: Any  # step_count and fault

    @property
    def lock(self) -> pacing.WaitedLock: ...

    def set_paused(self, paused: bool) -> None: ...

    def reset_simulation(self, reset_state: bool, reset_time: bool) -> None: ...

    def run_steps(self, steps: int, progress: Callable[[int], bool] | None = None,
                  chunk: int = pacing.STEP_CHUNK,
                  refusal: Callable[[int, bool, bool], str] = pacing.step_request_error
                  ) -> tuple[int, str, str]: ...

    def entities(self) -> list[str]: ...

    def entity_ground_truth(self, name: str) -> GroundTruth: ...

    def set_entity_state(self, name: str, pose: Pose,
                         twist: tuple[float, float, float]) -> str: ...

    def spawn(self, name: str, robot: fleet.Robot, pose: Pose, rename: bool) -> str: ...

    def delete(self, name: str) -> None: ...

    def remove_spawned(self) -> None: ...


def rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """Rotate vector ``v`` by the unit quaternion ``q`` = (x, y, z, w)."""
    x, y, z, w = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def result(code: int, message: str = '') -> Result:
    """Return a simulation_interfaces Result."""
    return Result(result=code, error_message=message)


def step_refusal(service: str) -> Callable[[int, bool, bool], str]:
    """Return why ``service`` refuses a request of ``steps`` (paused, busy): '' to take it."""
    return functools.partial(pacing.step_request_error, service=service,
                             pause_how='set_simulation_state to STATE_PAUSED')


def feedback_every(steps: int) -> int:
    """Return the steps between a SimulateSteps goal's feedback messages (FEEDBACK_MESSAGES)."""
    return min(pacing.STEP_CHUNK, max(1, -(-steps // FEEDBACK_MESSAGES)))


def pose_problem(pose: Pose) -> str:
    """Why ``pose`` is no pose: a non-finite value or a quaternion not of unit norm ('')."""
    q = pose.orientation
    values = [pose.position.x, pose.position.y, pose.position.z, q.x, q.y, q.z, q.w]
    norm = math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
    if all(math.isfinite(v) for v in values) and abs(norm - 1.0) <= UNIT_TOLERANCE:
        return ''
    return f'pose {values} must be finite, the quaternion a unit one (|q| = {norm:g})'


def body_twist(twist: Twist, yaw: float) -> tuple[float, float, float]:
    """
    Return the planar body twist (vx, vy, wz) of a world-frame ``twist`` at heading ``yaw``.

    ValueError naming a non-zero component off the ground plane (linear.z, angular.x/y).
    """
    values = _twist_values(twist)
    for axis, value in zip(TWIST_AXES, values):
        if axis in ('linear.z', 'angular.x', 'angular.y') and value != 0.0:
            raise ValueError(f'twist.{axis} = {value!r}: a robot moves on the ground plane '
                             '(linear x, y and angular z only)')
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * values[0] + s * values[1], -s * values[0] + c * values[1], values[5])


class SimulationApi:
    """The simulation_interfaces services and action of a simulator, on ``server``."""

    def __init__(self, simulator: ApiSimulator, server: Node) -> None:
        """Serve on ``server`` (the simulator's service node, in its namespace)."""
        self.simulator = simulator
        self._features: set[int] = set()
        self._stopped_at: int | None = None  # step count at STATE_STOPPED (None: not stopped)
        self._group = ReentrantCallbackGroup()
        self._server = server
        self._serve(GetSimulatorFeatures, 'get_simulator_features', self._on_features, ())
        self._serve(GetSimulationState, 'get_simulation_state', self._on_get_state,
                    (F.SIMULATION_STATE_GETTING,))
        self._serve(SetSimulationState, 'set_simulation_state', self._on_set_state,
                    (F.SIMULATION_STATE_SETTING, F.SIMULATION_STATE_PAUSE))
        self._serve(StepSimulation, 'step_simulation', self._on_step,
                    (F.STEP_SIMULATION_SINGLE, F.STEP_SIMULATION_MULTIPLE))
        self._serve(ResetSimulation, 'reset_simulation', self._on_reset,
                    (F.SIMULATION_RESET, F.SIMULATION_RESET_TIME, F.SIMULATION_RESET_STATE)
                    + ((F.SIMULATION_RESET_SPAWNED,) if simulator.spawns else ()))
        self._serve(GetEntities, 'get_entities', self._on_entities, ())
        self._serve(GetEntityState, 'get_entity_state', self._on_get_entity,
                    (F.ENTITY_STATE_GETTING,))
        self._serve(SetEntityState, 'set_entity_state', self._on_set_entity,
                    (F.ENTITY_STATE_SETTING,))
        if simulator.spawns:
            self._serve(SpawnEntity, 'spawn_entity', self._on_spawn,
                        (F.SPAWNING, F.SPAWNING_RESOURCE_STRING))
            self._serve(DeleteEntity, 'delete_entity', self._on_delete, (F.DELETING,))
        self._action = ActionServer(server, SimulateSteps, 'simulate_steps', self._execute_steps,
                                    goal_callback=lambda _: GoalResponse.ACCEPT,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT,
                                    callback_group=self._group)
        self._features.add(F.STEP_SIMULATION_ACTION)

    def destroy(self) -> None:
        """Destroy the action server (a node's destroy_node leaves its waitables alive)."""
        self._action.destroy()

    @property
    def features(self) -> list[int]:
        """Return the SimulatorFeatures values of the interfaces served, sorted."""
        return sorted(self._features)

    @property
    def spawn_formats(self) -> list[str]:
        """Return the formats SpawnEntity takes (none without spawning)."""
        return [fleet.SPAWN_FORMAT] if self.simulator.spawns else []

    def _serve(self, srv_type: Any, name: str, callback: Callable[[Any, Any], Any],
               features: tuple[int, ...]) -> None:
        self._server.create_service(srv_type, name, callback, callback_group=self._group)
        self._features.update(features)

    # --- simulator ------------------------------------------------------------------------
    def _on_features(self, _: Any, response: Any) -> Any:
        response.features = SimulatorFeatures(features=self.features,
                                              spawn_formats=self.spawn_formats,
                                              custom_info=CUSTOM_INFO)
        return response

    def state(self) -> int:
        """Return the SimulationState: stopped (paused at the reset), paused or playing."""
        if not self.simulator.paused:
            return SimulationState.STATE_PLAYING
        if self._stopped_at == self.simulator.sim.step_count:
            return SimulationState.STATE_STOPPED
        return SimulationState.STATE_PAUSED

    def _on_get_state(self, _: Any, response: Any) -> Any:
        response.state = SimulationState(state=self.state())
        response.result = result(Result.RESULT_OK)
        return response

    def _on_set_state(self, request: Any, response: Any) -> Any:
        response.result = self._set_state(request.state.state)
        return response

    def _set_state(self, target: int) -> Result:
        """Go to ``target``; QUITTING is refused (stop the process: it is a ROS node)."""
        current = self.state()
        names = {SimulationState.STATE_STOPPED: 'stopped', SimulationState.STATE_PLAYING:
                 'playing', SimulationState.STATE_PAUSED: 'paused'}
        if target not in names:
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'set_simulation_state: state = {target} is not supported (only '
                          'STOPPED 0, PLAYING 1, PAUSED 2; to quit, stop the process)')
        if target == current:
            return result(SetSimulationState.Response.ALREADY_IN_TARGET_STATE,
                          f'set_simulation_state: already {names[target]}')
        if target == SimulationState.STATE_PAUSED and current == SimulationState.STATE_STOPPED:
            return result(SetSimulationState.Response.INCORRECT_TRANSITION,
                          'set_simulation_state: stopped -> paused is not a transition: '
                          'play, or step the stopped simulation')
        fault = self.simulator.sim.fault
        if target == SimulationState.STATE_PLAYING and fault:
            return result(SetSimulationState.Response.STATE_TRANSITION_ERROR,
                          f'set_simulation_state: cannot play: {fault}; stop (reset) first')
        self.simulator.set_paused(target != SimulationState.STATE_PLAYING)
        if target == SimulationState.STATE_STOPPED:
            with self.simulator.lock:
                self._reset_all()
                self._stopped_at = self.simulator.sim.step_count
        else:
            self._stopped_at = None
        return result(Result.RESULT_OK)

    def _on_step(self, request: Any, response: Any) -> Any:
        steps = request.steps
        done, refused, fault = self.simulator.run_steps(
            steps, refusal=step_refusal('step_simulation'))
        response.result = self._steps_result('step_simulation', steps, done, refused, fault)
        return response

    @staticmethod
    def _steps_result(service: str, steps: int, done: int, refused: str, fault: str) -> Result:
        """OK when all ``steps`` were done; else why not: refused, a fault, or set playing."""
        if refused:
            return result(Result.RESULT_OPERATION_FAILED, refused)
        if fault:
            return result(Result.RESULT_OPERATION_FAILED, f'{service}: stopped after {done} of '
                          f'{steps} steps: {fault}; reset first')
        if done < steps:
            return result(Result.RESULT_OPERATION_FAILED, f'{service}: interrupted after {done} '
                          f'of {steps} steps (the simulation was set playing)')
        return result(Result.RESULT_OK)

    def _execute_steps(self, goal: Any) -> Any:
        """
        Run a SimulateSteps goal; feedback after every step, or every chunk for long goals.

        Goals of up to FEEDBACK_MESSAGES steps get feedback after each complete step; longer
        ones about FEEDBACK_MESSAGES times (:func:`feedback_every`), the last at the end. A
        cancel stops at the next feedback (result OK, "canceled after N of M steps").
        """
        steps = goal.request.steps
        outcome = SimulateSteps.Result()

        def progress(done: int) -> bool:
            goal.publish_feedback(SimulateSteps.Feedback(completed_steps=done,
                                                         remaining_steps=steps - done))
            return not goal.is_cancel_requested

        done, refused, fault = self.simulator.run_steps(
            steps, progress, chunk=feedback_every(steps), refusal=step_refusal('simulate_steps'))
        if goal.is_cancel_requested and not refused:
            outcome.result = result(Result.RESULT_OK, f'simulate_steps: canceled after {done} '
                                    f'of {steps} steps')
            goal.canceled()
            return outcome
        outcome.result = self._steps_result('simulate_steps', steps, done, refused, fault)
        if outcome.result.result == Result.RESULT_OK:
            goal.succeed()
        else:
            goal.abort()
        return outcome

    def _on_reset(self, request: Any, response: Any) -> Any:
        scope = request.scope or ResetSimulation.Request.SCOPE_ALL
        response.result = self._reset(scope)
        return response

    def _reset(self, scope: int) -> Result:
        """Reset the time, the robots' state and/or remove the spawned robots (``scope`` bits)."""
        r = ResetSimulation.Request
        spawns = self.simulator.spawns
        if scope != r.SCOPE_ALL and scope & r.SCOPE_SPAWNED and not spawns:
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'reset_simulation: scope = {scope}: SCOPE_SPAWNED (4) is not '
                          'supported: this simulator spawns nothing')
        if scope != r.SCOPE_ALL and scope & ~(r.SCOPE_TIME | r.SCOPE_STATE | r.SCOPE_SPAWNED):
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'reset_simulation: scope = {scope}: unknown bits (known: TIME 1, '
                          'STATE 2, SPAWNED 4, ALL 255)')
        reset_time = bool(scope & r.SCOPE_TIME)
        if reset_time and self.simulator.following:
            return result(Result.RESULT_OPERATION_FAILED,
                          'reset_simulation: the time follows /clock and cannot be reset')
        with self.simulator.lock:
            if spawns and scope & r.SCOPE_SPAWNED:
                self.simulator.remove_spawned()
            self.simulator.reset_simulation(reset_state=bool(scope & r.SCOPE_STATE),
                                            reset_time=reset_time)
        return result(Result.RESULT_OK)

    def _reset_all(self) -> None:
        """Reset as if started again: spawned robots removed, the state and time reset."""
        with self.simulator.lock:
            if self.simulator.spawns:
                self.simulator.remove_spawned()
            self.simulator.reset_simulation(reset_state=True, reset_time=True)

    # --- entities -------------------------------------------------------------------------
    def _on_entities(self, request: Any, response: Any) -> Any:
        filters = request.filters
        if filters.categories or filters.tags.tags or filters.bounds.type or filters.bounds.points:
            response.result = result(Result.RESULT_FEATURE_UNSUPPORTED,
                                     'get_entities: only the name filter is supported '
                                     '(categories, tags and bounds are not)')
            return response
        try:
            pattern = re.compile(filters.filter)
        except re.error as err:
            response.result = result(Result.RESULT_OPERATION_FAILED,
                                     f'get_entities: filter = {filters.filter!r}: {err}')
            return response
        response.entities = [name for name in self.simulator.entities() if pattern.search(name)]
        response.result = result(Result.RESULT_OK)
        return response

    def _not_found(self, entity: str, service: str) -> Result:
        names = self.simulator.entities()
        known = ', '.join(map(repr, names[:10])) + (', ...' if len(names) > 10 else '')
        return result(Result.RESULT_NOT_FOUND,
                      f'{service}: entity = {entity!r}: no such entity (entities: {known})')

    def _on_get_entity(self, request: Any, response: Any) -> Any:
        try:
            time_ns, (position, quaternion), (linear, angular) = \
                self.simulator.entity_ground_truth(request.entity)
        except KeyError:
            response.result = self._not_found(request.entity, 'get_entity_state')
            return response
        state = response.state
        state.header.stamp = conv.stamp(time_ns)
        state.header.frame_id = self.simulator.world_frame
        state.pose = Pose(position=Point(x=position[0], y=position[1], z=position[2]),
                          orientation=Quaternion(x=quaternion[0], y=quaternion[1],
                                                 z=quaternion[2], w=quaternion[3]))
        state.twist = Twist(linear=Vector3(**_xyz(rotate(quaternion, linear))),
                            angular=Vector3(**_xyz(rotate(quaternion, angular))))
        response.result = result(Result.RESULT_OK)
        return response

    def _on_set_entity(self, request: Any, response: Any) -> Any:
        response.result = self._set_entity(request.entity, request.state)
        return response

    def _set_entity(self, entity: str, state: Any) -> Result:
        """
        Teleport ``entity`` to ``state.pose`` moving with ``state.twist`` (both in the world).

        The twist is turned into the body frame of the new pose and set with the model's
        declared ``with_twist``; a component the kind cannot have is refused by name.
        """
        service = 'set_entity_state'
        frame = state.header.frame_id
        if frame not in ('', self.simulator.world_frame):
            return result(Result.RESULT_OPERATION_FAILED,
                          f'{service}: state.header.frame_id = {frame!r}: only the world frame '
                          f'{self.simulator.world_frame!r} (or empty) is known')
        problem = pose_problem(state.pose)
        if problem:
            return result(SetEntityState.Response.INVALID_POSE, f'{service}: {problem}')
        twist = state.twist
        if not all(math.isfinite(v) for v in _twist_values(twist)):
            return result(Result.RESULT_OPERATION_FAILED,
                          f'{service}: twist {_twist_values(twist)} must be finite')
        try:
            body = body_twist(twist, conv.yaw_from_quaternion(state.pose.orientation))
        except ValueError as err:
            return result(Result.RESULT_FEATURE_UNSUPPORTED, f'{service}: {err}')
        try:
            problem = self.simulator.set_entity_state(entity, state.pose, body)
        except KeyError:
            return self._not_found(entity, service)
        except ValueError as err:
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'{service}: twist {_twist_values(twist)} is (vx, vy, wz) = '
                          f'{tuple(round(v, 12) for v in body)} in the body frame: {err}')
        if problem:
            return result(SetEntityState.Response.INVALID_POSE, f'{service}: {problem}')
        return result(Result.RESULT_OK)

    # --- spawning (a fleet) ---------------------------------------------------------------
    def _on_spawn(self, request: Any, response: Any) -> Any:
        response.result, response.entity_name = self._spawn(request)
        return response

    def _spawn(self, request: Any) -> tuple[Result, str]:
        """
        Add the robot of ``request.uri`` (or its ``resource_string``) at ``initial_pose``.

        Its name is ``name`` (or ``entity_namespace``, which is the robot's namespace and so
        must be the name when both are given); an empty or taken name with
        ``allow_renaming`` gets a generated one.
        """
        service, codes = 'spawn_entity', SpawnEntity.Response
        namespace = request.entity_namespace.strip('/')
        if '/' in namespace:
            return result(codes.NAMESPACE_INVALID,
                          f'{service}: entity_namespace = {request.entity_namespace!r}: a robot '
                          "has one namespace level, its name (no '/' inside)"), ''
        name = request.name or namespace
        if namespace and name != namespace:
            return result(codes.NAMESPACE_INVALID,
                          f'{service}: entity_namespace = {request.entity_namespace!r}: the '
                          f'namespace of a robot is its name {name!r}: give the same, or '
                          'leave it empty'), ''
        if not name and not request.allow_renaming:
            return result(codes.NAME_INVALID, f'{service}: name is empty and allow_renaming '
                                              'is false: give a name, or allow renaming'), ''
        pose = request.initial_pose
        frame = pose.header.frame_id
        if frame not in ('', self.simulator.world_frame):
            return result(codes.INVALID_POSE,
                          f'{service}: initial_pose.header.frame_id = {frame!r}: only the '
                          f'world frame {self.simulator.world_frame!r} (or empty) is '
                          'known'), ''
        problem = pose_problem(pose.pose)
        if problem:
            return result(codes.INVALID_POSE, f'{service}: initial_{problem}'), ''
        try:
            robot = fleet.read_robot(request.uri, request.resource_string)
            name = self.simulator.spawn(name, robot, pose.pose,
                                        rename=request.allow_renaming and not namespace)
        except fleet.SpawnError as err:
            return result(SPAWN_CODES[err.reason], f'{service}: {err}'), ''
        return result(Result.RESULT_OK), name

    def _on_delete(self, request: Any, response: Any) -> Any:
        try:
            self.simulator.delete(request.entity)
        except KeyError:
            response.result = self._not_found(request.entity, 'delete_entity')
            return response
        response.result = result(Result.RESULT_OK)
        return response


def _xyz(v: Sequence[float]) -> dict[str, float]:
    return {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}


def _twist_values(twist: Twist) -> list[float]:
    return [twist.linear.x, twist.linear.y, twist.linear.z,
            twist.angular.x, twist.angular.y, twist.angular.z]
