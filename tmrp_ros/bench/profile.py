# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Where a method's frame goes, by numba function: Linux perf on a synthetic scene.

numba's JIT code has no symbols perf can read, so a profile shows bare addresses. Before any kernel loads, this
module keeps every numba code library's object code (compiled now or loaded from numba's cache). After the warm-up it
reads each object's ELF symbol table, places each section where the JIT engine resolved one of its global
functions, and writes perf's map file (/tmp/perf-<pid>.map: perf reads it for JIT code). It then records its own
process with ``perf record`` while it registers frames, and prints perf's report by function (inlined helpers count
in their caller; a parfor's body is its ``__numba_parfor_gufunc``). ``--annotate NAME`` also prints the hottest
instructions of the largest function whose name holds NAME (x86-64, objdump).

    python -m tmrp_ros.bench.profile --method zbuffer --channels ir --experiment 1 --threads 1

Needs ``perf`` (linux-tools) and permission to record this process (root, or kernel.perf_event_paranoid <= 2).
Timings here are a sampling profile's, not the bench's: the bench measures, this explains. numba's OpenMP threads
wait passively, as in the node and the bench (:func:`tmrp_ros.process.threads.configure_threading`): with libgomp's
default they spin between parallel regions, and at #2 on two threads that spinning was 4 % of the profile.
"""

from __future__ import annotations

import argparse
import collections
import ctypes
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from typing import Any

from tmrp_ros.process.cli import ArgumentParser, comma_list

_OBJECTS: list[tuple[Any, bytes]] = []  # (numba code library, its object code)


def keep_jit_objects() -> None:
    """Keep the object code of every numba library compiled or loaded from now on (call before kernels load)."""
    from numba.core import codegen

    cls = codegen.JITCodeLibrary
    if getattr(cls, '_tmrp_profile_kept', False):
        return
    set_object = cls._set_compiled_object
    compiled_hook = cls._object_compiled_hook.__func__  # type: ignore[attr-defined]

    def _set(self: Any, value: bytes) -> None:
        _OBJECTS.append((self, bytes(value)))
        set_object(self, value)  # type: ignore[no-untyped-call]

    def _compiled(klass: Any, ll_module: Any, buf: bytes) -> None:
        library = getattr(ll_module, '_CPUCodeLibrary__library', None)  # set as __library in CPUCodeLibrary
        if library is not None:
            _OBJECTS.append((library, bytes(buf)))
        compiled_hook(klass, ll_module, buf)

    cls._set_compiled_object = _set  # type: ignore[method-assign]
    cls._object_compiled_hook = classmethod(_compiled)  # type: ignore[assignment,method-assign]
    cls._tmrp_profile_kept = True  # type: ignore[attr-defined]


def elf_functions(obj: bytes) -> list[tuple[str, int, int, int, bool]]:
    """(name, section index, offset in it, size, global) of each function symbol of an ELF64 little-endian object."""
    if obj[:4] != b'\x7fELF' or obj[4] != 2 or obj[5] != 1:
        return []
    (shoff,) = struct.unpack_from('<Q', obj, 0x28)
    shentsize, shnum = struct.unpack_from('<HH', obj, 0x3A)
    sections = [struct.unpack_from('<IIQQQQIIQQ', obj, shoff + k * shentsize) for k in range(shnum)]
    out = []
    for sh in sections:
        if sh[1] != 2:  # SHT_SYMTAB
            continue
        strtab = sections[sh[6]]
        for at in range(sh[4], sh[4] + sh[5], 24):
            st_name, st_info, _, st_shndx, st_value, st_size = struct.unpack_from('<IBBHQQ', obj, at)
            if st_info & 0xF != 2 or st_shndx == 0 or st_shndx >= 0xFF00:  # STT_FUNC, defined in a section
                continue
            start = strtab[4] + st_name
            name = obj[start : obj.index(b'\0', start)].decode('ascii', 'replace')
            out.append((name, st_shndx, st_value, st_size, st_info >> 4 in (1, 2)))
    return out


def jit_symbols() -> dict[int, tuple[int, str]]:
    """{address: (size, name)} of every function of the kept objects that the JIT engine placed."""
    placed: dict[int, tuple[int, str]] = {}
    for library, obj in _OBJECTS:
        engine = library._codegen._engine
        functions = elf_functions(obj)
        bases: dict[int, collections.Counter[int]] = collections.defaultdict(collections.Counter)
        for name, section, offset, _, is_global in functions:
            address = engine.get_function_address(name) if is_global else 0
            if address:
                bases[section][address - offset] += 1
        for name, section, offset, size, _ in functions:
            if bases[section] and size:
                placed[bases[section].most_common(1)[0][0] + offset] = (size, name)
    return placed


def write_perf_map(symbols: dict[int, tuple[int, str]], pid: int) -> str:
    """Write perf's map file for JIT code of process pid; returns its path."""
    path = f'/tmp/perf-{pid}.map'
    with open(path, 'w') as fh:
        for address in sorted(symbols):
            size, name = symbols[address]
            fh.write(f'{address:x} {size:x} {name}\n')
    return path


def readable(name: str) -> str:
    """A numba symbol as dotted Python names (_ZN8tmrp_ros4core...E... -> tmrp_ros.core...), others unchanged."""
    if not name.startswith('_ZN'):
        return name
    parts, at = [], 3
    while at < len(name) and name[at].isdigit():
        end = at
        while name[end].isdigit():
            end += 1
        length = int(name[at:end])
        parts.append(name[end : end + length].replace('_3c', '<').replace('_3e', '>'))
        at = end + length
    return '.'.join(parts) or name


