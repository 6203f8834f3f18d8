#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fleet benchmark: N diff-drive robots in one simulator process; prints, asserts nothing.

For each N: a grid fleet (``tools.fleet_grid``) runs with the cmd_vel bridge for every robot
(``-p cmd_vel_bridge:=true``) and odometry, TF and joint states at 50 Hz per robot. A listener
process subscribes (raw bytes, no decoding, best effort: a reader that falls behind must not
hold the simulator's reliable writers back) to every robot's odom and joint_states, so they
are really sent; this process drives every robot by cmd_vel (0.3 m/s, 0.2 rad/s, re-sent each
second; cmd_vel_timeout 2 s) and reads the simulator's diagnostics. Figures: in real time, the
real-time factor reached, step overruns, the steps whose outputs the off-loop publisher dropped
(``loop_priority`` > 0: a step's messages wait at most a second of steps) and the simulator
process's CPU (% of one core); in
fast mode, the speed (sim seconds per wall second). Each N runs twice: with the listener, and
without it (TF only). The simulator is pinned to one core and the listener and this driver
to the others (``os.sched_setaffinity``), so that "within one core" is what is measured: the
simulator process, every thread of it, on one core, its consumers elsewhere. The
listener spins rclpy's SingleThreadedExecutor: with the EventsExecutor the simulator's
publishing measured several times slower here (both processes then waited on each other at
about 40 % of a core each). Medians over --repeats runs; each row gives the machine's load
(1-minute load average) at its end, since other work on the machine moves every figure.

    scripts/bench.sh benchmarks/bench_fleet.py --sizes 1,10,100,300,1000 --duration 10
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Callable

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
import rclpy
import yaml

from bench_simulator import proc_usage, ROBOT
from mr_dynamics import fleet

LISTENER = '''
import sys, time, rclpy
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('bench_fleet_listener')
received = []
def count(message):
    received.append(time.monotonic())
for k in range(1, int(sys.argv[1]) + 1):
    for kind, topic in ((Odometry, 'odom'), (JointState, 'joint_states')):
        node.create_subscription(kind, f'/robot{k}/{topic}', count, qos_profile_sensor_data,
                                 raw=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
window = [t for t in received if t >= received[-1] - float(sys.argv[2])] if received else []
print(len(window) / float(sys.argv[2]) if window else 0.0, flush=True)
'''


def split_cores() -> tuple[set[int], set[int]]:
    """Return (the simulator's core, everyone else's): one core each when there are two."""
    available = sorted(os.sched_getaffinity(0))
    if len(available) < 2:
        return set(available), set(available)
    return {available[0]}, set(available[1:])


SIMULATOR_CORES, OTHER_CORES = split_cores()  # read before this process pins itself


def pinned_to(which: set[int]) -> Callable[[], None]:
    """Return a preexec_fn pinning the child (and every thread it starts) to ``which``."""
    return lambda: os.sched_setaffinity(0, which)


def start(count: int, mode: str, directory: str, listen: bool, window: float,
          priority: int = 0) -> list[subprocess.Popen]:
    path = os.path.join(directory, f'fleet_{count}.yaml')
    with open(path, 'w', encoding='utf-8') as stream:
        yaml.safe_dump(fleet.grid(count, ROBOT, spacing=2.0), stream)
    exe = os.path.join(get_package_prefix('mr_dynamics'), 'lib', 'mr_dynamics', 'simulator')
    log = open(os.path.join(directory, 'simulator.log'), 'w')
    sim = subprocess.Popen([exe, '--ros-args', '-p', f'fleet_file:={path}', '-p', f'mode:={mode}',
                            '-p', 'cmd_vel_bridge:=true', '-p', 'publish_rate:=50.0',
                            '-p', 'cmd_vel_timeout:=2.0', '-p', f'loop_priority:={priority}'],
                           stdout=log, stderr=subprocess.STDOUT,
                           preexec_fn=pinned_to(SIMULATOR_CORES))
    if not listen:
        return [sim]
    listener = subprocess.Popen([sys.executable, '-c', LISTENER, str(count), str(window)],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                preexec_fn=pinned_to(OTHER_CORES))
    return [sim, listener]


def run_once(node, count: int, mode: str, duration: float, warmup: float,
             directory: str, listen: bool = True, priority: int = 0) -> dict[str, float]:
    procs = start(count, mode, directory, listen, duration, priority)
    counters: dict[str, str] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('/simulator'):
                counters.clear()
                counters.update({kv.key: kv.value for kv in status.values})
    subs = [node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)]
    pubs = [node.create_publisher(Twist, f'/robot{k}/cmd_vel', 10) for k in range(1, count + 1)]
    twist = Twist()
    twist.linear.x, twist.angular.z = 0.3, 0.2
    last_sent = [0.0]

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end or not counters:
            if procs[0].poll() is not None:
                with open(os.path.join(directory, 'simulator.log')) as stream:
                    raise RuntimeError(f'the simulator exited: {stream.read()[-2000:]}')
            if time.monotonic() - last_sent[0] >= 1.0:
                for pub in pubs:
                    pub.publish(twist)
                last_sent[0] = time.monotonic()
            rclpy.spin_once(node, timeout_sec=0.01)

    def snapshot() -> tuple[float, int, int, int]:
        marker = counters.get('sim_time')
        while counters.get('sim_time') == marker:
            spin_for(0.01)
        return (float(counters['sim_time']), int(counters['step_overruns']),
                int(counters['steps']), int(counters['outputs_dropped']))

    try:
        spin_for(warmup + 0.02 * count ** 0.5)
        sim0, over0, steps0, dropped0 = snapshot()
        cpu0, wall0 = proc_usage(procs[0].pid)[0], time.monotonic()
        spin_for(duration)
        sim1, over1, steps1, dropped1 = snapshot()
        cpu1, wall1 = proc_usage(procs[0].pid)[0], time.monotonic()
    finally:
        for sub in subs:
            node.destroy_subscription(sub)
        for pub in pubs:
            node.destroy_publisher(pub)
        for proc in procs:
            proc.send_signal(2)
        for proc in procs:
            try:
                proc.wait(60)  # a thousand robots' publishers take a while to destroy
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return {'rtf': (sim1 - sim0) / (wall1 - wall0),
            'overrun_pct': 100.0 * (over1 - over0) / max(steps1 - steps0, 1),
            'dropped_pct': 100.0 * (dropped1 - dropped0) / max(steps1 - steps0, 1),
            'cpu_pct': 100.0 * (cpu1 - cpu0) / (wall1 - wall0),
            'received_pct': received_share(procs, count, (sim1 - sim0) / (wall1 - wall0))}


def received_share(procs: list[subprocess.Popen], count: int, rtf: float) -> float:
    """Share [%] of the odom + joint_states messages sent that the listener took (nan: none)."""
    if len(procs) < 2:
        return float('nan')
    output = procs[1].stdout.read().split() if procs[1].stdout else []
    sent = 2 * count * 50.0 * rtf  # per wall second
    return 100.0 * float(output[-1]) / sent if output and sent else float('nan')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', default='1,10,100,300,1000', help='fleet sizes N')
    parser.add_argument('--duration', type=float, default=10.0, help='measured window [s]')
    parser.add_argument('--warmup', type=float, default=3.0, help='ignored start-up [s]')
    parser.add_argument('--repeats', type=int, default=3, help='runs per figure (median)')
    parser.add_argument('--loop-priority', type=int, default=0,
                        help="the simulator's loop_priority (SCHED_FIFO; 0: normal)")
    args = parser.parse_args()
    os.sched_setaffinity(0, OTHER_CORES)  # this driver keeps off the simulator's core
    rclpy.init()
    node = rclpy.create_node('bench_fleet')
    print(f'fleet benchmark: diff_drive robots, dt = 1 ms RK4, cmd_vel bridged for every robot, '
          f'odom/TF/joint_states at 50 Hz per robot, each robot at its own phase; '
          f'{args.duration:g} s windows, median of {args.repeats}; {os.cpu_count()} cores; '
          'listener: raw bytes, best effort, SingleThreadedExecutor; simulator pinned to core '
          f'{sorted(SIMULATOR_CORES)}, listener and driver to {sorted(OTHER_CORES)}; '
          f'loop_priority {args.loop_priority}')
    print('| robots | odom + joint_states subscribed | real-time factor (realtime) | step '
          'overruns | steps\' outputs dropped | CPU (% of one core) | listener took (realtime) '
          '| fast mode (x real time) | load |')
    print('|---|---|---|---|---|---|---|---|---|')
    with tempfile.TemporaryDirectory() as directory:
        for count in (int(n) for n in args.sizes.split(',')):
            for listen in (True, False):
                real = [run_once(node, count, 'realtime', args.duration, args.warmup,
                                 directory, listen, args.loop_priority)
                        for _ in range(args.repeats)]
                fast = [run_once(node, count, 'fast', args.duration, args.warmup, directory,
                                 listen) for _ in range(args.repeats)]
                med = {k: statistics.median(r[k] for r in real) for k in real[0]}
                speed = statistics.median(r['rtf'] for r in fast)
                print(f'| {count} | {"yes" if listen else "no (TF only)"} | {med["rtf"]:.4f} | '
                      f'{med["overrun_pct"]:.2f} % | {med["dropped_pct"]:.2f} % | '
                      f'{med["cpu_pct"]:.1f} % | '
                      f'{med["received_pct"]:.1f} % | {speed:.2f} | '
                      f'{os.getloadavg()[0]:.1f} |', flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
