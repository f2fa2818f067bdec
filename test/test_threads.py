# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Threading set-up: the executables give OpenMP a passive wait policy; the library and the user's choice are left."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import tmrp_ros

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str, **env: str) -> str:
    import os

    environ = {k: v for k, v in os.environ.items() if k != 'OMP_WAIT_POLICY'} | env
    out = subprocess.run(
        [sys.executable, '-c', code], check=True, capture_output=True, text=True, timeout=120, env=environ
    )
    return out.stdout.strip()


def test_importing_and_using_the_library_changes_no_process_setting() -> None:
    code = (
        'import os\nfrom tmrp_ros.core import warm_up\nwarm_up(("splat",))\n'
        'import numba\nprint(os.environ.get("OMP_WAIT_POLICY"), numba.threading_layer())'
    )
    assert _run(code) == 'None omp'


def test_configure_threading_makes_idle_threads_sleep() -> None:
    code = (
        'import os\nfrom tmrp_ros.process.threads import configure_threading\nline = configure_threading()\n'
        'from tmrp_ros.core import warm_up\nwarm_up(("splat",))\nprint(os.environ["OMP_WAIT_POLICY"], "|", line)'
    )
    policy, line = _run(code).split(' | ')
    assert policy == 'PASSIVE'
    assert 'layer omp' in line
    assert 'OMP_WAIT_POLICY PASSIVE' in line


def test_a_users_wait_policy_is_kept() -> None:
    code = 'from tmrp_ros.process.threads import configure_threading\nprint(configure_threading())'
    assert 'OMP_WAIT_POLICY ACTIVE' in _run(code, OMP_WAIT_POLICY='ACTIVE')


def test_too_late_changes_nothing() -> None:
    code = (
        'import os, numba\nnumba.get_num_threads()\nfrom tmrp_ros.process.threads import configure_threading\n'
        'configure_threading()\nprint(os.environ.get("OMP_WAIT_POLICY"))'
    )
    assert _run(code) == 'None'


def _calls(func: ast.FunctionDef, names: set[str]) -> bool:
    return any(
        isinstance(n, ast.Call) and getattr(n.func, 'id', getattr(n.func, 'attr', None)) in names
        for n in ast.walk(func)
    )


@pytest.mark.parametrize(
    'target', sorted(set(re.findall(r"= ([\w.]+:\w+)'", (ROOT / 'setup.py').read_text()))), ids=lambda t: t
)
def test_every_console_script_sets_up_threading(target: str) -> None:
    """Each entry point calls configure_threading (the bench: in its children) before any kernel runs."""
    module, func_name = target.split(':')
    path = Path(tmrp_ros.__file__).parent.joinpath(*module.split('.')[1:]).with_suffix('.py')
    tree = ast.parse(path.read_text())
    func = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == func_name)
    assert _calls(func, {'configure_threading', '_set_up_threading'}), target
