# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
``tmrp_bag register-many``: many bags registered on dask.distributed, from one laptop to a cluster.

Each input bag is one task; a task runs :func:`~tmrp_ros.bag.register.register_bag` on a worker with the same
parameters as ``register`` and one registration thread (numba on the worker's share of the cores), so the workers
of a machine do not oversubscribe it. Without ``--scheduler`` a ``LocalCluster`` of worker processes is started on
this machine (loopback only: one worker per core, one thread each); with it, the run joins that cluster, whose
workers must see the input and output paths (a shared file system).

Nothing is lost and nothing is done twice: ``register_bag`` writes under a hidden staging folder beside the output
and renames it into place when complete, so an output that exists is complete. A re-run skips complete outputs
(``--overwrite`` redoes them) and removes the staging folders a killed worker left behind. A bag that cannot be
registered (truncated, no camera_info) is reported with its reason and the others finish; a worker that dies
mid-bag loses only its staging folder, and the scheduler runs that bag again on another worker.

The run ends with a table per bag (status, frames in and out, dropped by reason, seconds) and the totals, also
written as ``register_many.json`` in the output folder.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tmrp_ros.bag.reader import BagError, UsageError

if TYPE_CHECKING:
    from collections.abc import Sequence

__all__ = ['BagResult', 'collect_inputs', 'local_cluster_shape', 'register_many', 'summary_table']

_BAG_SUFFIXES = ('.bag', '.mcap', '.db3')
SUMMARY_NAME = 'register_many.json'
_TOPIC = 'tmrp-register-many'


def _is_bag(path: Path) -> bool:
    if path.is_file():
        return path.suffix in _BAG_SUFFIXES
    return path.is_dir() and (path / 'metadata.yaml').is_file()


def collect_inputs(inputs: Sequence[str | Path]) -> list[Path]:
    """
    The bags named by the command line: bags, folders of bags, or text files listing them (one per line).

    A ROS 2 bag is a folder with metadata.yaml (or a lone .mcap / .db3 file), a ROS 1 bag a .bag file. Lines of a
    list are paths relative to the list's folder; blank lines and ``#`` comments are skipped. Each bag once, in order.

    Raises:
        UsageError: a path that is none of these, a folder or list with no bag.
    """
    found: list[Path] = []

    def add(path: Path, depth: int = 0) -> None:
        if _is_bag(path):
            found.append(path.resolve())
        elif path.is_dir():
            bags = [p for p in sorted(path.iterdir()) if not p.name.startswith('.') and _is_bag(p)]
            if not bags:
                msg = f'{path}: a folder with no bag in it'
                raise UsageError(msg)
            found.extend(p.resolve() for p in bags)
        elif path.is_file() and depth < 4:
            lines = [ln.strip() for ln in path.read_text(errors='replace').splitlines()]
            entries = [ln for ln in lines if ln and not ln.startswith('#')]
            if not entries:
                msg = f'{path}: neither a bag nor a list of bags'
                raise UsageError(msg)
            for entry in entries:
                p = Path(entry).expanduser()
                add(p if p.is_absolute() else path.parent / p, depth + 1)
        else:
            msg = f'{path}: no such bag, folder of bags or list of bags'
            raise UsageError(msg)

    for item in inputs:
        add(Path(item).expanduser())
    unique = list(dict.fromkeys(found))
    if not unique:
        msg = 'no input bag'
        raise UsageError(msg)
    return unique


def _output_names(bags: list[Path], out_dir: Path) -> list[Path]:
    names: dict[str, Path] = {}
    outs = []
    for bag in bags:
        name = bag.stem if bag.is_file() else bag.name
        if name in names:
            msg = f'two inputs would write {out_dir / name}: {names[name]} and {bag}; rename one'
            raise UsageError(msg)
        names[name] = bag
        outs.append(out_dir / name)
    return outs


@dataclasses.dataclass
class BagResult:
    """What happened to one bag."""

    bag: str
    output: str
    #: done, skipped (already complete), failed
    status: str
    frames_in: int = 0
    frames_out: int = 0
    dropped: dict[str, int] = dataclasses.field(default_factory=dict)
    seconds: float = 0.0
    reason: str = ''
    worker: str = ''


def _register_task(src: str, dst: str, options: dict[str, Any], numba_threads: int) -> dict[str, Any]:
    """One bag on a worker: register_bag with one registration thread; failures come back as a reason."""
    from tmrp_ros.process.memory import keep_large_allocations
    from tmrp_ros.process.threads import configure_threading

    configure_threading()  # before this worker's first kernel (a no-op when its threads have started or it is set)
    # the worker process moves image-sized buffers as the tmrp_bag command does: keep them in the heap. Measured, 8
    # bags x 60 frames at #1 on 2 workers: 9.4 s with this call, 11.7 s without, 13.3 s with the same thresholds as
    # glibc's MALLOC_*_THRESHOLD_ variables in the workers' environment instead
    keep_large_allocations()
    import numba

    numba.set_num_threads(max(1, min(numba_threads, int(getattr(numba.config, 'NUMBA_NUM_THREADS', 1)))))
    from distributed import get_worker

    from tmrp_ros.bag.register import register_bag
    from tmrp_ros.core import TmrpError

    worker = get_worker()
    name = Path(dst).name

    def report(frames: int) -> None:
        worker.log_event(_TOPIC, {'bag': name, 'frames': frames})

    result = BagResult(bag=src, output=dst, status='done', worker=str(worker.address))
    start = time.monotonic()
    if Path(dst).exists() and not options.get('overwrite'):
        # a rerun of a task whose worker died after completing the output (the rename is the last step)
        result.reason = 'completed by an earlier attempt'
        return dataclasses.asdict(result)
    try:
        summary = register_bag(Path(src), Path(dst), progress=report, registration_threads=1, **options)
    except (TmrpError, OSError) as err:
        result.status = 'failed'
        result.reason = f'{type(err).__name__}: {err}'
    else:
        result.frames_in = summary.frames_in
        result.frames_out = summary.frames_out
        result.dropped = dict(summary.dropped)
        report(summary.frames_out)
    result.seconds = time.monotonic() - start
    return dataclasses.asdict(result)


def _remove_partials(out_dir: Path, outputs: list[Path]) -> int:
    """Staging folders left beside the outputs by killed runs or workers (no task of this run is writing)."""
    removed = 0
    for out in outputs:
        for stale in out_dir.glob(f'.{out.name}.partial-*'):
            shutil.rmtree(stale, ignore_errors=True)
            removed += 1
    return removed


def local_cluster_shape(cores: int | None = None) -> tuple[int, int]:
    """(workers, numba threads per worker) for this machine: one single-threaded worker per core."""
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else (os.cpu_count() or 1)
    return max(1, cores), 1


def register_many(
    inputs: Sequence[str | Path],
    out_dir: Path,
    *,
    options: dict[str, Any],
    overwrite: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    retries: int = 1,
) -> list[BagResult]:
    """
    Register every input bag into ``out_dir/<bag name>`` on dask.distributed.

    Args:
        inputs: bags, folders of bags, text files listing bags.
        out_dir: the output folder (created); outputs are ROS 2 bag folders named after their inputs.
        options: keyword arguments of register_bag (values, topics, storage, output_transport, points, ...).
        overwrite: redo outputs that exist (otherwise they are complete and skipped).
        scheduler: the address of a running dask scheduler; None starts a LocalCluster here.
        workers: the LocalCluster's worker count (default: one per core).
        progress: print a progress bar across bags and frames on stderr.
        retries: how often a task that raised unexpectedly is run again (a dead worker's task is rescheduled by
            dask itself, up to ``distributed.scheduler.allowed-failures`` times).

    Returns:
        One BagResult per input, in input order (also written as out_dir/register_many.json).

    Raises:
        UsageError: bad inputs, an output folder that is a file, parameters that do not validate.
    """
    from tmrp_ros.ros.params import ParameterError, validate

    bags = collect_inputs(inputs)
    out_dir = out_dir.expanduser().resolve()
    if out_dir.exists() and not out_dir.is_dir():
        msg = f'--out-dir {out_dir} is a file'
        raise UsageError(msg)
    outputs = _output_names(bags, out_dir)
    try:
        validate(options.get('values', {}))  # a typo fails here, once, not on every worker
    except ParameterError as err:
        raise UsageError(str(err)) from None
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[int, BagResult] = {}
    todo = []
    for k, (bag, out) in enumerate(zip(bags, outputs, strict=True)):
        if out.exists() and not overwrite:
            results[k] = BagResult(bag=str(bag), output=str(out), status='skipped', reason='output complete')
        else:
            todo.append(k)
    _remove_partials(out_dir, outputs)
    t0 = time.monotonic()
    if todo:
        _run_on_dask(bags, outputs, todo, options, overwrite, scheduler, workers, progress, retries, results)
    _remove_partials(out_dir, outputs)
    ordered = [results[k] for k in range(len(bags))]
    _write_summary(out_dir, ordered, time.monotonic() - t0)
    return ordered


def _run_on_dask(
    bags: list[Path],
    outputs: list[Path],
    todo: list[int],
    options: dict[str, Any],
    overwrite: bool,
    scheduler: str | None,
    workers: int | None,
    progress: bool,
    retries: int,
    results: dict[int, BagResult],
) -> None:
    import logging

    from distributed import Client, LocalCluster, as_completed

    n_workers, numba_threads = local_cluster_shape()
    if workers is not None:
        n_workers = workers
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            host='127.0.0.1',
            dashboard_address=None,
            silence_logs=logging.ERROR,
            env=_worker_env(numba_threads),
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as err:
            msg = f'cannot reach the dask scheduler at {scheduler}: {err}'
            raise BagError(msg) from None
    try:
        link = getattr(client, 'dashboard_link', None)
        where = f'dask scheduler {client.scheduler.address}' + (
            f', dashboard {link}' if link and cluster is None else ''
        )
        print(f'tmrp_bag register-many: {len(todo)} bags on {where}', file=sys.stderr, flush=True)
        bar = _Bar(outputs, todo, enabled=progress)
        client.subscribe_topic(_TOPIC, bar.event)
        opts = {**options, 'overwrite': overwrite}
        futures = {
            client.submit(
                _register_task, str(bags[k]), str(outputs[k]), opts, numba_threads, key=f'tmrp-{outputs[k].name}-{k}',
                retries=retries, pure=False,
            ): k
            for k in todo
        }  # fmt: skip
        for future in as_completed(futures):
            k = futures[future]
            try:
                results[k] = BagResult(**future.result())
            except Exception as err:  # a task whose workers kept dying (KilledWorker), or a bug
                results[k] = BagResult(
                    bag=str(bags[k]), output=str(outputs[k]), status='failed', reason=f'{type(err).__name__}: {err}'
                )
            bar.finish(results[k])
        bar.close()
        client.unsubscribe_topic(_TOPIC)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _worker_env(numba_threads: int) -> dict[str, str]:
    """The LocalCluster workers' environment: numba's threads and libgomp's passive wait (unless the user set one)."""
    return {
        'NUMBA_NUM_THREADS': str(numba_threads),
        'OMP_WAIT_POLICY': os.environ.get('OMP_WAIT_POLICY', 'PASSIVE'),
    }


class _Bar:
    """One line on stderr: bags done of all, frames written across bags, rate."""

    def __init__(self, outputs: list[Path], todo: list[int], *, enabled: bool) -> None:
        self.names = {outputs[k].name for k in todo}
        self.frames: dict[str, int] = {}
        self.done = 0
        self.total = len(todo)
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.last = 0.0

    def event(self, event: Any) -> None:
        _, msg = event
        if isinstance(msg, dict) and msg.get('bag') in self.names:
            self.frames[msg['bag']] = int(msg['frames'])
            self._show()

    def finish(self, result: BagResult) -> None:
        self.done += 1
        self.frames[Path(result.output).name] = result.frames_out
        self._show(force=True)

    def _show(self, force: bool = False) -> None:
        now = time.monotonic()
        if not self.enabled or (not force and now - self.last < 0.5):
            return
        self.last = now
        frames = sum(self.frames.values())
        frac = self.done / max(1, self.total)
        bar = '#' * int(30 * frac)
        rate = frames / max(now - self.t0, 1e-9)
        print(
            f'\r[{bar:<30}] {self.done}/{self.total} bags, {frames} frames, {rate:5.1f} frames/s',
            end='',
            file=sys.stderr,
            flush=True,
        )

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr, flush=True)


