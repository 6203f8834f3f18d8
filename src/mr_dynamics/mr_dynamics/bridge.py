# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The cmd_vel bridge's logic without ROS: parameters, sim-time bookkeeping, state prediction.

The bridge (``nodes/cmd_vel_bridge_node.py``) ticks on a clock (``/clock`` on sim time) and
acts on the simulator's ``robot_state``. Both carry sim time, and both can go wrong:

* the clock jumps back when a simulator restarts, or is reset with ``reset_time``:
  :class:`Timeline` reports the jump and the bridge starts over on the new timeline;
* the clock jumps back and forth when two nodes publish ``/clock``: the timeline is not
  ``steady`` and the bridge waits;
* ``robot_state`` is stamped on another timeline than the clock (a simulator that does not
  follow ``/clock``, two clocks, a bridge on wall time): :meth:`Timeline.agrees` is false and
  the bridge stops commanding until the stamps agree again.

Between ``robot_state`` messages, :class:`StatePredictor` advances the last measured state by
replaying the inputs the bridge sent, each applied ``transport_delay`` after sending.
"""

from __future__ import annotations

from collections import deque
import dataclasses
import enum
import math
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import integrators
from .balance import TwistBalance
from .control import (AXES, AxisLimits, default_gain, InverseDynamicsController,
                      with_default_acceleration)
from .models.base import FloatArray, Model
from .models.one_wheel import OneWheel
from .node_params import flag, RobotNodeParams, text
from .params import choice, param

MAX_RATE = 10_000.0
"""Highest wheel command rate [Hz]: ten commands per 1 ms simulator step is already useless."""

MAX_TICK = 0.1
"""Longest interval one tick integrates [s] (after a pause, or a forward jump of the clock)."""

PREDICTION_STEP_NS = 1_000_000
"""Longest step of the state prediction [ns] (the simulator's default dt)."""

STEADY_READINGS = 10
"""Clock readings without a jump back after which a clock that jumped twice counts as steady."""

AXIS_UNITS = ('m/s', 'm/s', 'rad/s')

CMD_VEL_TYPES = {False: 'geometry_msgs/msg/Twist', True: 'geometry_msgs/msg/TwistStamped'}


@dataclasses.dataclass(frozen=True)
class BridgeParams(RobotNodeParams):
    """The bridge's scalar parameters (per-axis limits and gains: :func:`axis_settings`)."""

    SECTION = 'cmd_vel_bridge'
    enable_stamped_cmd_vel: bool = flag(False, 'cmd_vel is geometry_msgs/TwistStamped '
                                        '(diff_drive_controller style) instead of Twist')
    joint_commands_topic: str = text('/robot_joint_commands', 'where velocity commands go '
                                     '(command_interface: velocity)')
    publish_limited_velocity: bool = flag(False, 'publish the limited reference twist on '
                                          'cmd_vel_out at every tick (as diff_drive_controller '
                                          'does)')
    rate: float = param(1000.0, 'Hz', 'wheel command rate, of sim time', gt=0.0, le=MAX_RATE)
    cmd_vel_timeout: float = param(0.5, 's', 'past it (sim time) the bridge brakes to zero '
                                   'velocity, then stops commanding once stopped', gt=0.0)
    transport_delay: float = param(0.001, 's', 'from sending a wheel command to the simulator '
                                   'applying it, for the state prediction', ge=0.0, le=0.5)
    state_time_tolerance: float = param(0.2, 's', 'largest |robot_state stamp - clock| the '
                                        'bridge acts on (a few robot_state periods plus the '
                                        'transport delay); beyond it, it stops commanding',
                                        gt=0.0)
    command_interface: str = choice('effort', ('effort', 'velocity'), 'effort: wheel torques '
                                    '(or voltages) on wheel_commands by inverse dynamics; '
                                    'velocity: wheel speeds by inverse kinematics on '
                                    'joint_commands_topic, for the velocity servo of the '
                                    'simulator')

    def validate(self) -> None:
        """Check that the tolerance covers the transport delay."""
        if not self.transport_delay < self.state_time_tolerance:
            raise ValueError(f'{self.SECTION}.transport_delay = {self.transport_delay!r}: must '
                             f'be < state_time_tolerance = {self.state_time_tolerance!r} [s]')

    @property
    def period_ns(self) -> int:
        """Tick period [ns]."""
        return int(round(1e9 / self.rate))

    def ns(self, seconds: float) -> int:
        """``seconds`` in integer nanoseconds."""
        return int(round(seconds * 1e9))


# --- per-axis limits and gains ---------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class AxisSettings:
    """Limits and gains of one twist axis, defaults filled in."""

    limits: AxisLimits
    gain: float           # velocity feedback [1/s]
    integral_gain: float  # [1/s²]


AXIS_PARAMETERS: dict[str, tuple[str, str]] = {
    'max_velocity': ('largest velocity (NaN: what the actuators sustain, reachable_velocity; '
                     'inf: none)', '> 0'),
    'min_velocity': ('lowest velocity (NaN: -max_velocity)', '<= 0'),
    'max_acceleration': ('speeding-up limit (NaN: 2.5 m/s², 3.2 rad/s² as in Nav2 '
                         'velocity_smoother, at most half what the actuators give)', '> 0'),
    'max_deceleration': ('slowing-down limit (NaN: max_acceleration)', '> 0'),
    'feedback_gain': ('velocity feedback (NaN: 50, less if the actuators cannot deliver it)',
                      '>= 0 and finite'),
    'integral_gain': ('integral gain (NaN: feedback_gain²/4, critically damped)',
                      '>= 0 and finite'),
}
"""Per-axis parameter name -> (description, requirement on a set value)."""

_CHECKS: dict[str, Callable[[float], bool]] = {
    '> 0': lambda value: value > 0.0,
    '<= 0': lambda value: value <= 0.0,
    '>= 0 and finite': lambda value: math.isfinite(value) and value >= 0.0,
}


AXIS_PREFIXES = tuple(f'{axis}.' for axis in AXES)


def unknown_axis_parameters(given: Sequence[str]) -> list[str]:
    """Return the names under an axis prefix (``linear.x.``) that are no per-axis parameter."""
    return sorted(name for name in given if name.startswith(AXIS_PREFIXES)
                  and name.split('.', 2)[2] not in AXIS_PARAMETERS)


def axis_unit(key: str, axis: int) -> str:
    """Return the unit of per-axis parameter ``key`` on twist axis ``axis``."""
    if key.endswith('velocity'):
        return AXIS_UNITS[axis]
    if key.endswith('celeration'):
        return f'{AXIS_UNITS[axis]}²'
    return '1/s' if key == 'feedback_gain' else '1/s²'


def _checked(axis: int, key: str, value: Any) -> float:
    """Return a per-axis value, NaN (unset) or meeting its requirement; else ValueError."""
    requirement = AXIS_PARAMETERS[key][1]
    where = f'{AXES[axis]}.{key} = {value!r}: must be'
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where} a number {requirement} [{axis_unit(key, axis)}], or NaN '
                         '(unset)')
    number = float(value)
    if not (math.isnan(number) or _CHECKS[requirement](number)):
        raise ValueError(f'{where} {requirement} [{axis_unit(key, axis)}], or NaN (unset)')
    return number


