# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The teleop's keys and speed steps are teleop_twist_keyboard's; its parameters are checked."""

from __future__ import annotations

import math

import pytest

from mr_dynamics.teleop import HELP, INTERRUPT, Keyboard, MOVES, SPEED_STEPS, STOP, TeleopParams

#: teleop_twist_keyboard's move keys (its README and source): (x, y, z, yaw) directions.
UPSTREAM_MOVES = {
    'u': (1, 0, 0, 1), 'i': (1, 0, 0, 0), 'o': (1, 0, 0, -1),
    'j': (0, 0, 0, 1), 'l': (0, 0, 0, -1),
    'm': (-1, 0, 0, -1), ',': (-1, 0, 0, 0), '.': (-1, 0, 0, 1),
    'U': (1, 1, 0, 0), 'I': (1, 0, 0, 0), 'O': (1, -1, 0, 0),
    'J': (0, 1, 0, 0), 'L': (0, -1, 0, 0),
    'M': (-1, 1, 0, 0), '<': (-1, 0, 0, 0), '>': (-1, -1, 0, 0),
    't': (0, 0, 1, 0), 'b': (0, 0, -1, 0),
}
#: Its speed keys: (factor on speed, factor on turn).
UPSTREAM_STEPS = {'q': (1.1, 1.1), 'z': (0.9, 0.9), 'w': (1.1, 1.0), 'x': (0.9, 1.0),
                  'e': (1.0, 1.1), 'c': (1.0, 0.9)}


def test_the_keys_are_teleop_twist_keyboards():
    assert MOVES == UPSTREAM_MOVES
    assert SPEED_STEPS == UPSTREAM_STEPS
    assert not set(MOVES) & set(SPEED_STEPS)
    for key in (*MOVES, *SPEED_STEPS):
        assert key in HELP, key


@pytest.mark.parametrize('key', sorted(UPSTREAM_MOVES))
def test_a_move_key_commands_its_direction_times_the_speeds(key):
    keyboard = Keyboard(speed=0.4, turn=1.5)
    effect = keyboard.press(key)
    x, y, z, yaw = UPSTREAM_MOVES[key]
    assert effect.publish and not effect.exits and not effect.lines
    assert keyboard.twist() == (0.4 * x, 0.4 * y, 0.4 * z, 1.5 * yaw)
    assert keyboard.moving


@pytest.mark.parametrize('key', sorted(UPSTREAM_STEPS))
def test_a_speed_key_scales_the_speeds_and_keeps_the_direction(key):
    keyboard = Keyboard(speed=0.5, turn=1.0)
    keyboard.press('u')
    effect = keyboard.press(key)
    linear, angular = UPSTREAM_STEPS[key]
    assert (keyboard.speed, keyboard.turn) == pytest.approx((0.5 * linear, 1.0 * angular))
    assert effect.publish  # the same direction at the new speeds
    assert keyboard.twist() == pytest.approx((0.5 * linear, 0.0, 0.0, angular))
    assert effect.lines == (f'currently:\tspeed {keyboard.speed:g} m/s\tturn '
                            f'{keyboard.turn:g} rad/s',)


def test_speed_steps_compound_and_the_help_returns_every_fifteenth():
    keyboard = Keyboard(speed=0.5, turn=1.0)
    shown = [HELP in keyboard.press('q').lines for _ in range(30)]
    assert shown == [(n + 1) % 15 == 0 for n in range(30)]
    assert keyboard.speed == pytest.approx(0.5 * 1.1 ** 30)
    assert keyboard.turn == pytest.approx(1.1 ** 30)
    for _ in range(30):
        keyboard.press('z')
    assert keyboard.speed == pytest.approx(0.5 * 0.99 ** 30)


@pytest.mark.parametrize('key', ['k', 'K', ' ', 'a', '\x1b', '\x04', '\r'])
def test_any_other_key_stops_and_publishes(key):
    keyboard = Keyboard(speed=0.5, turn=1.0)
    keyboard.press('i')
    effect = keyboard.press(key)
    assert effect.publish and not effect.exits
    assert keyboard.direction == STOP and keyboard.twist() == (0.0, 0.0, 0.0, 0.0)


def test_ctrl_c_stops_and_quits_leaving_the_zero_twist_to_the_exit():
    keyboard = Keyboard(speed=0.5, turn=1.0)
    keyboard.press('o')
    effect = keyboard.press(INTERRUPT)
    assert effect.exits and not effect.publish
    assert not keyboard.moving


def test_the_key_timeout_stops_a_moving_robot_once():
    keyboard = Keyboard(speed=0.5, turn=1.0)
    assert not keyboard.time_out().publish  # already stopped: nothing to say
    keyboard.press('J')
    assert keyboard.time_out().publish
    assert keyboard.twist() == (0.0, 0.0, 0.0, 0.0)
    assert not keyboard.time_out().publish


def test_the_defaults_are_teleop_twist_keyboards():
    p = TeleopParams()
    assert (p.speed, p.turn, p.stamped, p.frame_id) == (0.5, 1.0, False, '')
    assert (p.repeat_rate, p.key_timeout) == (0.0, 0.0)  # on keys only, never timing out


@pytest.mark.parametrize('name, value', [
    ('speed', 0.0), ('speed', -0.5), ('speed', 'fast'), ('turn', math.nan), ('turn', math.inf),
    ('repeat_rate', -1.0), ('repeat_rate', 5000.0), ('key_timeout', -0.1), ('stamped', 'yes'),
    ('stamped', 1), ('frame_id', 3),
])
def test_a_bad_parameter_is_refused_naming_it_and_its_value(name, value):
    with pytest.raises(ValueError) as err:
        TeleopParams.from_dict({name: value, **({'stamped': True} if name == 'frame_id' else {})})
    assert f'teleop.{name} = {value!r}' in str(err.value)
    assert 'must' in str(err.value)


def test_a_frame_without_stamped_is_refused():
    TeleopParams(stamped=True, frame_id='base_link').check_frame_id()
    TeleopParams(stamped=False).check_frame_id()
    with pytest.raises(ValueError, match="teleop.frame_id = 'base_link': needs stamped = true"):
        TeleopParams(frame_id='base_link').check_frame_id()