def _frames(method: str, experiment: str, channels: list[str]) -> tuple[Any, list[int]]:
    """(step, count): step registers the next of four frames of the synthetic scene; count[0] counts the calls."""
    import numpy as np

    from tmrp_ros.bench.core import _registration
    from tmrp_ros.core.synthetic import render_frame

    interpolation = {name: 'nearest' if name == 'labels' else 'linear' for name in channels}
    reg = _registration(experiment, method, channel_interpolation=interpolation)
    frames = [render_frame(reg.source, t=0.25 * k) for k in range(4)]
    inputs = [(f.depth_mm, {name: np.ascontiguousarray(getattr(f, name)) for name in channels}) for f in frames]
    count = [0]

    def step() -> None:
        depth, chans = inputs[count[0] % 4]
        reg.register(depth, chans)
        count[0] += 1

    step()
    return step, count


def _annotate(data: str, symbols: dict[int, tuple[int, str]], part: str, lines: int) -> None:
    """The hottest instructions of the largest function whose readable name holds part."""
    matches = [(size, address) for address, (size, name) in symbols.items() if part in readable(name)]
    if not matches:
        print(f'--annotate: no function name holds {part!r}')
        return
    size, address = max(matches)
    ips = subprocess.run(
        ['perf', 'script', '-i', data, '-F', 'ip'], check=False, capture_output=True, text=True
    ).stdout.split()
    hits = collections.Counter(int(ip, 16) for ip in ips if address <= int(ip, 16) < address + size)
    total = sum(hits.values()) or 1
    with tempfile.NamedTemporaryFile(suffix='.bin') as fh:
        fh.write(ctypes.string_at(address, size))
        fh.flush()
        dis = subprocess.run(
            ['objdump', '-D', '-b', 'binary', '-mi386:x86-64', f'--adjust-vma={address:#x}', fh.name],
            check=False,
            capture_output=True,
            text=True,
        ).stdout
    text = {}
    for line in dis.splitlines():
        head, _, rest = line.partition(':')
        if rest and head.strip() and all(ch in '0123456789abcdef' for ch in head.strip()):
            text[int(head, 16)] = rest.split('\t')[-1].strip()
    print(f'\n{readable(symbols[address][1])}: {sum(hits.values())} of {len(ips)} samples; hottest instructions')
    for ip, n in hits.most_common(lines):
        print(f'{100.0 * n / total:5.1f} %  +{ip - address:#07x}  {text.get(ip, "?")}')


def main(argv: list[str] | None = None) -> int:
    """Profile one method and print perf's report by function."""
    keep_jit_objects()  # before anything can load a kernel
    from tmrp_ros.bench.core import EXPERIMENTS, METHODS, _positive_float, _positive_int

    parser = ArgumentParser(
        prog='python -m tmrp_ros.bench.profile',
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--method', choices=METHODS, default='zbuffer')
    parser.add_argument('--experiment', choices=tuple(EXPERIMENTS), default='1')
    parser.add_argument('--channels', type=comma_list(('ir', 'labels')), default=[], help='ir, labels or ir,labels')
    parser.add_argument('--threads', type=_positive_int, default=None, help='numba threads (default: all)')
    parser.add_argument('--seconds', type=_positive_float, default=6.0, help='recording time')
    parser.add_argument('--top', type=_positive_int, default=20, help='functions to print')
    parser.add_argument('--annotate', metavar='NAME', help='also the hottest instructions of this function')
    args = parser.parse_args(argv)
    if args.annotate and platform.machine().lower() not in ('x86_64', 'amd64'):
        parser.error(f'--annotate disassembles x86-64 code only, not {platform.machine()}')
    for tool in ('perf',) + (('objdump',) if args.annotate else ()):
        if shutil.which(tool) is None:
            parser.error(f'{tool} is not installed (linux-tools / binutils)')
    from tmrp_ros.process.threads import configure_threading

    threading_line = configure_threading()  # as every executable: passive OpenMP threads (libgomp spins otherwise)
    import numba

    if args.threads is not None:
        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    step, count = _frames(args.method, args.experiment, args.channels)
    symbols = jit_symbols()
    write_perf_map(symbols, os.getpid())
    data = os.path.join(tempfile.mkdtemp(prefix='tmrp_profile_'), 'perf.data')
    record = subprocess.Popen(
        ['perf', 'record', '-F', '2000', '-p', str(os.getpid()), '-o', data, '--', 'sleep', str(args.seconds)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.5)  # perf attaches
    first = count[0]
    start = time.perf_counter()
    while record.poll() is None:
        step()
    elapsed = time.perf_counter() - start
    if record.returncode != 0 or not os.path.exists(data):
        print(f'perf record failed: {(record.stderr.read() if record.stderr else "").strip()[-300:]}', file=sys.stderr)
        return 1
    frames = count[0] - first
    print(
        f'{args.method} at {args.experiment}, channels {",".join(args.channels) or "none"}, '
        f'{numba.get_num_threads()} threads: {frames} frames in {elapsed:.1f} s '
        f'({1000.0 * elapsed / max(frames, 1):.2f} ms a frame under the profiler); {len(symbols)} numba functions mapped'
        f'; {threading_line}'
    )
    report = subprocess.run(
        ['perf', 'report', '-i', data, '--no-children', '--sort', 'sym', '--stdio'],
        check=False,
        capture_output=True,
        text=True,
    ).stdout
    shown = 0
    for line in report.splitlines():
        if line.startswith('#') or '%' not in line or shown >= args.top:
            continue
        share, _, name = line.strip().partition(' ')
        print(f'{share:>8}  {readable(name.split("] ", 1)[-1].strip())[:140]}')
        shown += 1
    if args.annotate:
        _annotate(data, symbols, args.annotate, 30)
    return 0


if __name__ == '__main__':
    sys.exit(main())
