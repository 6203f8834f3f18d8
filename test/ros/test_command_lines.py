# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Command lines of the recorder and sysid_run: bad values refused in one line, exit 2."""

from __future__ import annotations

from mr_dynamics.nodes import recorder_node, sysid_run_node
import pytest


@pytest.mark.parametrize('args, field', [
    (['-a', '-d', 'nan'], '-d nan'), (['-a', '-d', '-1'], '-d -1.0'),
    (['-a', '-b', '-5'], '-b -5'), (['/odom', '-a'], 'either -a'),
    (['-a', '--exclude', '('], '--exclude')])
def test_recorder_refuses_bad_options(capsys, args, field):
    with pytest.raises(SystemExit) as stop:
        recorder_node.parse_options(args)
    assert stop.value.code == 2 and field in capsys.readouterr().err


@pytest.mark.parametrize('option, value', [('--max-distance', 'nan'), ('--max-speed', '0'),
                                           ('--settle', 'inf'), ('--settle', '-1')])
def test_sysid_run_refuses_limits_that_cannot_stop_a_test(capsys, tmp_path, option, value):
    with pytest.raises(SystemExit) as stop:
        sysid_run_node.parse_options(['--robot', 'r.yaml', '-o', str(tmp_path / 'out'),
                                      option, value])
    assert stop.value.code == 2 and f'{option} ' in capsys.readouterr().err


def test_sysid_run_takes_an_unlimited_speed(tmp_path):
    options = sysid_run_node.parse_options(['--robot', 'r.yaml', '-o', str(tmp_path / 'out'),
                                            '--max-speed', 'inf'])
    assert options.max_speed == float('inf')
