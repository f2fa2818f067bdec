# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros.process.memory: the executables' malloc tuning is explicit, applied only where called, and harmless."""

from __future__ import annotations

import platform
import subprocess
import sys

_PROBE = """
import numpy as np
import tmrp_ros.core, tmrp_ros.bag.register  # the library imports beside it
from tmrp_ros.process.memory import keep_large_allocations
ok = keep_large_allocations()
# large buffers still allocate, fill and free normally afterwards
for _ in range(3):
    a = np.ones(40 << 20, np.uint8)
    assert int(a.sum()) == 40 << 20
    del a
print(ok)
"""


def test_keep_large_allocations_runs_in_a_fresh_process() -> None:
    out = subprocess.run([sys.executable, '-c', _PROBE], capture_output=True, text=True, timeout=120, check=True)
    accepted = out.stdout.strip() == 'True'
    if sys.platform.startswith('linux') and platform.libc_ver()[0] == 'glibc':
        assert accepted, out.stderr
    else:
        assert not accepted


def test_only_entry_points_change_process_settings() -> None:
    """keep_large_allocations is called from executables' main() only, never at import or inside the library."""
    import ast
    from pathlib import Path

    import tmrp_ros

    callers = []
    for path in Path(tmrp_ros.__file__).parent.rglob('*.py'):
        tree = ast.parse(path.read_text())
        for func in ast.walk(tree):
            if not isinstance(func, ast.FunctionDef):
                continue
            for node in ast.walk(func):
                if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'keep_large_allocations':
                    callers.append((path.name, func.name))
        for stmt in tree.body:  # module level: no call at import
            for node in ast.walk(stmt):
                if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'keep_large_allocations':
                    assert isinstance(stmt, ast.FunctionDef), f'{path.name} calls it at import'
    # bench/bag, bag/cli, bench/core, bag/fleet's task (the first thing in a dask worker process), bench/fleet, ros/node,
    # bench/null_node (the e2e bench's transport floor, like for like with the node)
    assert sorted(callers) == [
        ('bag.py', 'main'),
        ('cli.py', 'main'),
        ('core.py', 'main'),
        ('fleet.py', '_register_task'),
        ('fleet.py', 'main'),
        ('node.py', 'main'),
        ('null_node.py', 'main'),
    ]
