#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""cmd_vel bridge benchmark: prints its figures, asserts nothing about speed.

Two ways to run the bridge, each against the simulator in real time, with cmd_vel switching
between +v and -v every 200 ms (and re-sent at 20 Hz, as Nav2 does):

- ``process``: the bridge as its own process. Latency is the wall time from publishing a
  switch to receiving the first wheel command whose drive torque has the new sign (both DDS
  hops plus the wait for the bridge's next 1 kHz tick); CPU is the bridge process's.
- ``hosted``: the bridge in the simulator's process (``-p cmd_vel_bridge:=true``), ticked before
  each step. Latency is to the first ``applied_commands`` message (the input a step applied)
  with the new sign; CPU is the simulator process's minus that of the same simulator with no
  bridge and no commands, measured in the same run (the bridge's own cost, plus publishing
  ``applied_commands``, which the measurement needs). ``hosted, unobserved`` is the same run
  with nobody on ``applied_commands``: the bridge's own cost, without a latency.

First, in this process: the hosted bridge's ``tick`` alone (what the simulator calls before each
step; a stub host takes the inputs), driving the diff drive at cmd_vel 0.4 m/s, 0.3 rad/s with a
relinearisation every 10 ticks, beside the model's own RK4 step measured in the same run: ``hot``
is the least mean of interleaved blocks of back-to-back ticks, ``paced`` the median of single
ticks 1 ms apart (as the realtime loop calls them, caches cold). ``--tick-only`` stops there.

    scripts/bench.sh benchmarks/bench_cmd_vel_bridge.py --duration 20 --repeats 3
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import time
from typing import Any

from ament_index_python.packages import get_package_prefix
from geometry_msgs.msg import Twist
from mr_dynamics_msgs.msg import WheelCommand
import numpy as np
import rclpy
from rclpy.parameter import Parameter

from bench_simulator import proc_usage, ROBOT
from mr_dynamics import integrators
from mr_dynamics.nodes.cmd_vel_bridge_node import CmdVelBridge

TICK_COMMAND = (0.4, 0.3)  # cmd_vel of the in-process tick measurement [m/s, rad/s]
RELINEARISE_EVERY = 10     # ticks per relinearisation: the simulator's robot_state rate


CONFIGURATIONS = {  # name: (extra simulator parameters, bridge process?, command topic)
    'process': ([], True, '/bb/wheel_commands'),
    'hosted': (['-p', 'cmd_vel_bridge:=true'], False, '/bb/applied_commands'),
    'hosted, unobserved': (['-p', 'cmd_vel_bridge:=true'], False, ''),
    'simulator alone': ([], False, None),
}


def start(name: str, extra: list[str]) -> subprocess.Popen:
    exe = os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', name)
    return subprocess.Popen([exe, '--ros-args', '-r', '__ns:=/bb', '--params-file', ROBOT,
                             *extra], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)


def run_once(node, configuration: str, duration: float, warmup: float) -> dict[str, float]:
    extra, bridge_process, topic = CONFIGURATIONS[configuration]
    procs = [start('simulator', extra)] + ([start('cmd_vel_bridge', [])] if bridge_process
                                           else [])
    if topic is None:  # the baseline: CPU only, no cmd_vel
        time.sleep(warmup)
        cpu0, wall0 = proc_usage(procs[0].pid)[0], time.monotonic()
        time.sleep(duration)
        cpu = 100.0 * (proc_usage(procs[0].pid)[0] - cpu0) / (time.monotonic() - wall0)
        for proc in procs:
            proc.send_signal(2)
            proc.wait(10)
        return {'cpu_pct': cpu}
    received: list[tuple[float, float]] = []  # (wall time, total drive torque)
    sub = node.create_subscription(  # topic '': CPU only, driven but with nobody listening
        WheelCommand, topic or '/bb/nobody', lambda m: received.append(
            (time.monotonic(), sum(m.values))), 1000)
    pub = node.create_publisher(Twist, '/bb/cmd_vel', 10)
    latencies, sign, switch_at = [], 1.0, None
    try:
        def publish(value: float) -> float:
            msg = Twist()
            msg.linear.x = value
            pub.publish(msg)
            return time.monotonic()

        end = time.monotonic() + warmup
        while time.monotonic() < end:
            publish(0.3)
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu0, wall0 = proc_usage(procs[-1].pid)[0], time.monotonic()
        next_switch, last_pub = wall0, 0.0
        while time.monotonic() < wall0 + duration:
            now = time.monotonic()
            if now >= next_switch:
                sign, received[:] = -sign, []
                switch_at = last_pub = publish(0.3 * sign)
                next_switch = now + 0.2
            elif now - last_pub >= 0.05:  # keep the 20 Hz stream going, as Nav2 does
                last_pub = publish(0.3 * sign)
            rclpy.spin_once(node, timeout_sec=0.0002)
            if switch_at is not None:
                hit = next((t for t, torque in received if t >= switch_at and
                            torque * sign > 0), None)
                if hit is not None:
                    latencies.append(hit - switch_at)
                    switch_at = None
        cpu1, wall1 = proc_usage(procs[-1].pid)[0], time.monotonic()
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
        for proc in procs:
            proc.send_signal(2)
            proc.wait(10)
    ms = np.array(latencies) * 1e3 if latencies else np.array([np.nan])
    return {'p50': float(np.percentile(ms, 50)), 'p99': float(np.percentile(ms, 99)),
            'max': float(ms.max()), 'n': float(len(latencies)),
            'cpu_pct': 100.0 * (cpu1 - cpu0) / (wall1 - wall0)}


