# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The two helpers of ``tmrp_bag register``: registration on two threads, and a writer thread."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from tmrp_ros.bag.reader import BagError
from tmrp_ros.core import Registration

if TYPE_CHECKING:
    from tmrp_ros.core import CameraModel

__all__ = ['Registrar', 'Sink']


class Registrar:
    """
    Registers frames on two threads, one core each (numba releases the GIL), in submission order of the futures.

    Each thread keeps its own Registration per calibration (their buffers are per object), so two frames are
    registered at once while the writer thread encodes and stores earlier ones.
    """

    def __init__(self, workers: int = 2) -> None:
        """A pool of ``workers`` threads, each running numba on one thread (one under the workqueue layer)."""
        import concurrent.futures
        import threading

        import numba

        from tmrp_ros.process.threads import concurrent_launches_safe

        if not concurrent_launches_safe():  # numba's workqueue layer: one registration thread only
            workers = 1
        self._local = threading.local()
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=workers, thread_name_prefix='tmrp_bag_register', initializer=lambda: numba.set_num_threads(1)
        )

    def _register(self, source: CameraModel, target: CameraModel, settings: Any, depth: Any, chans: Any) -> Any:
        key = (source, target, settings.extrinsic, tuple(sorted(map(str, settings.registration_options.items()))))
        cache = getattr(self._local, 'regs', None)
        if cache is None or cache[0] != key:
            cache = (key, Registration(source, target, settings.extrinsic, **settings.registration_options))
            self._local.regs = cache
        return cache[1].register(depth, chans)

    def submit(self, source: CameraModel, target: CameraModel, settings: Any, depth: Any, chans: Any) -> Any:
        """A future of the RegistrationResult."""
        return self._pool.submit(self._register, source, target, settings, depth, chans)

    def close(self) -> None:
        """Wait for the workers."""
        self._pool.shutdown(wait=True)


class Sink:
    """
    Serializes and writes on a thread of its own.

    Registration (numba, both cores, GIL released) then overlaps with CDR encoding and storage writes. Jobs run in
    submission order; the first failure is raised by close() (or by the next submit).
    """

    def __init__(self) -> None:
        """Start the writer thread."""
        import queue
        import threading

        self._jobs: queue.Queue[Any] = queue.Queue(maxsize=3)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name='tmrp_bag_writer', daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is None or getattr(job, 'sync', False):
                try:
                    job()
                except BaseException as err:
                    self._error = err

    def call(self, fn: Any) -> Any:
        """Run fn on the writer thread and return its result (SQLite objects live on the thread that made them)."""
        import threading

        done = threading.Event()
        box: dict[str, Any] = {}

        def job() -> None:
            try:
                box['value'] = fn()
            except BaseException as err:
                box['error'] = err
            finally:
                done.set()

        job.sync = True  # type: ignore[attr-defined]
        self._jobs.put(job)
        done.wait()
        if 'error' in box:
            raise box['error']
        return box['value']

    def submit(self, job: Any) -> None:
        """Queue a job (blocks while three are waiting)."""
        if self._error is not None:
            self._raise()
        self._jobs.put(job)

    def _raise(self) -> None:
        err = self._error
        msg = f'writing the output failed: {type(err).__name__}: {err}'
        raise BagError(msg) from err

    def close(self) -> None:
        """Finish every queued job; raise the first failure."""
        self._jobs.put(None)
        self._thread.join()
        if self._error is not None:
            self._raise()
