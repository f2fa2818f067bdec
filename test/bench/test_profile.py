# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""tmrp_ros.bench.profile: numba's JIT functions placed where the engine put them (its arguments: test_entry_points)."""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys

import pytest

from tmrp_ros.bench.profile import main, readable

# A fresh interpreter: the hook must be in place before numba compiles anything.
_PLACED = """
from tmrp_ros.bench.profile import jit_symbols, keep_jit_objects, readable, write_perf_map
keep_jit_objects()
from numba import njit

@njit
def add_one(x):
    return x + 1

assert add_one(41) == 42
cres = add_one.overloads[add_one.signatures[0]]
name = cres.fndesc.llvm_func_name
address = cres.library.get_pointer_to_function(name)
symbols = jit_symbols()
assert symbols.get(address, (0, ''))[1] == name, (hex(address), name)
size = symbols[address][0]
assert 0 < size < 4096
assert readable(name).endswith('add_one'), readable(name)
path = write_perf_map(symbols, 12345)
assert f'{address:x} {size:x} {name}' in open(path).read().splitlines()
print('ok')
"""


def test_a_compiled_function_is_mapped_at_its_entry_with_its_size() -> None:
    result = subprocess.run([sys.executable, '-c', _PLACED], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith('ok')


def test_readable_names() -> None:
    assert readable('_ZN8tmrp_ros4core7kernels4tmrp15_tmrp_lane_passB4v676B52c8tJTIeE') == (
        'tmrp_ros.core.kernels.tmrp._tmrp_lane_pass'
    )
    assert readable('_ZN13_3cdynamic_3e36__numba_parfor_gufunc_0x7f63cf259ed0B4v182') == (
        '<dynamic>.__numba_parfor_gufunc_0x7f63cf259ed0'
    )
    assert readable('__memset_avx2_unaligned_erms') == '__memset_avx2_unaligned_erms'


def test_annotate_refuses_another_architecture_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(platform, 'machine', lambda: 'aarch64')
    with pytest.raises(SystemExit) as exc:
        main(['--annotate', '_block_setup'])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert 'x86-64' in err
    assert 'aarch64' in err
    assert 'Traceback' not in err


def _can_record() -> bool:
    if shutil.which('perf') is None:
        return False
    try:
        with open('/proc/sys/kernel/perf_event_paranoid') as fh:
            paranoid = int(fh.read())
    except OSError:
        return False
    return os.geteuid() == 0 or paranoid <= 2


@pytest.mark.skipif(not _can_record(), reason='perf is not installed or may not record this process')
def test_profiles_with_the_wait_policy_of_the_executables() -> None:
    """OpenMP threads wait passively as in the node and the bench (libgomp's default spins: 4 % of a #2 profile)."""
    env = {k: v for k, v in os.environ.items() if k != 'OMP_WAIT_POLICY'}
    result = subprocess.run(
        [sys.executable, '-m', 'tmrp_ros.bench.profile', '--method', 'splat', '--seconds', '0.5', '--top', '3'],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env=env,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    head = result.stdout.splitlines()[0]
    assert 'OMP_WAIT_POLICY PASSIVE' in head, head
    assert 'frames in' in head
