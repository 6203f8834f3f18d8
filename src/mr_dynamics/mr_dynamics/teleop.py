# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Keyboard teleoperation without ROS: keys to twist directions, speed steps, the node's schema.

The keys and speed steps are teleop_twist_keyboard's, so that hands used to it drive the
same. Two 3x3 key grids give the direction of motion by where a key sits: the top row moves
forward, the bottom row back, the left column towards the left, the right column towards the
right. Lower case turns towards that side (``j``/``l`` turn on the spot), the shifted grid
strafes (holonomic robots). ``t``/``b`` move up and down. Any other key stops; Ctrl-C stops and
quits. A move key commands its direction times the current speeds: ``speed`` [m/s] on the
linear axes and ``turn`` [rad/s] on the angular one; ``q``/``z`` scale both by 1.1/0.9,
``w``/``x`` only ``speed``, ``e``/``c`` only ``turn``.
"""

from __future__ import annotations

import dataclasses

from .node_params import flag, text
from .params import param, ParamsBase

#: (x, y, z, yaw) direction of no motion.
STOP = (0, 0, 0, 0)
INTERRUPT = '\x03'  # Ctrl-C: raw mode delivers it as a key, not as SIGINT
STEP_UP, STEP_DOWN = 1.1, 0.9
#: Speed-step keys: (factor on speed, factor on turn).
SPEED_STEPS = {
    'q': (STEP_UP, STEP_UP), 'z': (STEP_DOWN, STEP_DOWN),
    'w': (STEP_UP, 1.0), 'x': (STEP_DOWN, 1.0),
    'e': (1.0, STEP_UP), 'c': (1.0, STEP_DOWN),
}
TURNING_GRID = ('uio', 'jkl', 'm,.')
STRAFING_GRID = ('UIO', 'JKL', 'M<>')
HELP_EVERY = 15  # the key help is shown again after this many speed changes


def _grid_moves() -> dict[str, tuple[int, int, int, int]]:
    """Directions of the two grids' keys; their centre keys are stop keys like any other."""
    moves = {}
    for row in range(3):
        for column in range(3):
            forward, side = 1 - row, 1 - column  # +1: forward / left, -1: back / right
            if (forward, side) == (0, 0):
                continue
            # Turning: the yaw rate takes the robot's path towards the key's side, backwards too.
            moves[TURNING_GRID[row][column]] = (forward, 0, 0, side * (forward or 1))
            moves[STRAFING_GRID[row][column]] = (forward, side, 0, 0)
    return moves


#: Move keys: (x, y, z, yaw) direction, each -1, 0 or +1.
MOVES = {**_grid_moves(), 't': (0, 0, 1, 0), 'b': (0, 0, -1, 0)}

HELP = """\
Keys (as teleop_twist_keyboard):
   u    i    o      forward, turning left / straight / right
   j    k    l      turn left on the spot / stop / turn right
   m    ,    .      back, towards the left / straight / towards the right

   U    I    O      holonomic robots: the same, strafing instead of turning
   J    K    L
   M    <    >

t / b : up / down (linear.z)          any other key : stop
q / z : all speeds x1.1 / x0.9
w / x : linear speed only x1.1 / x0.9
e / c : angular speed only x1.1 / x0.9
Ctrl-C : stop the robot and quit"""


@dataclasses.dataclass(frozen=True)
class TeleopParams(ParamsBase):
    """Parameters of the ``teleop`` node (teleop_twist_keyboard's, same defaults)."""

    SECTION = 'teleop'
    speed: float = param(0.5, 'm/s', 'initial linear speed: a move key commands its direction '
                         'times this (q/z, w/x change it)', gt=0.0)
    turn: float = param(1.0, 'rad/s', 'initial angular speed (q/z, e/c change it)', gt=0.0)
    repeat_rate: float = param(0.0, 'Hz', 'publish the current twist again this often (wall '
                               'time) between keys; 0: only when a key is pressed', ge=0.0,
                               le=1000.0)
    key_timeout: float = param(0.0, 's', 'stop when no key came for this long (set it above '
                               "the keyboard's auto-repeat delay, often 0.5 s); 0: never",
                               ge=0.0)
    stamped: bool = flag(False, 'publish geometry_msgs/TwistStamped instead of Twist')
    frame_id: str = text('', 'header.frame_id of the TwistStamped (needs stamped)')

    def check_frame_id(self) -> None:
        """
        Refuse a frame without a header to put it in, as teleop_twist_keyboard does.

        Not a :meth:`validate` rule: the nodes check each given parameter alone first.
        """
        if self.frame_id and not self.stamped:
            raise ValueError(f'{self.SECTION}.frame_id = {self.frame_id!r}: needs stamped = '
                             'true (a Twist has no header)')


@dataclasses.dataclass(frozen=True)
class Effect:
    """What a key (or the key timeout) asks of the node."""

    publish: bool             # publish the twist now in force
    lines: tuple[str, ...]    # to print
    exits: bool = False       # stop the robot and exit


class Keyboard:
    """The teleop's state: the direction the keys chose and the current speeds."""

    def __init__(self, speed: float, turn: float) -> None:
        """Start stopped, at ``speed`` [m/s] and ``turn`` [rad/s]."""
        self.speed, self.turn = speed, turn
        self.direction = STOP
        self._speed_changes = 0

    @property
    def moving(self) -> bool:
        """Whether the twist in force is not zero."""
        return self.direction != STOP

    def twist(self) -> tuple[float, float, float, float]:
        """(linear.x, linear.y, linear.z [m/s], angular.z [rad/s]) in force."""
        x, y, z, yaw = self.direction
        return x * self.speed, y * self.speed, z * self.speed, yaw * self.turn

    def speeds_line(self) -> str:
        """Describe the current speeds (printed at start and after each speed step)."""
        return f'currently:\tspeed {self.speed:g} m/s\tturn {self.turn:g} rad/s'

    def press(self, key: str) -> Effect:
        """Take one key: a move, a speed step, Ctrl-C (quit) or any other (stop)."""
        if key in MOVES:
            self.direction = MOVES[key]
            return Effect(publish=True, lines=())
        if key in SPEED_STEPS:
            linear, angular = SPEED_STEPS[key]
            self.speed, self.turn = self.speed * linear, self.turn * angular
            self._speed_changes += 1
            again = (HELP,) if self._speed_changes % HELP_EVERY == 0 else ()
            return Effect(publish=True, lines=(self.speeds_line(), *again))
        self.direction = STOP
        return Effect(publish=key != INTERRUPT, lines=(), exits=key == INTERRUPT)

    def time_out(self) -> Effect:
        """No key for ``key_timeout``: stop, publishing only if the robot was commanded to move."""
        was_moving = self.moving
        self.direction = STOP
        return Effect(publish=was_moving, lines=())
