#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Recorder benchmark: prints its figures, asserts nothing about speed.

Runs the simulator (default robot, realtime, 1 kHz) and the recorder on every topic with
``--use-sim-time`` as real processes, and measures over --duration seconds after a warm-up: the
recorder's CPU (share of one core, from /proc), messages and bytes written per second (from the
bag it closed), and the simulator's real-time factor (its diagnostics, 1 s windows). Each figure
is the median over --repeats runs.

    scripts/bench.sh benchmarks/bench_recorder.py --duration 20 --repeats 3
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import tempfile
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
import rclpy
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROBOT = os.path.join(ROOT, 'config', 'robots', 'diff_drive.yaml')
TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process."""
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def executable(name: str) -> str:
    return os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', name)


def one_run(node, duration: float, warmup: float, workdir: str, k: int) -> dict[str, float]:
    factors: list[float] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            for kv in status.values:
                if kv.key == 'real_time_factor':
                    factors.append(float(kv.value))

    sub = node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    sim = subprocess.Popen([executable('simulator'), '--ros-args', '--params-file', ROBOT],
                           stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    bag = os.path.join(workdir, f'bag_{k}')
    recorder = subprocess.Popen([executable('recorder'), '-o', bag, '-a', '--use-sim-time'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        end = time.monotonic() + warmup
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        factors.clear()
        cpu0, wall0 = cpu_seconds(recorder.pid), time.monotonic()
        while time.monotonic() - wall0 < duration:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu = (cpu_seconds(recorder.pid) - cpu0) / (time.monotonic() - wall0)
        recorder.send_signal(signal.SIGINT)
        recorder.wait(30)
    finally:
        for proc in (recorder, sim):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                proc.wait(30)
        node.destroy_subscription(sub)
    with open(os.path.join(bag, 'metadata.yaml')) as stream:
        info = yaml.safe_load(stream)['rosbag2_bagfile_information']
    span = info['duration']['nanoseconds'] * 1e-9
    size = sum(os.path.getsize(os.path.join(bag, f)) for f in info['relative_file_paths'])
    return {'recorder CPU [% of a core]': 100 * cpu,
            'messages written per second of sim time': info['message_count'] / span,
            'bytes written per second of sim time [kB/s]': size / span / 1e3,
            'simulator real-time factor (median of 1 s windows)': statistics.median(factors),
            'simulator real-time factor (lowest 1 s window)': min(factors)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=20.0)
    parser.add_argument('--warmup', type=float, default=3.0)
    parser.add_argument('--repeats', type=int, default=3)
    options = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_recorder')
    runs = []
    with tempfile.TemporaryDirectory() as workdir:
        for k in range(options.repeats):
            runs.append(one_run(node, options.duration, options.warmup, workdir, k))
    print(f'recorder -a --use-sim-time beside the simulator (diff_drive, 1 kHz, realtime), '
          f'{options.duration:g} s x {options.repeats}, medians:')
    for key in runs[0]:
        print(f'  {key}: {statistics.median(r[key] for r in runs):.4g}')
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
