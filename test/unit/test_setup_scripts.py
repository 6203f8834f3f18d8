# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The set-up script's decision to build or skip each vendored interface package."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_common(command: str, prefixes: list[str]) -> subprocess.CompletedProcess[str]:
    """Run ``command`` after sourcing scripts/common.sh, with ``prefixes`` as the underlays."""
    env = dict(os.environ, AMENT_PREFIX_PATH=':'.join(prefixes))
    script = f'source "{ROOT}/scripts/common.sh"; set +e; {command}'
    return subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True)


def underlay_has_tf2_msgs(prefixes: list[str]) -> bool:
    return run_common('mr_underlay_has tf2_msgs', prefixes).returncode == 0


def fake_underlay(root: Path, name: str, packages: list[str]) -> str:
    """Make an install prefix whose ament index lists ``packages``; return its path."""
    marker = root / name / 'share' / 'ament_index' / 'resource_index' / 'packages'
    marker.mkdir(parents=True)
    for package in packages:
        (marker / package).write_text('')
    return str(root / name)


def colcon_skip(prefixes: list[str]) -> str:
    """Return the colcon arguments the set-up would skip packages with."""
    result = run_common('mr_colcon_skip', prefixes)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_a_real_underlay_with_tf2_msgs_skips_the_local_copy(tmp_path):
    assert underlay_has_tf2_msgs([fake_underlay(tmp_path, 'opt_ros_jazzy', ['tf2_msgs'])])


def test_our_own_install_or_an_underlay_without_it_does_not(tmp_path):
    own = os.path.join(ROOT, 'install', 'tf2_msgs')
    other = tmp_path / 'other_underlay'
    (other / 'share').mkdir(parents=True)
    assert not underlay_has_tf2_msgs([own, str(other)])


def test_an_underlay_with_simulation_interfaces_skips_only_that_package(tmp_path):
    underlay = fake_underlay(tmp_path, 'opt_ros_jazzy', ['simulation_interfaces', 'rclpy'])
    assert colcon_skip([underlay]) == '--packages-skip simulation_interfaces'


def test_underlays_providing_both_vendored_packages_skip_both(tmp_path):
    first = fake_underlay(tmp_path, 'opt_ros_jazzy', ['tf2_msgs'])
    second = fake_underlay(tmp_path, 'overlay', ['simulation_interfaces'])
    assert colcon_skip([first, second]) == '--packages-skip tf2_msgs simulation_interfaces'


def test_no_underlay_or_only_our_own_install_skips_nothing(tmp_path):
    own = os.path.join(ROOT, 'install', 'simulation_interfaces')
    other = fake_underlay(tmp_path, 'other_underlay', ['geometry_msgs'])
    assert colcon_skip([own, other]) == ''
    assert colcon_skip([]) == ''
