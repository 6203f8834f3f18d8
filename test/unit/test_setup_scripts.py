# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The set-up scripts: the decision to build or skip each vendored interface package, and the
data files the built workspace installs in mr_dynamics's share directory.
"""

from __future__ import annotations

import os
from pathlib import Path
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: mr_dynamics's share directory in the workspace the set-up builds (colcon's isolated layout).
SHARE = Path(ROOT, 'install', 'mr_dynamics', 'share', 'mr_dynamics')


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


@pytest.mark.parametrize('folder, pattern', [('robots', '*.yaml'), ('foxglove', '*.json')])
def test_the_built_workspace_installs_the_config_files(folder, pattern):
    """The robot files and the Foxglove layout, as ``ros2 pkg prefix mr_dynamics`` finds them."""
    source = sorted(Path(ROOT, 'config', folder).glob(pattern))
    installed = SHARE / 'config' / folder
    assert source, f'no {pattern} in config/{folder}'
    assert sorted(p.name for p in installed.glob(pattern)) == [p.name for p in source], (
        f'{installed} does not hold config/{folder}/{pattern}: is the workspace built '
        '(scripts/test.sh builds it)?')
    for path in source:
        assert (installed / path.name).read_bytes() == path.read_bytes(), path.name
