#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""cmd_vel bridge benchmark: prints its figures, asserts nothing about speed.

Starts the simulator (real time) and the bridge as real processes, then publishes cmd_vel
switching between +v and -v every 200 ms. Latency is the wall time from publishing a switch to
receiving the first wheel command whose drive torque has the new sign (both DDS hops plus the
wait for the bridge's next 1 kHz tick). CPU is the bridge process's, from /proc.

    scripts/bench.sh benchmarks/bench_cmd_vel_bridge.py --duration 60 --repeats 3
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


def run_once(node, duration: float, warmup: float) -> dict[str, float]:
    exe = os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics')
    procs = [subprocess.Popen([os.path.join(exe, name), '--ros-args', '-r', '__ns:=/bb',
                               '--params-file', ROBOT], stdout=subprocess.DEVNULL,
                              stderr=subprocess.STDOUT) for name in ('simulator',
                                                                     'cmd_vel_bridge')]
    received: list[tuple[float, float]] = []  # (wall time, total drive torque)
    sub = node.create_subscription(
        WheelCommand, '/bb/wheel_commands',
        lambda m: received.append((time.monotonic(), sum(m.values))), 1000)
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
        cpu0, wall0 = proc_usage(procs[1].pid)[0], time.monotonic()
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
        cpu1, wall1 = proc_usage(procs[1].pid)[0], time.monotonic()
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)
        for proc in procs:
            proc.send_signal(2)
            proc.wait(10)
    ms = np.array(latencies) * 1e3
    return {'p50': float(np.percentile(ms, 50)), 'p99': float(np.percentile(ms, 99)),
            'max': float(ms.max()), 'n': float(len(ms)),
            'cpu_pct': 100.0 * (cpu1 - cpu0) / (wall1 - wall0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='measured window [s]')
    parser.add_argument('--warmup', type=float, default=3.0, help='ignored start-up [s]')
    parser.add_argument('--repeats', type=int, default=3, help='runs (medians reported)')
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_cmd_vel_bridge')
    runs = [run_once(node, args.duration, args.warmup) for _ in range(args.repeats)]
    node.destroy_node()
    rclpy.shutdown()
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f'cmd_vel bridge benchmark: diff_drive, bridge at 1 kHz of sim time, simulator in real '
          f'time; {args.duration:g} s windows, median of {args.repeats} runs; '
          f'{os.cpu_count()} cores')
    print('| cmd_vel -> wheel command latency p50 | p99 | max | switches | bridge CPU (% of one '
          'core) |')
    print('|---|---|---|---|---|')
    print(f'| {med["p50"]:.2f} ms | {med["p99"]:.2f} ms | {med["max"]:.2f} ms | '
          f'{med["n"]:.0f} | {med["cpu_pct"]:.1f} % |')


if __name__ == '__main__':
    main()