def _write_summary(out_dir: Path, results: list[BagResult], seconds: float) -> None:
    totals = {
        'bags': len(results),
        'done': sum(r.status == 'done' for r in results),
        'skipped': sum(r.status == 'skipped' for r in results),
        'failed': sum(r.status == 'failed' for r in results),
        'frames_in': sum(r.frames_in for r in results),
        'frames_out': sum(r.frames_out for r in results),
        'seconds': round(seconds, 3),
    }
    doc = {'totals': totals, 'bags': [dataclasses.asdict(r) for r in results]}
    tmp = out_dir / f'.{SUMMARY_NAME}.tmp'
    tmp.write_text(json.dumps(doc, indent=2) + '\n')
    tmp.replace(out_dir / SUMMARY_NAME)


def summary_table(results: list[BagResult], seconds: float) -> str:
    """The per-bag table and the totals, for the terminal."""
    width = max([len(Path(r.output).name) for r in results] + [3])
    lines = [f'{"bag":<{width}}  {"status":<8} {"in":>6} {"out":>6} {"seconds":>8}  dropped / reason']
    for r in results:
        drops = ', '.join(f'{k} {v}' for k, v in sorted(r.dropped.items()))
        extra = r.reason if r.status != 'done' else drops
        lines.append(
            f'{Path(r.output).name:<{width}}  {r.status:<8} {r.frames_in:>6} {r.frames_out:>6} {r.seconds:>8.1f}  {extra}'
        )
    done = [r for r in results if r.status == 'done']
    frames = sum(r.frames_out for r in results)
    lines.append(
        f'{len(done)} registered, {sum(r.status == "skipped" for r in results)} skipped (complete), '
        f'{sum(r.status == "failed" for r in results)} failed; {frames} frames out in {seconds:.1f} s '
        f'({frames / max(seconds, 1e-9):.1f} frames/s)'
    )
    if not done and all(r.status == 'skipped' for r in results):
        lines.append('every output is complete: nothing to do (--overwrite redoes them)')
    return '\n'.join(lines)
