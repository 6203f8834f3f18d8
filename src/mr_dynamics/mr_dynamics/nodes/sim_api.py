# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The standard simulator API (``simulation_interfaces``) served by the simulator of one robot.

Each handler is registered with the features it implements, so GetSimulatorFeatures lists
exactly what is served. The handlers are thin: they call the simulator node's public methods.
"""

from __future__ import annotations

import math
import re
from typing import Any, Callable, Sequence

from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import GetEntities, GetEntityState, GetSimulationState, \
    GetSimulatorFeatures, ResetSimulation, SetEntityState, SetSimulationState, StepSimulation

from ..ros import conversions as conv

F = SimulatorFeatures
#: What GetSimulatorFeatures' custom_info points to.
CUSTOM_INFO = ('mr_dynamics simulator: see README.md, section "Simulator", the '
               'simulation_interfaces services (one robot; the fleet does not serve them)')
UNIT_TOLERANCE = 1e-6  # largest | |q| - 1 | a SetEntityState quaternion may have


def rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """Rotate vector ``v`` by the unit quaternion ``q`` = (x, y, z, w)."""
    x, y, z, w = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def result(code: int, message: str = '') -> Result:
    """Return a simulation_interfaces Result."""
    return Result(result=code, error_message=message)


class SimulationApi:
    """The simulation_interfaces services and action of a SimulatorNode, on ``server``."""

    def __init__(self, simulator: Any, server: Node) -> None:
        """Serve on ``server`` (the simulator's service node, in its namespace)."""
        self.simulator = simulator
        self.entity = simulator.get_namespace().strip('/') or simulator.get_name()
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
                    (F.SIMULATION_RESET, F.SIMULATION_RESET_TIME, F.SIMULATION_RESET_STATE))
        self._serve(GetEntities, 'get_entities', self._on_entities, ())
        self._serve(GetEntityState, 'get_entity_state', self._on_get_entity,
                    (F.ENTITY_STATE_GETTING,))
        self._serve(SetEntityState, 'set_entity_state', self._on_set_entity,
                    (F.ENTITY_STATE_SETTING,))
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

    def _serve(self, srv_type: Any, name: str, callback: Callable[[Any, Any], Any],
               features: tuple[int, ...]) -> None:
        self._server.create_service(srv_type, name, callback, callback_group=self._group)
        self._features.update(features)

    # --- simulator ------------------------------------------------------------------------
    def _on_features(self, _: Any, response: Any) -> Any:
        response.features = SimulatorFeatures(features=self.features, spawn_formats=[],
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
                self.simulator.reset_simulation(reset_state=True, reset_time=True)
                self._stopped_at = self.simulator.sim.step_count
        else:
            self._stopped_at = None
        return result(Result.RESULT_OK)

    def _on_step(self, request: Any, response: Any) -> Any:
        if not self.simulator.paused:
            response.result = result(Result.RESULT_OPERATION_FAILED,
                                     'step_simulation: the simulation is playing: pause it first')
            return response
        done, error = self.simulator.run_steps(request.steps)
        response.result = result(Result.RESULT_OPERATION_FAILED, error.replace(
            'step:', 'step_simulation:', 1)) if error else result(Result.RESULT_OK)
        return response

    def _execute_steps(self, goal: Any) -> Any:
        steps = goal.request.steps
        outcome = SimulateSteps.Result()
        if not self.simulator.paused:
            outcome.result = result(Result.RESULT_OPERATION_FAILED,
                                    'simulate_steps: the simulation is playing: pause it first')
            goal.abort()
            return outcome

        def progress(done: int) -> bool:
            goal.publish_feedback(SimulateSteps.Feedback(completed_steps=done,
                                                         remaining_steps=steps - done))
            return not goal.is_cancel_requested

        done, error = self.simulator.run_steps(steps, progress)
        if goal.is_cancel_requested:
            outcome.result = result(Result.RESULT_OK, f'simulate_steps: canceled after {done} '
                                    f'of {steps} steps')
            goal.canceled()
        elif error:
            outcome.result = result(Result.RESULT_OPERATION_FAILED,
                                    error.replace('step:', 'simulate_steps:', 1))
            goal.abort()
        else:
            outcome.result = result(Result.RESULT_OK)
            goal.succeed()
        return outcome

    def _on_reset(self, request: Any, response: Any) -> Any:
        scope = request.scope or ResetSimulation.Request.SCOPE_ALL
        response.result = self._reset(scope)
        return response

    def _reset(self, scope: int) -> Result:
        """Reset the time and/or the robot's state; spawned entities: none, refused."""
        r = ResetSimulation.Request
        if scope != r.SCOPE_ALL and scope & r.SCOPE_SPAWNED:
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'reset_simulation: scope = {scope}: SCOPE_SPAWNED (4) is not '
                          'supported: this simulator spawns nothing')
        if scope != r.SCOPE_ALL and scope & ~(r.SCOPE_TIME | r.SCOPE_STATE):
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'reset_simulation: scope = {scope}: unknown bits (known: TIME 1, '
                          'STATE 2, ALL 255)')
        reset_time = bool(scope & r.SCOPE_TIME)
        if reset_time and self.simulator.following:
            return result(Result.RESULT_OPERATION_FAILED,
                          'reset_simulation: the time follows /clock and cannot be reset')
        self.simulator.reset_simulation(reset_state=bool(scope & r.SCOPE_STATE),
                                        reset_time=reset_time)
        return result(Result.RESULT_OK)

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
        response.entities = [self.entity] if pattern.search(self.entity) else []
        response.result = result(Result.RESULT_OK)
        return response

    def _not_found(self, entity: str, service: str) -> Result | None:
        if entity == self.entity:
            return None
        return result(Result.RESULT_NOT_FOUND,
                      f'{service}: entity = {entity!r}: no such entity (only {self.entity!r})')

    def _on_get_entity(self, request: Any, response: Any) -> Any:
        missing = self._not_found(request.entity, 'get_entity_state')
        if missing is not None:
            response.result = missing
            return response
        time_ns, (position, quaternion), (linear, angular) = self.simulator.ground_truth()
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
        response.result = self._not_found(request.entity, 'set_entity_state') or \
            self._set_entity(request.state)
        return response

    def _set_entity(self, state: Any) -> Result:
        """Teleport to ``state.pose`` and stop; a non-zero twist cannot be set (refused)."""
        pose, twist = state.pose, state.twist
        q = pose.orientation
        values = [pose.position.x, pose.position.y, pose.position.z, q.x, q.y, q.z, q.w]
        velocity = [twist.linear.x, twist.linear.y, twist.linear.z,
                    twist.angular.x, twist.angular.y, twist.angular.z]
        norm = math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
        if not all(math.isfinite(v) for v in values + velocity) or \
                abs(norm - 1.0) > UNIT_TOLERANCE:
            return result(SetEntityState.Response.INVALID_POSE,
                          f'set_entity_state: pose {values} and twist {velocity} must be finite, '
                          f'the quaternion a unit one (|q| = {norm:g})')
        if any(v != 0.0 for v in velocity):
            return result(Result.RESULT_FEATURE_UNSUPPORTED,
                          f'set_entity_state: twist {velocity}: only a zero twist (stop) can '
                          'be set')
        problem = self.simulator.teleport(pose, zero_velocity=True)
        if problem:
            return result(SetEntityState.Response.INVALID_POSE,
                          problem.replace('set_pose:', 'set_entity_state:', 1))
        return result(Result.RESULT_OK)


def _xyz(v: Sequence[float]) -> dict[str, float]:
    return {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}