def axis_settings(model: Model[Any], axis: int, values: Mapping[str, Any],
                  reachable: float) -> AxisSettings:
    """
    Return the checked limits and gains of twist axis ``axis``, defaults filled in.

    ``values`` are the user's, by AXIS_PARAMETERS name (NaN: unset). Unset velocity limits are
    ±``reachable``, the steady speed the actuators sustain on the axis (inf: none).

    Raises ValueError naming the parameter (``linear.x.max_velocity``) and the value.
    """
    v = {key: _checked(axis, key, values.get(key, math.nan)) for key in AXIS_PARAMETERS}
    max_velocity = reachable if math.isnan(v['max_velocity']) else v['max_velocity']
    limits = with_default_acceleration(AxisLimits(
        max_velocity if math.isfinite(max_velocity) else math.nan, v['min_velocity'],
        v['max_acceleration'], v['max_deceleration']), model, axis)
    gain = default_gain(model, axis) if math.isnan(v['feedback_gain']) else v['feedback_gain']
    integral = gain ** 2 / 4.0 if math.isnan(v['integral_gain']) else v['integral_gain']
    return AxisSettings(limits, gain, integral)


def make_controller(model: Model[Any], axes: Sequence[AxisSettings]
                    ) -> InverseDynamicsController | TwistBalance:
    """
    Return the twist controller for ``model``.

    That is the balance loop for a robot that must be balanced, else inverse dynamics with the
    axes' feedback and integral gains.
    """
    if model.balancing:
        if not isinstance(model, OneWheel):
            raise ValueError(f'{model.kind}: must be balanced, but no balance controller '
                             'exists for this kind')
        return TwistBalance(model)
    return InverseDynamicsController(model, [a.gain for a in axes],
                                     [a.integral_gain for a in axes])


def clipped(target: Sequence[float], limits: Sequence[AxisLimits]
            ) -> list[tuple[str, float, float, str]]:
    """Return (axis, commanded, limited, unit) of each axis of ``target`` beyond its limits."""
    out = []
    for axis, value, lim, unit in zip(AXES, target, limits, AXIS_UNITS):
        limited = lim.clamp_velocity(float(value))
        if limited != value:
            out.append((axis, float(value), limited, unit))
    return out


