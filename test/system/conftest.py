# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Fixtures for real-process tests: an rclpy test node and node processes."""

from __future__ import annotations

import itertools
import os

import pytest
import rclpy

from harness import Process

_counter = itertools.count()
LOG_TAIL = 30  # lines of each process's log shown when a test fails


@pytest.fixture(scope='session', autouse=True)
def rclpy_context():
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture
def test_node():
    node = rclpy.create_node(f'mr_test_{next(_counter)}')
    yield node
    node.destroy_node()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Show the last lines each node process logged when a test fails."""
    outcome = yield
    report = outcome.get_result()
    if report.when == 'call' and report.failed:
        for proc in getattr(item, 'node_processes', ()):
            tail = '\n'.join(proc.output().splitlines()[-LOG_TAIL:])
            report.sections.append((f'last lines of {os.path.basename(proc.log_path)}', tail))


@pytest.fixture
def launch(ros_env, tmp_path, request):
    """launch(name, *ros_args, args=()) starts a node process; all are stopped after the test."""
    started = request.node.node_processes = []

    def start(name, *ros_args, args=()):
        proc = Process(name, list(ros_args), ros_env, str(tmp_path), f'{name}_{len(started)}',
                       args)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()
