#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Simulator benchmark: prints its figures, asserts nothing about speed.

Runs the simulator as a real process (default robot, default publishing; a listener process
subscribes to /clock, odom, /tf, joint_states and robot_state, taking the bytes) and measures,
from the simulator's diagnostics after a warm-up: achieved real-time factor (sim time advanced /
wall time), step overruns, CPU use of the process (share of one core, from /proc),
resident-memory growth and the share of the outputs that reached the listener (from its
counts and stamps); then the same in 'fast' mode (as fast as possible); then the model step
alone in-process. Case ``realtime_foxglove``: the realtime run with two Foxglove WebSocket
clients (test/foxglove_client.py, threads of this process) subscribed to every channel of the
view (their message rate is printed). Each figure is the median over --repeats runs (each
run's real-time factor is printed too: on a shared machine they spread).

    scripts/bench.sh benchmarks/bench_simulator.py --duration 60 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy

from mr_dynamics import config, integrators

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROBOT = os.path.join(ROOT, 'config', 'robots', 'diff_drive.yaml')
TICKS = os.sysconf('SC_CLK_TCK')
PAGE = os.sysconf('SC_PAGE_SIZE')
VIEW_START_TIMEOUT = 30.0  # [s] for the simulator to serve its Foxglove view


def proc_usage(pid: int) -> tuple[float, int]:
    """(CPU seconds user+system, resident bytes) of a process."""
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    with open(f'/proc/{pid}/statm') as stream:
        resident = int(stream.read().split()[1]) * PAGE
    return (int(fields[11]) + int(fields[12])) / TICKS, resident


# Each subscription counts its messages and keeps the first and last stamp (the header stamp's
# offset in the CDR bytes: after the encapsulation, and after the transform count for /tf).
LISTENER = """
import json, struct
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile
from mr_dynamics_msgs.msg import RobotState
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
rclpy.init()
node = rclpy.create_node('bench_listener')
seen = {}
def counter(topic, offset):
    seen[topic] = [0, None, None]
    def take(data):
        record = seen[topic]
        sec, nanosec = struct.unpack_from('<iI', data, offset)
        record[0] += 1
        record[1] = sec * 10 ** 9 + nanosec if record[1] is None else record[1]
        record[2] = sec * 10 ** 9 + nanosec
    return take
for kind, topic, depth, offset in ((Clock, '/clock', 10, 4), (Odometry, '/bench/odom', 10, 4),
                                   (TFMessage, '/tf', 100, 8),
                                   (JointState, '/bench/joint_states', 10, 4),
                                   (RobotState, '/bench/robot_state', 10, 4)):
    node.create_subscription(kind, topic, counter(topic, offset), QoSProfile(depth=depth),
                             raw=True)
print('ready', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(json.dumps(seen), flush=True)
"""
OUTPUT_PERIOD_NS = 10_000_000  # odom, TF, joints and robot_state at the default 100 Hz


def delivered(seen: dict[str, list]) -> float:
    """
    Share of the outputs published between a topic's first and last message that arrived.

    The lowest over odom, /tf, joint_states and robot_state (the /clock is capped by wall
    time, so it has no expected count).
    """
    shares = []
    for topic, (count, first, last) in seen.items():
        if topic != '/clock':
            shares.append(count / ((last - first) // OUTPUT_PERIOD_NS + 1) if count else 0.0)
    return min(shares)


class Viewer(threading.Thread):
    """A Foxglove client subscribed to every channel, counting what it receives."""

    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.done = threading.Event()
        self.ready = threading.Event()
        self.received = 0  # messages so far, every subscription

    def run(self) -> None:
        sys.path.insert(0, os.path.join(ROOT, 'test'))
        from foxglove_client import Client
        deadline = time.monotonic() + VIEW_START_TIMEOUT
        while True:
            try:
                client = Client(self.port)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        try:
            client.pump_for(1.0)  # the advertisements
            for topic in client.channels:
                client.subscribe(topic)
            self.ready.set()
            while not self.done.is_set():
                client.pump_for(0.2)
                self.received = sum(len(m) for m in client.messages.values())
        finally:
            client.close()


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def run_simulator(mode: str, extra: list[str], duration: float, warmup: float,
                  node, viewers: int = 0) -> dict[str, float]:
    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', 'simulator')
    # What a navigation stack (or a recorder) listens to, so that these messages are really
    # sent: a listener of its own, taking the bytes (a recorder's cost, no deserialisation).
    listener = subprocess.Popen([sys.executable, '-c', LISTENER], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    assert listener.stdout is not None and listener.stdout.readline().strip() == 'ready'
    port = free_port()
    proc = subprocess.Popen([exe, '--ros-args', '-r', '__ns:=/bench', '--params-file', ROBOT,
                             '-p', f'mode:={mode}', '-p', f'foxglove_port:={port}', *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    clients = [Viewer(port) for _ in range(viewers)]
    for client in clients:
        client.start()
    for client in clients:
        assert client.ready.wait(VIEW_START_TIMEOUT), 'a Foxglove client did not subscribe'
    counters: dict[str, str] = {}
    stamp = [0.0, 0.0]  # (wall time of receipt, sim time) of the latest diagnostics

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('/bench/simulator'):
                counters.clear()
                counters.update({kv.key: kv.value for kv in status.values})
                stamp[:] = time.monotonic(), float(counters['sim_time'])

    sub = node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end or not counters:
            rclpy.spin_once(node, timeout_sec=0.01)

    def snapshot() -> tuple[float, float, int, int]:
        marker = counters.get('sim_time')
        while counters.get('sim_time') == marker:  # wait for a fresh diagnostics message
            rclpy.spin_once(node, timeout_sec=0.01)
        return (*stamp, int(counters['step_overruns']), int(counters['steps']))

    try:
        spin_for(warmup)
        wall0, sim0, over0, steps0 = snapshot()
        cpu0, rss0 = proc_usage(proc.pid)
        listener0, _ = proc_usage(listener.pid)
        viewed0 = [client.received for client in clients]
        spin_for(duration)
        wall1, sim1, over1, steps1 = snapshot()
        cpu1, rss1 = proc_usage(proc.pid)
        listener1, _ = proc_usage(listener.pid)
        viewed = [client.received - before for client, before in zip(clients, viewed0)]
    finally:
        node.destroy_subscription(sub)
        for client in clients:
            client.done.set()
            client.join(5)
        proc.send_signal(signal.SIGINT)
        proc.wait(10)
        listener.send_signal(signal.SIGINT)
        seen = json.loads(listener.communicate(timeout=10)[0].splitlines()[-1])
    return {'rtf': (sim1 - sim0) / (wall1 - wall0),
            'overrun_pct': 100.0 * (over1 - over0) / max(steps1 - steps0, 1),
            'cpu_pct': 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
            'listener_cpu_pct': 100.0 * (listener1 - listener0) / (wall1 - wall0),
            'rss_growth_mb': (rss1 - rss0) / 1e6,
            'delivered_pct': 100.0 * delivered(seen),
            'viewer_rate': min(viewed, default=0) / (wall1 - wall0)}


#: name: (mode, label, extra arguments, Foxglove clients subscribed to everything).
CASES = {'realtime': ('realtime', 'realtime, defaults (/clock 1 kHz)', [], 0),
         'realtime_fifo': ('realtime', 'realtime, loop_priority 10 (SCHED_FIFO)',
                           ['-p', 'loop_priority:=10'], 0),
         'realtime_foxglove': ('realtime', 'realtime, 2 Foxglove clients subscribed to all',
                               [], 2),
         'fast': ('fast', 'fast, defaults (/clock at most 1 kHz of wall time)', [], 0),
         'fast100': ('fast', 'fast, all publishing at 100 Hz',
                     ['-p', 'clock_publish_rate:=100.0'], 0)}


def model_step_us(repeats: int) -> float:
    model, _ = config.load_robot(ROBOT)
    x, u = model.default_state(), np.array([0.1, 0.12])
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(20000):
            x = integrators.step(model, x, u, 1e-3)
        runs.append((time.perf_counter() - start) / 20000 * 1e6)
    return statistics.median(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='measured window [s]')
    parser.add_argument('--warmup', type=float, default=3.0, help='ignored start-up [s]')
    parser.add_argument('--repeats', type=int, default=3, help='runs per figure (median)')
    parser.add_argument('--cases', default='realtime,realtime_fifo,fast,fast100',
                        help='comma-separated subset of ' + ', '.join(CASES))
    args = parser.parse_args()
    wanted = args.cases.split(',')
    rclpy.init()
    node = rclpy.create_node('bench_simulator')
    rows = []
    for mode, label, extra, viewers in (CASES[name] for name in wanted):
        runs = [run_simulator(mode, extra, args.duration, args.warmup, node, viewers)
                for _ in range(args.repeats)]
        rows.append((label, {k: statistics.median(r[k] for r in runs) for k in runs[0]}, runs))
    step = model_step_us(5)
    node.destroy_node()
    rclpy.shutdown()
    print(f'simulator benchmark: diff_drive, dt = 1 ms RK4, odom/TF/joints/state at 100 Hz of '
          f'sim time; {args.duration:g} s windows, median of {args.repeats}; '
          f'{os.cpu_count()} cores')
    print('| mode | real-time factor (runs) | step overruns | CPU (% of one core) | RSS growth '
          '| listener CPU | outputs delivered |')
    print('|---|---|---|---|---|---|---|')
    for mode, r, runs in rows:
        each = ', '.join(f'{run["rtf"]:.2f}' for run in runs)
        print(f'| {mode} | {r["rtf"]:.4f} ({each}) | {r["overrun_pct"]:.3f} % | '
              f'{r["cpu_pct"]:.1f} % | {r["rss_growth_mb"]:+.2f} MB | '
              f'{r["listener_cpu_pct"]:.1f} % | {r["delivered_pct"]:.1f} % |'
              + (f' Foxglove: {r["viewer_rate"]:.0f} messages/s per client' if
                 r['viewer_rate'] else ''))
    print(f'model step alone (RK4, in-process): {step:.1f} µs median of 5 x 20000 steps')
    sys.stdout.flush()


if __name__ == '__main__':
    main()
