# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS-free layers import and work with ROS and rosbags made unimportable."""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import sys
for name in ('rclpy', 'sensor_msgs', 'rosbags', 'diagnostic_msgs', 'tf2_ros', 'message_filters'):
    sys.modules[name] = None  # any import of them now raises ImportError
import numpy as np
import tmrp_ros.core as core
import tmrp_ros.core.synthetic as syn
import tmrp_ros.ros.msgconv
import tmrp_ros.ros.compressed as compressed
import tmrp_ros.ros.points as points
source, target, t = syn.camera_pair((40, 36), (160, 90))
frame = syn.render_frame(source)
out = core.Registration(source, target, t).register(frame.depth_mm).depth
assert out.shape == (90, 160) and (out > 0).any()
fmt, data = compressed.encode_compressed_depth(out, compressed.CompressedDepthConfig(format='rvl'))
assert (compressed.decode_compressed_depth(fmt, data)[0] == out).all()
assert points.PointCloudBuilder(target).build(out, None).width == 160
print('ok')
"""


def test_core_and_msgconv_run_without_ros() -> None:
    """tmrp_ros.core and the ROS-free pieces of tmrp_ros.ros (msgconv, compressed, rvl, points) never import rclpy,
    message packages or rosbags."""
    out = subprocess.run([sys.executable, '-c', PROBE], capture_output=True, text=True, check=False, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith('ok')


def _import_graph() -> dict[str, set[str]]:
    """module -> the tmrp_ros modules it imports (at any level, TYPE_CHECKING blocks excepted)."""
    import ast
    from pathlib import Path

    import tmrp_ros

    root = Path(tmrp_ros.__file__).parent
    modules = {}
    for path in root.rglob('*.py'):
        parts = path.relative_to(root.parent).with_suffix('').parts
        name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
        modules[name] = path
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        skip = {
            id(n)
            for node in ast.walk(tree)
            if isinstance(node, ast.If) and 'TYPE_CHECKING' in ast.unparse(node.test)
            for n in ast.walk(node)
        }
        deps: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name in modules)
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith('tmrp_ros'):
                for a in node.names:
                    sub = f'{node.module}.{a.name}'
                    deps.add(sub if sub in modules else node.module)
        graph[name] = deps - {name}
    return graph


def test_no_import_cycle_in_the_package() -> None:
    """Walk every module's imports (lazy ones included): the package's import graph has no cycle."""
    graph = _import_graph()
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                cycle = [*stack[stack.index(dep) :], dep]
                raise AssertionError('import cycle: ' + ' -> '.join(cycle))
            if dep not in state:
                visit(dep)
        stack.pop()
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert 'tmrp_ros.core.registration' in graph


def test_the_core_never_imports_the_azure_kinect_calibration_or_the_shells() -> None:
    """tmrp_ros.core (but its k4a calibration module) depends on nothing outside it, nor on core.k4a."""
    graph = _import_graph()
    for module, deps in graph.items():
        if not module.startswith('tmrp_ros.core') or module == 'tmrp_ros.core.k4a':
            continue
        outside = {d for d in deps if not d.startswith('tmrp_ros.core') or d == 'tmrp_ros.core.k4a'}
        assert not outside, (module, outside)


def test_no_module_is_a_house() -> None:
    """The layout keeps rooms small: no module of the package beyond about 700 lines (docs/architecture.md)."""
    from pathlib import Path

    import tmrp_ros

    sizes = {p.name: len(p.read_text().splitlines()) for p in Path(tmrp_ros.__file__).parent.rglob('*.py')}
    assert max(sizes.values()) <= 720, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]