# --- time ---------------------------------------------------------------------------------
class ClockEvent(enum.Enum):
    """What a clock reading means for the bridge."""

    WAIT = 'wait'  # no tick due (or the clock is not steady)
    TICK = 'tick'  # a tick is due: control and command
    JUMP = 'jump'  # the clock went back: the timeline restarts


class Timeline:
    """
    The bridge's sim-time bookkeeping: tick schedule, jumps back and robot_state stamps.

    Times are integer nanoseconds of the clock the bridge ticks on.
    """

    def __init__(self, period_ns: int, tolerance_ns: int) -> None:
        self.period_ns = period_ns
        self.tolerance_ns = tolerance_ns
        self.now_ns = 0
        self.started = False                   # a reading came
        self.dt = 0.0                          # seconds since the previous tick [s]
        self.jumps = 0                         # jumps back so far
        self.repeated_jump = False             # the last jump came soon after the one before
        self.jumped_from_ns: int | None = None  # clock before the last jump back
        self.jumped_to_ns = 0
        self.agreeing = True                   # robot_state stamps agree with the clock
        self._disagreeing_since: int | None = None
        self._readings = 0                     # readings since the last jump back
        self._next_tick_ns = 0
        self._last_tick_ns: int | None = None

    def read(self, now_ns: int) -> ClockEvent:
        """Take a clock reading [ns]: JUMP if it went back, TICK (``dt`` set) if one is due."""
        self.started = True
        if now_ns < self.now_ns:
            self.repeated_jump = self.jumps > 0 and self._readings < STEADY_READINGS
            self.jumps += 1
            self.jumped_from_ns, self.jumped_to_ns = self.now_ns, now_ns
            self.now_ns, self._readings = now_ns, 0
            self._next_tick_ns, self._last_tick_ns = 0, None
            self.agreeing, self._disagreeing_since = True, None
            return ClockEvent.JUMP
        self.now_ns = now_ns
        self._readings += 1
        jitter = self.period_ns // 4  # a reading this early still ticks
        if not self.steady or now_ns < self._next_tick_ns - jitter:
            return ClockEvent.WAIT
        self._next_tick_ns += self.period_ns  # on schedule: the rate holds on average
        if self._next_tick_ns < now_ns - self.period_ns:  # behind (a pause, a jump): no burst
            self._next_tick_ns = now_ns + self.period_ns
        last, self._last_tick_ns = self._last_tick_ns, now_ns
        self.dt = 0.0 if last is None else min((now_ns - last) * 1e-9, MAX_TICK)
        return ClockEvent.TICK

    @property
    def steady(self) -> bool:
        """
        Whether the clock runs steadily.

        False after two jumps back in quick succession (two clocks), until the clock has run on
        for STEADY_READINGS readings.
        """
        return not self.repeated_jump or self._readings >= STEADY_READINGS

    def agrees(self, stamp_ns: int) -> bool:
        """Whether a robot_state stamp [ns] lies on this clock's timeline, within tolerance."""
        return abs(stamp_ns - self.now_ns) <= self.tolerance_ns

    def acts_on(self, stamp_ns: int) -> bool:
        """
        Whether to act now on a robot_state stamped ``stamp_ns``: whether it agrees.

        Updates ``agreeing``, which turns false only once a disagreement has lasted the
        tolerance, so that one stale message (at start-up, in flight) is skipped, not reported.
        """
        if self.agrees(stamp_ns):
            self.agreeing, self._disagreeing_since = True, None
            return True
        if self._disagreeing_since is None:
            self._disagreeing_since = self.now_ns
        if self.now_ns - self._disagreeing_since > self.tolerance_ns:
            self.agreeing = False
        return False

    def from_before_jump(self, stamp_ns: int) -> bool:
        """
        Whether a robot_state stamp [ns] is one still in flight from before the last jump.

        Such a stamp is ahead of the clock but not beyond the old one, within a tolerance of
        the jump.
        """
        return (self.jumped_from_ns is not None
                and self.now_ns - self.jumped_to_ns <= self.tolerance_ns
                and self.now_ns + self.tolerance_ns < stamp_ns
                <= self.jumped_from_ns + self.tolerance_ns)


