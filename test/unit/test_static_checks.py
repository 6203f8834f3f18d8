# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Static checks of ``src/`` (issue 9): ament's flake8 and pep257 clean, ``mypy --strict`` clean.

Each checker runs as a subprocess of this venv's Python (``python -m``), with the ament
defaults (max line 99, google import order, single quotes, ament's pep257 ignores). A test is
skipped only when its checker is not installed.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SRC = os.path.join(ROOT, 'src')
PACKAGES = ('mr_dynamics', 'tf2_msgs', 'mr_dynamics_msgs')
#: The flake8 plugins ament_flake8's checks come from (ament_flake8's package.xml).
FLAKE8_PLUGINS = ('flake8_builtins', 'flake8_comprehensions', 'flake8_docstrings',
                  'flake8_import_order', 'flake8_quotes')
#: mypy --strict covers the pure layer: the library without the ROS nodes and the ROS glue.
PURE_LAYER_EXCLUDE = 'mr_dynamics/(nodes|ros)/'
TIMEOUT = 150.0  # [s]; a cold mypy run takes about 10 s here


def installed(module: str) -> bool:
    """Whether ``module`` is importable by this Python."""
    return importlib.util.find_spec(module) is not None


def require(tool: str) -> None:
    """Skip the test when ``tool`` is not installed."""
    if not installed(tool):
        pytest.skip(f'{tool} is not installed in {sys.prefix}')


def run_checker(module: str, args: list[str], cwd: str) -> None:
    """Run ``python -m module args`` in ``cwd``; fail with its output unless it exits 0."""
    result = subprocess.run([sys.executable, '-m', module, *args], cwd=cwd,
                            capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0, (
        f'{module} {" ".join(args)} (in {cwd}) exited {result.returncode}:\n'
        f'{result.stdout}\n{result.stderr}')


def test_ament_flake8_is_clean_on_src() -> None:
    require('ament_flake8')
    missing = [plugin for plugin in FLAKE8_PLUGINS if not installed(plugin)]
    assert not missing, f'ament_flake8 runs without its plugins {missing}: install them'
    run_checker('ament_flake8.main', list(PACKAGES), SRC)


def test_ament_pep257_is_clean_on_src() -> None:
    require('ament_pep257')
    run_checker('ament_pep257.main', list(PACKAGES), SRC)


def test_mypy_strict_is_clean_on_the_pure_layer() -> None:
    require('mypy')
    # No cache: a cache under src/ would change the workspace hash that scripts/ build on.
    run_checker('mypy', ['--strict', 'mr_dynamics', '--exclude', PURE_LAYER_EXCLUDE,
                         '--cache-dir', os.devnull], os.path.join(SRC, 'mr_dynamics'))
