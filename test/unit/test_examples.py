# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The examples run and say what the README says they show."""

from __future__ import annotations

import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_one_wheel_plot_shows_the_free_case_upright_and_the_concrete_case_falling(tmp_path):
    out = tmp_path / 'paths.png'
    done = subprocess.run([sys.executable, os.path.join(ROOT, 'examples', 'one_wheel_paths.py'),
                           str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'no dissipation: upright after 12 s' in done.stdout
    fall = float(re.search(r'C_rr = 0.015: falls at (\S+) s', done.stdout).group(1))
    assert 7.0 < fall < 8.5
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