class StatePredictor:
    """
    The robot's state at a sim time, predicted from the last measured one.

    The measured state is advanced by replaying the inputs sent (each applied ``delay_ns``
    after sending) through the model, in steps of at most 1 ms. ``history_ns`` is the longest
    prediction (the bridge's state_time_tolerance plus the transport delay); inputs sent
    longer ago are forgotten, but for the one still in force. States are plain lists of floats.
    """

    def __init__(self, model: Model[Any], delay_ns: int, history_ns: int) -> None:
        self._advance = integrators.list_stepper(model, 'rk4')
        self._zero = [0.0] * len(model.input_names)
        self.delay_ns = delay_ns
        self.history_ns = history_ns
        self.reset()

    def reset(self) -> None:
        """Forget the state and the inputs sent (a new timeline)."""
        self.x: list[float] | None = None
        self.x_ns = 0          # time of x [ns]
        self.measured_ns = 0   # stamp of the last measured state [ns]
        self._sent: deque[tuple[int, Sequence[float]]] = deque()

    def measure(self, x: Sequence[float] | FloatArray, stamp_ns: int) -> None:
        """Take a measured state (robot_state, or the host's) and its stamp [ns]."""
        self.x = np.asarray(x, dtype=float).tolist()
        self.x_ns = self.measured_ns = stamp_ns

    def record(self, sent_ns: int, u: Sequence[float]) -> None:
        """Remember an input sent at ``sent_ns``."""
        self._sent.append((sent_ns, u))
        while len(self._sent) > 1 and self._sent[1][0] <= sent_ns - self.history_ns:
            self._sent.popleft()

    def input_at(self, t_ns: int) -> Sequence[float]:
        """Return the input applied at ``t_ns``: the last sent before t - delay, else zero."""
        due = t_ns - self.delay_ns
        for sent_ns, u in reversed(self._sent):
            if sent_ns <= due:
                return u
        return self._zero

    def predict(self, now_ns: int) -> list[float]:
        """Return the state at ``now_ns``, at most ``history_ns`` after the measured one."""
        if self.x is None:
            raise ValueError('predict: no measured state yet')
        if now_ns - self.x_ns > self.history_ns:
            raise ValueError(f'predict: now = {now_ns} ns is more than {self.history_ns} ns '
                             f'after the state at {self.x_ns} ns')
        while self.x_ns < now_ns:
            dt_ns = min(now_ns - self.x_ns, PREDICTION_STEP_NS)
            u = [float(v) for v in self.input_at(self.x_ns)]
            self.x = self._advance(self.x, u, dt_ns * 1e-9)
            self.x_ns += dt_ns
        return self.x


# --- log lines ------------------------------------------------------------------------------
def mismatch_message(stamp_ns: int, now_ns: int, tolerance_ns: int, sim_time: bool) -> str:
    """Say why the bridge stops commanding: robot_state and clock on different timelines."""
    offset = (stamp_ns - now_ns) * 1e-9
    if not sim_time:
        cause = ('the bridge runs on wall time (use_sim_time:=false) but the simulator stamps '
                 'robot_state in sim time')
    else:
        cause = ('a simulator that does not follow /clock (publish_clock:=false on its own '
                 'clock), or two clocks on the graph')
        if offset < 0:
            cause += ', or the simulator stopped publishing robot_state'
    return (f'robot_state.header.stamp = {stamp_ns * 1e-9:.3f} s: {abs(offset):.3f} s '
            f'{"ahead of" if offset > 0 else "behind"} the clock at {now_ns * 1e-9:.3f} s '
            f'(state_time_tolerance {tolerance_ns * 1e-9:g} s); likely cause: {cause}. '
            'Not commanding until they agree')


def agreement_message(stamp_ns: int, now_ns: int) -> str:
    """Say that the bridge commands again: robot_state and the clock agree."""
    return (f'robot_state.header.stamp = {stamp_ns * 1e-9:.3f} s: on the timeline of the '
            f'clock at {now_ns * 1e-9:.3f} s again; commanding')


def jump_message(timeline: Timeline, clock_publishers: int) -> str:
    """Say what the last jump back of ``timeline`` means."""
    before, after = (timeline.jumped_from_ns or 0) * 1e-9, timeline.jumped_to_ns * 1e-9
    if timeline.repeated_jump:
        return (f'/clock = {after:.3f} s: jumps back and forth (last from {before:.3f} s; '
                f'{clock_publishers} publisher(s) on /clock): two clocks? Set '
                'publish_clock:=false on all simulators but one. Not commanding until it runs '
                'steadily')
    return (f'/clock = {after:.3f} s: jumped back from {before:.3f} s (a simulator restarted, '
            'or was reset with reset_time); timeline, prediction and reference reset')


def cmd_vel_type_message(topic: str, publisher: str, published_type: str,
                         stamped: bool) -> str | None:
    """Return the warning for a cmd_vel publisher of a type this bridge ignores, or None."""
    expected = CMD_VEL_TYPES[stamped]
    if published_type == expected:
        return None
    fix = (f'set enable_stamped_cmd_vel:={str(not stamped).lower()}'
           if published_type == CMD_VEL_TYPES[not stamped] else
           f'publish {expected}')
    return (f'{topic}: {publisher} publishes {published_type}, but this bridge subscribes '
            f'{expected} (enable_stamped_cmd_vel = {str(stamped).lower()}): its commands are '
            f'ignored; {fix}')
