# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""What a newcomer runs first: the README's drive example and the ROS shell."""

from __future__ import annotations

import os
import re
import subprocess
import sys

from harness import ROBOTS, ROOT

EXAMPLE = os.path.join(ROOT, 'examples', 'drive.py')


def test_the_drive_example_moves_the_robot(launch, ros_env):
    robot = os.path.join(ROBOTS, 'diff_drive.yaml')
    # As scripts/run.sh starts it: the bridge hosted in the simulator's process.
    launch('simulator', '-r', '__ns:=/newcomer', '--params-file', robot,
           '-p', 'cmd_vel_bridge:=true')
    done = subprocess.run([sys.executable, EXAMPLE, '--ros-args', '-r', '__ns:=/newcomer'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    x, y = (float(v) for v in re.search(r'x = (\S+) m, y = (\S+) m', done.stdout).groups())
    # 0.3 m/s and 0.5 rad/s for 3 s from the first motion: an arc of radius 0.6 m through
    # 1.5 rad, to (0.60, 0.56) m, give or take the acceleration ramp and the 20 Hz loop.
    assert 0.45 < x < 0.66 and 0.35 < y < 0.62


def test_the_shell_script_runs_a_command_with_everything_importable(ros_env):
    code = ('import rclpy, mr_dynamics_msgs.msg, tf2_msgs.msg, mr_dynamics.models, os; '
            'print(os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])')
    env = {k: v for k, v in ros_env.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    done = subprocess.run([os.path.join(ROOT, 'scripts', 'shell.sh'), 'python', '-c', code],
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == 'LOCALHOST'


def test_the_library_imports_from_the_venv_python_without_sourcing(tmp_path):
    venv_python = os.path.join(ROOT, '.venv', 'bin', 'python')
    env = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path)}
    done = subprocess.run([venv_python, '-c', 'from mr_dynamics import models; '
                           'print(models.create("diff_drive").kind)'],
                          env=env, capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == 'diff_drive'