class StubHost:
    """The simulator's side of a hosted bridge: it keeps the last input."""

    def __init__(self, inputs: int) -> None:
        self.lock = contextlib.nullcontext()
        self.u: Any = [0.0] * inputs

    def apply_input(self, u: Any) -> None:
        self.u = u

    def apply_wheel_speeds(self, speeds: Any) -> None:
        raise AssertionError('the measured bridge commands efforts')


def hosted_bridge(node) -> tuple[CmdVelBridge, StubHost]:
    """Return a hosted bridge in this process, commanded over its own cmd_vel, ticking."""
    host = StubHost(2)
    bridge = CmdVelBridge(host=host, namespace='/bb_tick', parameter_overrides=[
        Parameter('robot_file', value=ROBOT), Parameter('cmd_vel_timeout', value=1e6)])
    pub = node.create_publisher(Twist, '/bb_tick/cmd_vel', 10)
    msg = Twist()
    msg.linear.x, msg.angular.z = TICK_COMMAND
    x, now = bridge.model.default_state(), 0
    deadline = time.monotonic() + 10.0
    while not any(host.u) and time.monotonic() < deadline:
        pub.publish(msg)
        rclpy.spin_once(bridge, timeout_sec=0.01)
        bridge.tick(now, x, True)
        now += 1_000_000
    node.destroy_publisher(pub)
    if not any(host.u):
        raise RuntimeError('the in-process bridge received no cmd_vel in 10 s')
    return bridge, host


def tick_cost(node, ticks: int = 4000, blocks: int = 6) -> dict[str, float]:
    """Time the hosted tick and the model step [µs]: hot (least block mean), paced (median)."""
    bridge, host = hosted_bridge(node)
    advance = integrators.list_stepper(bridge.model, 'rk4', wrap=True)
    state, now = bridge.model.default_state().tolist(), 0

    def inputs() -> list[float]:
        """Return the input held, as floats (as the simulator keeps it)."""
        return np.asarray(host.u, dtype=float).tolist()

    def drive(n: int, pause: float = 0.0) -> list[float]:
        """Run ``n`` ticks, each followed by the model's step; return the tick times [s]."""
        nonlocal state, now
        times = []
        for k in range(n):
            x = np.array(state)  # as the simulator hands it over
            start = time.perf_counter()
            bridge.tick(now, x, k % RELINEARISE_EVERY == 0)
            times.append(time.perf_counter() - start)
            state = advance(state, inputs(), 1e-3)
            now += 1_000_000
            if pause:
                time.sleep(pause)
        return times

    drive(ticks)  # warm up
    tick_means, step_means = [], []
    for _ in range(blocks):
        tick_means.append(statistics.fmean(drive(ticks)))
        u, start = inputs(), time.perf_counter()
        for _ in range(ticks):
            advance(state, u, 1e-3)
        step_means.append((time.perf_counter() - start) / ticks)
    paced = statistics.median(drive(ticks // 2, pause=0.0009))
    bridge.destroy_node()
    return {'tick_us': 1e6 * min(tick_means), 'step_us': 1e6 * min(step_means),
            'paced_us': 1e6 * paced}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='measured window [s]')
    parser.add_argument('--warmup', type=float, default=3.0, help='ignored start-up [s]')
    parser.add_argument('--repeats', type=int, default=3, help='runs (medians reported)')
    parser.add_argument('--tick-only', action='store_true',
                        help='only the in-process tick measurement')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_cmd_vel_bridge')
    tick = tick_cost(node)
    print(f'hosted bridge tick in-process (diff_drive, {os.cpu_count()} cores): hot '
          f'{tick["tick_us"]:.1f} µs = {tick["tick_us"] / tick["step_us"]:.1f} model steps '
          f'(RK4 step {tick["step_us"]:.2f} µs in the same run); paced 1 ms apart: median '
          f'{tick["paced_us"]:.1f} µs')
    if args.tick_only:
        node.destroy_node()
        rclpy.shutdown()
        return
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in CONFIGURATIONS}
    for _ in range(args.repeats):  # interleaved, so that a noisy minute hits every one
        for name in CONFIGURATIONS:
            runs[name].append(run_once(node, name, args.duration, args.warmup))
    node.destroy_node()
    rclpy.shutdown()
    med = {name: {k: statistics.median(r[k] for r in rs) for k in rs[0]}
           for name, rs in runs.items()}
    alone = med.pop('simulator alone')['cpu_pct']
    for name in ('hosted', 'hosted, unobserved'):
        med[name]['cpu_pct'] -= alone
    print(f'cmd_vel bridge benchmark: diff_drive, bridge at 1 kHz of sim time, simulator in real '
          f'time; {args.duration:g} s windows, median of {args.repeats} runs; '
          f'{os.cpu_count()} cores; simulator alone {alone:.1f} % of a core')
    print('| bridge | cmd_vel -> wheel command latency p50 | p99 | max | switches | bridge CPU '
          '(% of one core) |')
    print('|---|---|---|---|---|---|')
    for name, m in med.items():
        times = [f'{m[k]:.2f} ms' if m['n'] else '-' for k in ('p50', 'p99', 'max')]
        print(f'| {name} | {" | ".join(times)} | {m["n"]:.0f} | {m["cpu_pct"]:.1f} % |')


if __name__ == '__main__':
    main()
