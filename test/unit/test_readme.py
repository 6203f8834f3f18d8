# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The README's library snippet runs, and it documents every kind and parameter."""

from __future__ import annotations

import os
import re

import pytest

from mr_dynamics import models
from mr_dynamics.actuators import DCMotorParams, TorqueActuatorParams
from mr_dynamics.params import describe

README = os.path.join(os.path.dirname(__file__), '..', '..', 'README.md')


def readme() -> str:
    with open(README, encoding='utf-8') as stream:
        return stream.read()


def test_the_library_snippets_run():
    blocks = [block for block in re.findall(r'```python\n(.*?)```', readme(), re.S)
              if 'from mr_dynamics import' in block]
    assert len(blocks) >= 2  # the model library and the batch API
    for block in blocks:
        exec(compile(block, 'README.md', 'exec'), {})  # noqa: S102 - our own documentation


@pytest.mark.parametrize('kind', models.KINDS)
def test_every_kind_and_parameter_is_documented(kind):
    text = readme()
    assert f'### `{kind}`' in text
    for row in describe(models.REGISTRY[kind].Params):
        if row['kind'] != 'nested':  # torque.* and motor.*: the actuator tables
            assert f'`{row["name"]}`' in text, row['name']


def test_actuator_parameters_are_documented():
    text = readme()
    for cls in (DCMotorParams, TorqueActuatorParams):
        for row in describe(cls):
            assert f'`{row["name"]}`' in text, row['name']


def test_the_parameter_section_is_current():
    from mr_dynamics.tools.params_doc import markdown
    assert markdown() in readme()


ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILT = ('install/', 'build/', 'log/', '.venv/')  # made by the set-up, not in the repository


def test_every_relative_path_the_readme_names_exists():
    text = readme()
    named = set(re.findall(r'`((?:config|scripts|src|test|benchmarks|examples)/[^`\s]*)`', text))
    named |= set(re.findall(r'\]\(((?!https?:)[^)#\s]+)\)', text))
    assert named
    missing = [path for path in sorted(named) if '<' not in path and '*' not in path
               and not path.startswith(BUILT) and not os.path.exists(os.path.join(ROOT, path))]
    assert not missing


def test_the_readme_speaks_to_users():
    text = readme()
    for foreign in ('ROS_ON_PIP', '../shared', 'the issue', "issue's", 'models_reference.md'):
        assert foreign not in text, foreign
    assert not re.search(r'\b\d{3,4} tests\b', text)  # no hand-written test counts


def test_the_drive_example_is_the_one_in_the_readme():
    with open(os.path.join(ROOT, 'examples', 'drive.py'), encoding='utf-8') as stream:
        body = ''.join(stream.readlines()[3:])  # past the licence header and the docstring
    assert f'```python\n{body}```' in readme()


def test_the_node_parameter_tables_are_current():
    from mr_dynamics.bridge import BridgeParams
    from mr_dynamics.node_params import SimulatorParams
    from mr_dynamics.teleop import TeleopParams
    from mr_dynamics.tools.params_doc import node_markdown
    for schema in (SimulatorParams, BridgeParams, TeleopParams):
        assert node_markdown(schema) in readme(), schema.__name__
