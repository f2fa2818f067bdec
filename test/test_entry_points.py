# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Every console script: --help prints usage and exits 0; a bad argument gets one line and exit status 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tmrp_ros.ros.launching import local_ros_env

ROOT = Path(__file__).resolve().parents[1]
K4A_MKV = ROOT.parent / 'shared' / 'data' / 'azure-kinect' / 'recording.mkv'


def _console_scripts() -> dict[str, str]:
    """name -> 'module:function', as setup.py declares them."""
    text = (ROOT / 'setup.py').read_text()
    return dict(re.findall(r"'(\w+) = ([\w.]+:\w+)'", text))


SCRIPTS = _console_scripts()


def _call(target: str, args: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    module, func = target.split(':')
    code = f'import sys\nfrom {module} import {func}\nsys.exit({func}({args!r}))'
    return subprocess.run(
        [sys.executable, '-c', code],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
        env=local_ros_env(),  # nothing here starts ROS, but nothing may leave the machine if it did
        cwd=cwd,
    )


def test_every_console_script_is_listed() -> None:
    assert {'tmrp_register_node', 'tmrp_synthetic_publisher', 'tmrp_bag', 'tmrp_ros_precompile', 'tmrp_soak'} <= set(
        SCRIPTS
    )


@pytest.mark.parametrize('name', sorted(SCRIPTS))
def test_help_prints_usage_and_exits_0(name: str) -> None:
    out = _call(SCRIPTS[name], ['--help'])
    assert out.returncode == 0, out.stderr
    assert 'usage:' in out.stdout
    assert 'Traceback' not in out.stdout + out.stderr


def test_node_help_lists_every_parameter_with_its_default() -> None:
    from tmrp_ros.ros.params import PARAMETERS

    out = _call(SCRIPTS['tmrp_register_node'], ['--help'])
    for p in PARAMETERS:
        assert f'{p.name} (default {p.default!r})' in out.stdout


def _one_line_error(out: subprocess.CompletedProcess[str], *words: str) -> None:
    text = out.stdout + out.stderr
    lines = [line for line in text.splitlines() if line.strip()]
    assert out.returncode == 2, text
    assert len(lines) == 1, text
    assert 'Traceback' not in text
    for word in words:
        assert word in lines[0], (word, lines[0])


BAD_ARGUMENTS = [
    ('tmrp_bench', ['--methods', 'zbuffer,bilinear'], ('bilinear', 'zbuffer')),
    ('tmrp_bench', ['--experiments', '3'], ('3', 'k4a')),
    ('tmrp_bench', ['--frames', 'many'], ('many',)),
    ('tmrp_bench', ['--rate', '0'], ('--rate', '0')),
    ('tmrp_bench', ['--pin-threads=3'], ('--pin-threads', '3')),
    ('tmrp_ros_precompile', ['--methods', 'fast'], ('fast', 'tmrp')),
    ('tmrp_e2e_bench', ['--method', 'fast'], ('fast', 'zbuffer')),
    ('tmrp_e2e_bench', ['--pin-threads=yes'], ('--pin-threads', 'yes')),
    ('tmrp_soak', ['--minutes', '0'], ('--minutes',)),
    ('tmrp_bag', ['register', 'in.bag', 'out', '--channel-topic', 'ir'], ('ir', 'NAME=')),
    ('tmrp_bag', ['register', 'in.bag', 'out', '--start', '5', '--end', '1'], ('--end', '--start')),
    ('tmrp_bag', ['register', 'in.bag', 'out', '-p', 'method:=fast'], ('method', 'fast')),
    ('tmrp_bag', ['register', 'in.bag', 'out', '-p', 'pin_threads:=maybe'], ('pin_threads', 'maybe')),
    ('tmrp_bag', ['register', 'in.bag', 'out', '-p', 'queue_size=3'], ('name:=value',)),
    ('tmrp_bag', ['info', 'no_such.bag'], ('no_such.bag', 'no such bag')),
    ('tmrp_bag', ['frobnicate'], ('frobnicate',)),
    ('tmrp_bag', ['register', 'in.bag', 'out', '--output-transport', 'png'], ('--output-transport', 'png')),
    ('tmrp_bag', ['register-many', 'no_such_folder', '--out-dir', 'o'], ('no_such_folder', 'no such bag')),
    ('tmrp_bag', ['register-many', '.', '--out-dir', 'o', '--workers', '0'], ('--workers',)),
    ('tmrp_bag', ['register-many', 'x.bag'], ('--out-dir',)),
    ('tmrp_k4a_register', ['x.mkv'], ('--out', '--png')),
]


#: python -m tools that are not console scripts
BAD_MODULE_ARGUMENTS = [
    ('tmrp_ros.bench.fleet:main', ['--bags', 'x'], ('--bags', 'x')),
    ('tmrp_ros.bench.fleet:main', ['--experiment', '3'], ('--experiment', '3')),
    ('tmrp_ros.bench.edges:main', ['--frames', '0'], ('--frames', '0')),
    ('tmrp_ros.bench.edges:main', ['--experiments', '7'], ('7',)),
    ('tmrp_ros.bench.profile:main', ['--method', 'nope'], ('--method', 'nope')),
    ('tmrp_ros.bench.profile:main', ['--channels', 'ir,depth'], ('depth',)),
    ('tmrp_ros.bench.profile:main', ['--seconds', 'inf'], ('--seconds', 'inf')),
    ('tmrp_ros.evaluate.__main__:main', ['--size', 'huge'], ('--size', 'huge')),
    ('tmrp_ros.bench.null_node:main', ['--ros-args', '-p', 'build_per_frame:=maybe'], ('build_per_frame', 'maybe')),
    ('tmrp_ros.bench.null_node:main', ['--ros-args', '--bogus'], ('--bogus',)),
]


@pytest.mark.parametrize(
    ('target', 'args', 'words'), BAD_MODULE_ARGUMENTS, ids=[' '.join(a[1]) for a in BAD_MODULE_ARGUMENTS]
)
def test_python_m_tools_refuse_bad_arguments_in_one_line(
    tmp_path: Path, target: str, args: list[str], words: tuple[str, ...]
) -> None:
    _one_line_error(_call(target, args, cwd=tmp_path), *words)


@pytest.mark.parametrize(('name', 'args', 'words'), BAD_ARGUMENTS, ids=[' '.join(a[1]) for a in BAD_ARGUMENTS])
def test_bad_arguments_get_one_line_and_status_2(
    tmp_path: Path, name: str, args: list[str], words: tuple[str, ...]
) -> None:
    _one_line_error(_call(SCRIPTS[name], args, cwd=tmp_path), *words)


def test_k4a_tools_refuse_a_file_that_is_not_a_recording(tmp_path: Path) -> None:
    fake = tmp_path / 'fake.mkv'
    fake.write_bytes(b'not a matroska file')
    _one_line_error(_call(SCRIPTS['tmrp_k4a_register'], [str(fake), '--png', str(tmp_path / 'png')]), 'Matroska')
    out = _call(SCRIPTS['tmrp_k4a_calibration'], [str(fake), '--out-dir', str(tmp_path / 'c')])
    _one_line_error(out, 'Matroska')


@pytest.mark.skipif(not K4A_MKV.exists(), reason='needs ../shared/data/azure-kinect')
def test_k4a_calibration_reads_the_modes_from_the_recording_and_refuses_a_contradiction(tmp_path: Path) -> None:
    out = _call(SCRIPTS['tmrp_k4a_calibration'], [str(K4A_MKV), '--depth-mode', 'WFOV_UNBINNED', '--out-dir', 'c'])
    _one_line_error(out, 'WFOV_UNBINNED', 'NFOV_UNBINNED')
    out = _call(SCRIPTS['tmrp_k4a_calibration'], [str(K4A_MKV), '--out-dir', str(tmp_path / 'c')], cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    params = (tmp_path / 'c' / 'tmrp_params.yaml').read_text()
    assert 'NFOV_UNBINNED -> 720P' in params
    assert f'depth_camera_info_url: {(tmp_path / "c" / "depth_camera_info.yaml").as_uri()}' in params


def test_help_states_the_defaults_and_choices_the_issue_found_missing() -> None:
    """The demo offers k4a; the Azure Kinect tool says where its modes come from; the YAML lists every method."""
    from tmrp_ros.core import METHODS
    from tmrp_ros.ros.launching import config_path

    assert 'k4a' in _call(SCRIPTS['tmrp_demo'], ['--help']).stdout
    text = ' '.join(_call(SCRIPTS['tmrp_k4a_calibration'], ['--help']).stdout.split())
    assert "default: the MKV's K4A_DEPTH_MODE tag, or NFOV_UNBINNED for a JSON file" in text
    assert "default: the MKV's K4A_COLOR_MODE tag, or 720P for a JSON file" in text
    config = config_path('tmrp_ros.yaml').read_text()
    assert f'({" | ".join(METHODS)})' in config


README_MODULES = ['tmrp_ros.node', 'tmrp_ros.synthetic_publisher', 'tmrp_ros.e2e_bench', 'tmrp_ros.bag_bench']
README_MODULES += ['tmrp_ros.soak', 'tmrp_ros.bench', 'tmrp_ros.bag', 'tmrp_ros.bench.null_node']


@pytest.mark.parametrize('module', README_MODULES)
def test_the_python_m_paths_the_readme_names_still_run(module: str) -> None:
    """The modules moved into subpackages; python -m with the old names (and the packages) still works."""
    out = subprocess.run(
        [sys.executable, '-m', module, '--help'],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
        env=local_ros_env(),
    )
    assert out.returncode == 0, out.stderr
    assert 'usage:' in out.stdout
    readme = (ROOT / 'README.md').read_text()
    assert f'-m {module}' in readme or module == 'tmrp_ros.bag'
