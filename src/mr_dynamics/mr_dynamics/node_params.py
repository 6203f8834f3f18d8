# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The nodes' own parameters: one schema per node, on the model parameters' machinery (no ROS).

Each field declares its default, unit, description and allowed values once; ``ros/params.py``
declares them to ROS from here (description, range, read-only), validation happens in
``ParamsBase.__post_init__``, and ``tools/params_doc.py`` writes the README tables from the same
declarations. Besides :func:`~mr_dynamics.params.param` (numbers) and
:func:`~mr_dynamics.params.choice`, nodes need flags, integers, strings and lists.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from .integrators import METHODS
from .params import choice, param, ParamsBase
from .simulation import TIMEOUT_BEHAVIORS
from .wheel_servo import DEFAULT_TIME_CONSTANT


def _field(kind: str, default: Any, unit: str, description: str,
           check: Callable[[str, Any], Any], **extra: Any) -> Any:
    meta = {'kind': kind, 'unit': unit, 'description': description, 'check': check, **extra}
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def flag(default: bool, description: str) -> Any:
    """Declare a true/false parameter."""
    def check(where: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise ValueError(f'{where} = {value!r}: must be true or false')
        return value
    return _field('flag', default, '', description, check, range='true | false')


def integer(default: int, unit: str, description: str, *, ge: int, le: int) -> Any:
    """Declare an integer parameter in [ge, le]."""
    def check(where: str, value: Any) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or not ge <= value <= le:
            raise ValueError(f'{where} = {value!r}: must be an integer in [{ge}, {le}]')
        return value
    return _field('integer', default, unit, description, check, ge=ge, le=le,
                  range=f'integer {ge} to {le}')


def port(default: int, description: str) -> Any:
    """Declare a TCP port: 0 (off) or an unprivileged port, 1024 to 65535."""
    def check(where: str, value: Any) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or not (
                value == 0 or 1024 <= value <= 65535):
            raise ValueError(f'{where} = {value!r}: must be 0 (off) or a port in [1024, 65535]')
        return value
    return _field('integer', default, '', description, check, ge=0, le=65535,
                  range='0 or 1024 to 65535')


def text(default: str, description: str) -> Any:
    """Declare a string parameter (a topic, a frame, a path)."""
    def check(where: str, value: Any) -> str:
        if not isinstance(value, str):
            raise ValueError(f'{where} = {value!r}: must be a string')
        return value
    return _field('text', default, '', description, check, range='string')


def names(description: str) -> Any:
    """Declare a list of distinct non-empty strings (empty: the model's defaults)."""
    def check(where: str, value: Any) -> tuple[str, ...]:
        items = tuple(value) if isinstance(value, (list, tuple)) else None
        if items is None or not all(isinstance(v, str) and v for v in items) or \
                len(set(items)) != len(items):
            raise ValueError(f'{where} = {value!r}: must be a list of distinct names')
        return items
    return _field('names', (), '', description, check, range='list of names')


def numbers(default: tuple[float, ...], unit: str, description: str, *,
            ge: float = -math.inf) -> Any:
    """Declare a fixed-length list of finite numbers, each >= ``ge``."""
    length = len(default)

    def check(where: str, value: Any) -> tuple[float, ...]:
        ok = isinstance(value, (list, tuple)) and len(value) == length and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            and v >= ge for v in value)
        if not ok:
            bound = f' >= {ge:g}' if math.isfinite(ge) else ''
            raise ValueError(f'{where} = {list(value) if isinstance(value, tuple) else value!r}'
                             f': must be {length} finite numbers{bound} [{unit}]')
        return tuple(float(v) for v in value)
    bound = f', each >= {ge:g}' if math.isfinite(ge) else ''
    return _field('numbers', default, unit, description, check, length=length, ge=ge,
                  range=f'{length} numbers{bound}')


MODES = ('realtime', 'fast', 'lockstep')
MIN_DT = 1e-6  # [s]: the smallest step the node takes


@dataclasses.dataclass(frozen=True)
class RobotNodeParams(ParamsBase):
    """Where a node that loads a robot finds it (the robot itself comes from ``model.*``)."""

    robot_file: str = text('', 'robot YAML read when no model.* parameters are given '
                           '(empty: the installed diff_drive.yaml)')
    joints: tuple[str, ...] = names("wheel joint names in the model's wheel order (empty: "
                                    "the model's names)")


