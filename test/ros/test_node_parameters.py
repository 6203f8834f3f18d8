# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""A node's parameters are checked together: a rule across fields sees every given value."""

from __future__ import annotations

import pytest

from mr_dynamics.config import ConfigError
from mr_dynamics.nodes.cmd_vel_bridge_node import CmdVelBridge


def test_values_valid_only_together_are_accepted(in_process):
    # transport_delay 0.3 is refused beside the default tolerance 0.2, valid beside 0.5.
    ros = in_process('-p', 'transport_delay:=0.3', '-p', 'state_time_tolerance:=0.5')
    bridge = ros.add(CmdVelBridge(context=ros.context))
    assert bridge.get_parameter('transport_delay').value == 0.3
    assert bridge.get_parameter('state_time_tolerance').value == 0.5


def test_a_rule_across_fields_names_both_values(in_process):
    ros = in_process('-p', 'transport_delay:=0.3', '-p', 'state_time_tolerance:=0.25')
    with pytest.raises(ConfigError, match=r'transport_delay = 0\.3: must be < '
                                          r'state_time_tolerance = 0\.25'):
        CmdVelBridge(context=ros.context)


def test_a_value_wrong_on_its_own_is_named_alone(in_process):
    ros = in_process('-p', 'transport_delay:=0.7', '-p', 'state_time_tolerance:=1.0')
    with pytest.raises(ConfigError, match=r'transport_delay = 0\.7: out of range'):
        CmdVelBridge(context=ros.context)
