# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The cmd_vel bridge hosted in the simulator's process (``-p cmd_vel_bridge:=true``).

Ticked before each step with the exact state, its commands act at the same sim times in every
mode: given the same cmd_vel at the same sim time, a realtime, a fast and a lockstep run give
the same doubles. Real processes over DDS.
"""

from __future__ import annotations

import os
from typing import Any

from geometry_msgs.msg import Twist
from harness import call, Latest, ROBOTS, spin_for, spin_until
from mr_dynamics_msgs.msg import WheelCommand
from mr_dynamics_msgs.srv import Step
from nav_msgs.msg import Odometry

DIFF_DRIVE = os.path.join(ROBOTS, 'diff_drive.yaml')
MS = 1_000_000
COMMAND = (0.4, 0.3)   # cmd_vel [m/s, rad/s]
COMPARED_MS = 1500     # of sim time after the first command


def ns_of(stamp: Any) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def values(msg: Odometry) -> tuple[float, ...]:
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.angular.z)


class Run:
    """One hosted simulator in namespace ``ns``: cmd_vel out, ground truth and inputs in."""

    def __init__(self, node: Any, launch: Any, ns: str, mode: str) -> None:
        self.node = node
        self.proc = launch('simulator', '-r', f'__ns:=/{ns}', '--params-file', DIFF_DRIVE,
                           '-p', 'cmd_vel_bridge:=true', '-p', f'mode:={mode}',
                           '-p', 'publish_rate:=1000.0', '-p', 'cmd_vel_timeout:=1000.0')
        self.truth, self.applied = Latest(), Latest()
        node.create_subscription(Odometry, f'/{ns}/ground_truth', self.truth, 5000)
        node.create_subscription(WheelCommand, f'/{ns}/applied_commands', self.applied, 5000)
        self.cmd = node.create_publisher(Twist, f'/{ns}/cmd_vel', 10)
        self.step = node.create_client(Step, f'/{ns}/step')

    def publish_command(self) -> None:
        twist = Twist()
        twist.linear.x, twist.angular.z = COMMAND
        self.cmd.publish(twist)

    def first_command_ns(self) -> int | None:
        """Sim time of the first non-zero input the bridge applied."""
        return next((ns_of(m.header.stamp) for m in self.applied.messages if any(m.values)),
                    None)

    def drive_freely(self) -> int:
        """Realtime/fast: command once the bridge listens; the first command's sim time."""
        spin_until(self.node, lambda: self.cmd.get_subscription_count() and
                   self.truth.messages, timeout=20.0)

        def commanded() -> int | None:
            self.publish_command()
            return self.first_command_ns()
        first = spin_until(self.node, commanded, timeout=20.0)
        spin_until(self.node, lambda: ns_of(self.truth.last.header.stamp) >=
                   first + (COMPARED_MS + 10) * MS, timeout=30.0)
        # A fast run's messages can overtake a lost one's reliable repair: wait for the end
        # of the compared window itself.
        seen = [0]  # messages looked at so far

        def window_end_arrived() -> bool:
            messages, low = self.truth.messages, first + (COMPARED_MS - 50) * MS
            found = any(low <= ns_of(m.header.stamp) <= first + COMPARED_MS * MS
                        for m in messages[seen[0]:])
            seen[0] = len(messages)
            return found
        spin_until(self.node, window_end_arrived, timeout=30.0)
        return first

    def trajectory(self, first_ns: int) -> dict[int, tuple[float, ...]]:
        """Ground truth by whole ms after the first command."""
        return {(ns_of(m.header.stamp) - first_ns) // MS: values(m) for m in self.truth.messages
                if 0 <= ns_of(m.header.stamp) - first_ns <= COMPARED_MS * MS}


def test_realtime_fast_and_lockstep_runs_give_the_same_doubles(test_node, launch):
    realtime = Run(test_node, launch, 'hb_rt', 'realtime')
    first_rt = realtime.drive_freely()
    realtime.proc.interrupt()
    fast = Run(test_node, launch, 'hb_fast', 'fast')
    first_fast = fast.drive_freely()
    fast.proc.interrupt()

    # Lockstep: step to the tick of the realtime run's first command, send cmd_vel, step on.
    lockstep = Run(test_node, launch, 'hb_lock', 'lockstep')
    before = first_rt // MS
    assert call(test_node, lockstep.step, Step.Request(steps=before)).success
    spin_until(test_node, lambda: lockstep.cmd.get_subscription_count(), timeout=10.0)
    lockstep.publish_command()
    spin_for(test_node, 0.5)  # delivered (reliable, matched)
    assert call(test_node, lockstep.step, Step.Request(steps=COMPARED_MS + 20)).success
    spin_until(test_node, lambda: lockstep.truth.messages and
               ns_of(lockstep.truth.last.header.stamp) >= (before + COMPARED_MS + 20) * MS)
    first_lock = lockstep.first_command_ns()
    assert first_lock == first_rt, 'the lockstep run commands at the tick the realtime one did'

    runs = {name: run.trajectory(first) for name, run, first in (
        ('realtime', realtime, first_rt), ('fast', fast, first_fast),
        ('lockstep', lockstep, first_lock))}
    common = sorted(set.intersection(*(set(t) for t in runs.values())))
    assert len(common) > COMPARED_MS // 3 and common[-1] >= COMPARED_MS - 50, common[-5:]
    for offset in common:
        assert runs['fast'][offset] == runs['realtime'][offset], offset
        assert runs['lockstep'][offset] == runs['realtime'][offset], offset
    v, w = runs['fast'][common[-1]][7], runs['fast'][common[-1]][9]
    assert abs(v - COMMAND[0]) < 0.01 * COMMAND[0] and abs(w - COMMAND[1]) < 0.01 * COMMAND[1]

    # One input per control tick (1 kHz of sim time), counted in the realtime run (at ~40x a
    # subscriber here cannot take the fast run's 40 000 a second): the fast run's doubles,
    # equal to the realtime run's over COMPARED_MS, mean it applied the same inputs.
    stamps = [ns_of(m.header.stamp) for m in realtime.applied.messages]
    window = [s for s in stamps if first_rt <= s < first_rt + 1000 * MS]
    assert len(window) == 1000 and len(set(window)) == 1000
    assert fast.applied.messages and all(ns_of(m.header.stamp) % MS == 0
                                         for m in fast.applied.messages)


def test_hosted_bridge_refuses_what_it_cannot_do(launch):
    unknown = launch('simulator', '--params-file', DIFF_DRIVE, '-p', 'cmd_vel_bridge:=true',
                     '-p', 'no_such_parameter:=1.0')
    assert unknown.proc.wait(20) == 2
    assert 'no_such_parameter' in unknown.output()
    velocity = launch('simulator', '--params-file', DIFF_DRIVE, '-p', 'cmd_vel_bridge:=true',
                      '-p', 'command_interface:=velocity', '-p', 'velocity_commands:=false')
    assert velocity.proc.wait(20) == 2
    assert 'velocity_commands is false' in velocity.output()
    renamed = launch('simulator', '--params-file', DIFF_DRIVE, '-p', 'cmd_vel_bridge:=true',
                     '-r', '__node:=sim2')
    assert renamed.proc.wait(20) == 2
    assert 'simulator:__node:=sim2' in renamed.output()
    # Without a hosted bridge, a bridge parameter is not the simulator's.
    alone = launch('simulator', '--params-file', DIFF_DRIVE, '-p', 'cmd_vel_timeout:=1.0')
    assert alone.proc.wait(20) == 2
    assert 'cmd_vel_timeout' in alone.output()