@dataclasses.dataclass(frozen=True)
class SimulatorParams(RobotNodeParams):
    """Parameters of the ``simulator`` node."""

    SECTION = 'simulator'
    dt: float = param(0.001, 's', 'integration step (sim time counts whole nanoseconds)',
                      ge=MIN_DT)
    integrator: str = choice('rk4', METHODS, 'integration method')
    unstable_dt: str = choice('error', ('error', 'warn'), "a dt beyond the integrator's "
                              'stability limit for this robot: refuse to start, or warn')
    mode: str = choice('realtime', MODES, 'realtime: paced on wall time; fast: as fast as '
                       'possible; lockstep: paused, advanced by the step service')
    real_time_factor: float = param(1.0, '1', 'sim seconds per wall second (realtime mode)',
                                    gt=0.0)
    command_timeout: float = param(0.5, 's', 'a command older than this (sim time) triggers '
                                   'the watchdog', gt=0.0)
    timeout_behavior: str = choice('brake', TIMEOUT_BEHAVIORS, 'what the watchdog does: brake '
                                   '(stop the wheels within the actuator limits) or coast '
                                   '(zero input)')
    velocity_commands: bool = flag(True, 'take velocity joint commands (the wheel-speed servo) '
                                   'on joint_commands_topic')
    velocity_servo_time_constant: float = param(DEFAULT_TIME_CONSTANT, 's', 'closed-loop time '
                                                'constant of the PI wheel-speed servo', gt=0.0)
    velocity_servo_gain: float = param(0.0, 'input unit per rad/s', 'fixed proportional gain '
                                       'of the wheel-speed servo (0: derived from the time '
                                       'constant and the wheel inertia)', ge=0.0)
    initial_pose: tuple[float, ...] = numbers((0.0, 0.0, 0.0), 'm, m, rad', 'x, y, yaw in the '
                                              'world frame')
    publish_rate: float = param(100.0, 'Hz', 'odom, joint_states, TF, ground_truth and '
                                'robot_state rate (sim time)', gt=0.0)
    clock_publish_rate: float = param(1000.0, 'Hz', '/clock rate (sim time)', gt=0.0)
    fast_clock_wall_rate: float = param(1000.0, 'Hz', 'fast mode: /clock at most this often '
                                        'per wall second (each message carries the exact sim '
                                        'time of its step; 0: at every clock_publish_rate '
                                        'tick)', ge=0.0)
    publish_clock: bool = flag(True, 'publish /clock; false: follow the /clock of another '
                               'simulator (realtime and fast modes)')
    tf_frame_prefix: str = text('', 'prefix of the odom and base frames (multi-robot), e.g. '
                                'robot1/')
    odom_frame_id: str = text('odom', 'odometry frame')
    base_frame_id: str = text('base_link', 'robot frame')
    world_frame_id: str = text('world', 'ground-truth frame')
    enable_odom_tf: bool = flag(True, 'broadcast odom -> base_link on /tf')
    publish_robot_description: bool = flag(True, 'publish the URDF on robot_description and its '
                                           'fixed joints on /tf_static (both transient local, '
                                           'as robot_state_publisher; links prefixed with '
                                           'tf_frame_prefix); false where '
                                           'robot_state_publisher runs')
    publish_wheel_tf: bool = flag(False, 'broadcast the wheel and steering links on /tf '
                                  "(the URDF's joints at the joint_states positions, same "
                                  'stamp), for set-ups without robot_state_publisher')
    pose_covariance_diagonal: tuple[float, ...] = numbers(
        (1e-3,) * 6, 'SI', 'Odometry pose covariance diagonal (x, y, z, rotX, rotY, rotZ)',
        ge=0.0)
    twist_covariance_diagonal: tuple[float, ...] = numbers(
        (1e-3,) * 6, 'SI', 'Odometry twist covariance diagonal (x, y, z, rotX, rotY, rotZ)',
        ge=0.0)
    encoder_resolution: int = integer(0, 'ticks per revolution', 'wheel encoder resolution: '
                                      'joint_states positions and odometry read whole ticks, '
                                      'velocities are derived from them; 0: exact', ge=0,
                                      le=2**30)
    joint_velocity_noise: float = param(0.0, 'rad/s', 'standard deviation of Gaussian noise on '
                                        'the joint_states wheel velocities', ge=0.0)
    odometry_twist_noise: tuple[float, ...] = numbers(
        (0.0, 0.0), 'm/s, rad/s', 'standard deviations of Gaussian noise on the odom twist '
        '(linear, angular)', ge=0.0)
    sensor_seed: int = integer(0, '', 'seed of the sensor noise (the same seed, the same noise)',
                               ge=0, le=2**31 - 1)
    joint_commands_topic: str = text('/robot_joint_commands', 'JointStateTopicSystem command '
                                     'topic (effort, or velocity, by joint name)')
    hardware_joint_states_topic: str = text('/robot_joint_states', 'JointStateTopicSystem '
                                            'state topic (sensor-data QoS); empty: off')
    loop_priority: int = integer(0, '', 'SCHED_FIFO priority of the realtime loop thread '
                                 "(needs CAP_SYS_NICE); its steps' messages are then "
                                 'published by a thread of their own; 0: normal scheduling',
                                 ge=0, le=99)
    fleet_file: str = text('', 'a fleet file (robots: name, robot file, initial_pose): simulate '
                           'every robot of it in this process, each in its own namespace')
    cmd_vel_bridge: bool = flag(False, 'host the cmd_vel bridge in this process (node '
                                'cmd_vel_bridge, same namespace and parameters), ticked before '
                                'each step with the exact state: its commands act at the same '
                                'sim times in every mode (realtime, fast, lockstep)')
    foxglove_port: int = port(8765, 'Foxglove WebSocket port of the live view (ws://'
                              'foxglove_host:port; the robot, or every robot of a fleet: TF, '
                              'odometry, joints, URDF, path); 0: off; a taken port only warns')
    foxglove_host: str = text('127.0.0.1', 'address the Foxglove view binds (0.0.0.0: every '
                              'interface)')

    def rates_above_the_step_rate(self) -> list[str]:
        """Name the publishing rates above 1/dt (they are published at every step)."""
        return [f'{name} = {getattr(self, name):g} Hz' for name in
                ('publish_rate', 'clock_publish_rate') if getattr(self, name) * self.dt > 1.0]
