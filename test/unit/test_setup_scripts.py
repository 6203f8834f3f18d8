# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The set-up script's decision to build or skip the local tf2_msgs."""

from __future__ import annotations

import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def underlay_has_tf2_msgs(prefixes: list[str]) -> bool:
    env = dict(os.environ, AMENT_PREFIX_PATH=':'.join(prefixes))
    script = f'source "{ROOT}/scripts/common.sh"; set +e; mr_underlay_has_tf2_msgs'
    return subprocess.run(['bash', '-c', script], env=env).returncode == 0


def test_a_real_underlay_with_tf2_msgs_skips_the_local_copy(tmp_path):
    underlay = tmp_path / 'opt_ros_jazzy'
    marker = underlay / 'share' / 'ament_index' / 'resource_index' / 'packages'
    marker.mkdir(parents=True)
    (marker / 'tf2_msgs').write_text('')
    assert underlay_has_tf2_msgs([str(underlay)])


def test_our_own_install_or_an_underlay_without_it_does_not(tmp_path):
    own = os.path.join(ROOT, 'install', 'tf2_msgs')
    other = tmp_path / 'other_underlay'
    (other / 'share').mkdir(parents=True)
    assert not underlay_has_tf2_msgs([own, str(other)])
