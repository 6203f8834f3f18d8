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


def test_the_library_snippet_runs():
    blocks = re.findall(r'```python\n(.*?)```', readme(), re.S)
    assert blocks
    exec(compile(blocks[0], 'README.md', 'exec'), {})  # noqa: S102 - our own documentation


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
