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

    scripts/bench.sh benchmarks/bench_cmd_vel_bridge.py --duration 20 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import time

from ament_index_python.packages import get_package_prefix
from geometry_msgs.msg import Twist
from mr_dynamics_msgs.msg import WheelCommand
import numpy as np
import rclpy

from bench_simulator import proc_usage, ROBOT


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='measured window [s]')
    parser.add_argument('--warmup', type=float, default=3.0, help='ignored start-up [s]')
    parser.add_argument('--repeats', type=int, default=3, help='runs (medians reported)')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_cmd_vel_bridge')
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
