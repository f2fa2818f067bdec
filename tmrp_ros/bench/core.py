# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Core benchmark: per-frame time and peak memory of each registration method at the paper's experiment sizes.

``python -m tmrp_ros.bench`` runs every (experiment, method) in a fresh child process, so that each peak RSS is
that method's own; each child also times OpenCV's ``cv2.registerDepth`` (a plain splat) on the same input, in the
same process, and prints the ratio, and librealsense's ``rs.align`` (pyrealsense2 through ``software_device``, an
optional extra: the column says so when it is missing) on the same scene with cameras it can represent (no lens
distortion; it writes the depth camera's Z), interleaved frame by frame with this method on those same cameras, so
the ratio is like for like. ``--quality`` adds the fill and error figures of each method on the ray-cast
ground truth of experiment #1. Kernels are compiled once (numba cache) and warmed before timing. Beside the wall-clock
medians, ``cpu ms`` is the median CPU time of a frame, all threads together (steadier than wall time on a busy host,
and against it, how much of the second core the frame used).

``--load`` measures what a shared robot computer does to each method: in each child, the quiet 1-thread time, the
quiet time on every core, and the time on every core while an unrelated CPU-bound process (a spinning Python
interpreter) occupies one core, all in the same process, the three phases alternating in rounds, with the ratio
loaded / quiet 1-thread. ``--rate HZ`` starts the method's frames at that rate instead of back to back, as a live
camera delivers them: the process idles between frames, and on a virtual machine that costs the first parallel
regions after each idle stretch their second core (the README's *Threading* has the figures). ``--threading``
picks the threading set-up to compare: ``passive`` (what every executable uses, :mod:`tmrp_ros.process.threads`),
``spin`` (libgomp's default: no wait policy, idle threads spin a while), ``active`` (spin for ever), ``workqueue``
or ``tbb`` (when installed).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tmrp_ros.process.cli import ArgumentParser, comma_list
from tmrp_ros.process.memory import keep_large_allocations

if TYPE_CHECKING:
    from tmrp_ros.process.pinning import FramePinning

EXPERIMENTS: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    '1': ((320, 288), (2560, 1440)),
    '2': ((640, 576), (4096, 3072)),
    'k4a': ((640, 576), (1280, 720)),  # a real Azure Kinect's calibration, NFOV_UNBINNED -> 720P
    'd435': ((848, 480), (1280, 720)),  # a RealSense D435's default depth and colour sizes (synthetic scene)
}
METHODS = ('zbuffer', 'tmrp', 'splat', 'k4a')
THREADING = ('passive', 'spin', 'active', 'workqueue', 'tbb')
K4A_CALIBRATION = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'azure-kinect' / 'calibration.json'


def _setup(experiment: str) -> tuple[Any, Any, Any, Any]:
    """(source, target, T_target_source, k4a calibration or None) of an experiment."""
    from tmrp_ros.core.synthetic import camera_pair

    if experiment == 'k4a':
        from tmrp_ros.core.k4a import K4aCalibration

        cal = K4aCalibration.from_json(K4A_CALIBRATION.read_text(), 'NFOV_UNBINNED', '720P')
        return cal.depth_camera, cal.color_camera, cal.depth_to_color, cal
    src_size, dst_size = EXPERIMENTS[experiment]
    source, target, t = camera_pair(src_size, dst_size)
    return source, target, t, None


def _registration(experiment: str, method: str, **options: Any) -> Any:
    """The experiment's Registration with method and options (the real calibration for k4a)."""
    from tmrp_ros.core import Registration

    source, target, t, cal = _setup(experiment)
    if cal is not None:
        return cal.registration(method, **options)
    return Registration(source, target, t, method, **options)  # type: ignore[arg-type]


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def frame_times(
    reg: Any,
    depth_frames: list[Any],
    frames: int,
    cpu: list[float] | None = None,
    period_s: float = 0.0,
    pinning: FramePinning | None = None,
) -> list[float]:
    """
    Seconds per ``reg.register`` call over ``frames`` calls cycling through depth_frames (after one untimed).

    With ``cpu``, also the CPU seconds of each call (this process, all its threads: ``time.process_time``) appended
    to it. CPU time is what the frame cost the machine: on a noisy host it moves less than wall time, and against
    wall time it shows how well the threads were used and how long idle threads spun. With ``period_s`` > 0 the calls
    start period_s apart, as a camera's frames arrive (the process idles between them; a call that overruns its
    period starts the next at once); 0 runs them back to back. With ``pinning`` (a process.pinning.FramePinning) each
    call runs pinned, as the node's frames do.
    """
    reg.register(depth_frames[0])
    times = []
    start = time.perf_counter()
    for k in range(frames):
        if period_s > 0.0:
            time.sleep(max(0.0, start + k * period_s - time.perf_counter()))
        c0 = time.process_time()
        t0 = time.perf_counter()
        with pinning.frame() if pinning is not None else contextlib.nullcontext():
            reg.register(depth_frames[k % len(depth_frames)])
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return times


def _set_up_threading(threading: str) -> None:
    """Before numba's threading layer starts: the executables' default, or a set-up to compare with it."""
    from tmrp_ros.process.threads import configure_threading

    if threading in {'workqueue', 'tbb'}:
        os.environ['NUMBA_THREADING_LAYER'] = threading
        import numba

        numba.config.THREADING_LAYER = threading  # type: ignore[attr-defined]
    if threading == 'spin':
        os.environ.pop('OMP_WAIT_POLICY', None)  # libgomp's own default
        return
    configure_threading('ACTIVE' if threading == 'active' else 'PASSIVE')


class BusyCore:
    """
    An unrelated CPU-bound process (a spinning interpreter) pinned to the last core, paused until ``busy(True)``.

    A context manager: the process is started on entry and killed on exit; SIGSTOP / SIGCONT switch the load off and
    on, so that quiet and loaded phases can alternate within one run (the host's own busy phases then hit both).
    """

    def __init__(self) -> None:
        """Nothing runs until the block is entered."""
        self.cpu = max(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else 0
        self._proc: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> BusyCore:
        code = (
            f'import os\nif hasattr(os, "sched_setaffinity"): os.sched_setaffinity(0, {{{self.cpu}}})\nwhile True: pass'
        )
        self._proc = subprocess.Popen([sys.executable, '-c', code])
        self.busy(False)
        return self

    def busy(self, on: bool) -> None:
        """Let the spinning process run (on) or stop it (off)."""
        assert self._proc is not None
        self._proc.send_signal(signal.SIGCONT if on else signal.SIGSTOP)
        if on:
            time.sleep(0.05)  # running before the first timed frame

    def __exit__(self, *exc: object) -> None:
        assert self._proc is not None
        self._proc.kill()
        self._proc.wait()


def _load_times(
    reg: Any,
    depth_frames: list[Any],
    frames: int,
    rounds: int = 5,
    period_s: float = 0.0,
    pinning: FramePinning | None = None,
) -> dict[str, Any]:
    """
    Median ms on 1 thread quiet, on every thread quiet, and on every thread with one core busy.

    The three phases alternate in rounds (frames / rounds frames each), so that a busy stretch of the host itself
    falls on all three alike; period_s and pinning as frame_times.
    """
    import numba

    threads = numba.get_num_threads()
    per = max(2, frames // rounds)
    one: list[float] = []
    every: list[float] = []
    loaded: list[float] = []
    with BusyCore() as load:
        for _ in range(rounds):
            numba.set_num_threads(1)
            one += frame_times(reg, depth_frames, per, period_s=period_s, pinning=pinning)
            numba.set_num_threads(threads)
            every += frame_times(reg, depth_frames, per, period_s=period_s, pinning=pinning)
            load.busy(True)
            loaded += frame_times(reg, depth_frames, per, period_s=period_s, pinning=pinning)
            load.busy(False)
    return {
        'quiet1_ms': 1000 * statistics.median(one),
        'quiet_ms': 1000 * statistics.median(every),
        'loaded_ms': 1000 * statistics.median(loaded),
        'threads': threads,
    }


def _child(
    experiment: str, method: str, frames: int, load: bool, rate_hz: float | None = None, pin: bool = False
) -> dict[str, Any]:
    """
    Time one method (and cv2.registerDepth, or the load figures) in this process; returns the figures.

    rate_hz: the method's frames start at that rate (see frame_times), in the load phases too; None: back to back.
    pin: the method's frames run pinned as the node's (process.pinning). cv2 and rs.align are always timed back to
    back, unpinned.
    """
    import cv2
    import numpy as np

    from tmrp_ros.core import Registration, warm_up
    from tmrp_ros.core.synthetic import render_frame

    warm_up((method,))
    source, target, t, cal = _setup(experiment)  # k4a: the real Azure Kinect calibration, NFOV_UNBINNED -> 720P
    depth_frames = [render_frame(source, t=0.25 * k).depth_mm for k in range(4)]
    rss_before = _rss_mib()
    reg = cal.registration(method) if cal is not None else Registration(source, target, t, method)  # type: ignore[arg-type]
    period_s = 1.0 / rate_hz if rate_hz else 0.0
    pinning = None
    if pin:
        from tmrp_ros.process.pinning import FramePinning

        pinning = FramePinning()
        pinning.prepare()  # with every thread (the --load phases run one thread too)
    if load:
        figures = _load_times(reg, depth_frames, frames, period_s=period_s, pinning=pinning)
        return {'experiment': experiment, 'method': method, **figures}
    cpu_times: list[float] = []
    times = frame_times(reg, depth_frames, frames, cpu_times, period_s, pinning)
    rss_peak = _rss_mib()
    rt = t.matrix.astype(np.float32)
    cv_times = []
    for k in range(max(3, frames // 4)):
        t0 = time.perf_counter()
        cv2.registerDepth(
            source.K.astype(np.float32),
            target.K.astype(np.float32),
            np.asarray(target.D, np.float32),
            rt,
            depth_frames[k % 4],
            (target.width, target.height),
        )
        cv_times.append(time.perf_counter() - t0)
    rs_figures = _rs_align_times(experiment, method, frames)
    return {
        **rs_figures,
        'experiment': experiment,
        'method': method,
        'median_ms': 1000 * statistics.median(times),
        'min_ms': 1000 * min(times),
        'cpu_ms': 1000 * statistics.median(cpu_times),
        'cv2_median_ms': 1000 * statistics.median(cv_times),
        'rss_before_mib': rss_before,
        'rss_peak_mib': rss_peak,
        'threads': __import__('numba').get_num_threads(),
    }


def _rs_align_times(experiment: str, method: str, frames: int) -> dict[str, Any]:
    """rs.align and this method on the experiment's scene without lens distortion, alternating frame by frame."""
    from tmrp_ros.bench.rs_align import RsAlign, available
    from tmrp_ros.core import Registration
    from tmrp_ros.core.synthetic import camera_pair, render_frame

    reason = available()
    if reason is not None:
        return {'rs_note': 'pyrealsense2 not installed'}
    src_size, dst_size = EXPERIMENTS[experiment]
    source, target, t = camera_pair(src_size, dst_size, distorted=False)
    depth_frames = [render_frame(source, t=0.25 * k).depth_mm for k in range(4)]
    reg = Registration(source, target, t, method)  # type: ignore[arg-type]
    align = RsAlign(source, target, t)
    try:
        reg.register(depth_frames[0])
        align.align(depth_frames[0])
        ours, theirs = [], []
        for k in range(frames):
            depth = depth_frames[k % 4]
            t0 = time.perf_counter()
            reg.register(depth)
            t1 = time.perf_counter()
            align.align(depth)
            t2 = time.perf_counter()
            ours.append(t1 - t0)
            theirs.append(t2 - t1)
    finally:
        align.close()
    return {'rs_ms': 1000 * statistics.median(theirs), 'ours_undistorted_ms': 1000 * statistics.median(ours)}


def _quality() -> list[dict[str, Any]]:
    """Fill and error of each method against the ray-cast truth of experiment #1."""
    import numpy as np

    from tmrp_ros.core import Registration
    from tmrp_ros.core.synthetic import camera_pair, render_frame

    src_size, dst_size = EXPERIMENTS['1']
    source, target, t = camera_pair(src_size, dst_size)
    frame = render_frame(source, target, t, t=0.7)
    assert frame.truth is not None
    truth = frame.truth
    rows = []
    for method in METHODS:
        depth = Registration(source, target, t, method).register(frame.depth_m).depth  # type: ignore[arg-type]
        filled = np.isfinite(depth)
        meas = truth.measurable
        wrong = filled & meas & (np.abs(depth - truth.depth_m) > 0.02 * truth.depth_m)
        rows.append(
            {
                'method': method,
                'filled_pct': 100.0 * (filled & meas).sum() / meas.sum(),
                'wrong_pct': 100.0 * wrong.sum() / max(1, filled.sum()),
                'leak_pct': 100.0 * (filled & ~meas).sum() / max(1, filled.sum()),
                'shadow_filled_pct': 100.0 * (filled & truth.occluded).sum() / max(1, truth.occluded.sum()),
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table."""
    parser = ArgumentParser(
        prog='python -m tmrp_ros.bench', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        '--experiments',
        type=comma_list(tuple(EXPERIMENTS)),
        default=list(EXPERIMENTS),
        help=(
            'comma-separated: 1 (320x288->2560x1440), 2 (640x576->4096x3072), k4a (640x576->1280x720), '
            'd435 (848x480->1280x720)'
        ),
    )
    parser.add_argument('--methods', type=comma_list(METHODS), default=list(METHODS), help=', '.join(METHODS))
    parser.add_argument('--frames', type=_positive_int, default=30, help='timed frames per method (and per phase)')
    parser.add_argument('--quality', action='store_true', help='also print fill/error on the ray-cast truth')
    parser.add_argument('--load', action='store_true', help='quiet 1 thread, quiet, and one core busy (see above)')
    parser.add_argument('--threading', choices=THREADING, default='passive', help='threading set-up (see above)')
    parser.add_argument(
        '--rate',
        type=_positive_float,
        default=None,
        metavar='HZ',
        help="start the method's frames at this rate, as a camera's arrive (default: back to back; see above)",
    )
    parser.add_argument(
        '--pin-threads', action='store_true', help="pin each of the method's frames as the node does (pin_threads)"
    )
    parser.add_argument('--child', nargs=2, metavar=('EXPERIMENT', 'METHOD'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _set_up_threading(args.threading)
        keep_large_allocations()  # as every executable: image-sized buffers stay in the heap (process.memory)
        print(json.dumps(_child(args.child[0], args.child[1], args.frames, args.load, args.rate, args.pin_threads)))
        return 0
    from tmrp_ros.process.threads import configure_threading

    print(
        f'tmrp_ros core bench: {os.cpu_count()} CPUs, medians over {args.frames} frames, each method in its own '
        f'process (peak RSS is that process), threading {args.threading}, image-sized buffers kept in the heap'
        + ('' if args.load else ', cv2.registerDepth timed in the same process')
        + (f"; the method's frames paced at {args.rate:g} Hz (idle between them)" if args.rate else '')
        + ('; pinned per frame as the node pins them' if args.pin_threads else '')
    )
    if not args.load:
        print(
            "rs.align (librealsense, one thread) and 'undist ms' (this method) alternate frame by frame on the same "
            'scene with undistorted cameras (rs.align ignores the lens models used here) and count its depth-axis Z; '
            "'cpu ms': the median CPU time of a frame, all threads together"
        )
    if args.load:
        print('load: one core taken by an unrelated spinning process; x1 = loaded / quiet 1-thread (goal <= 1.25)')
        header = (
            f'{"exp":>3} {"size":>22} {"method":>8} {"1 thr ms":>9} {"quiet ms":>9} {"loaded ms":>10} {"x1":>6} '
            f'{"quiet x":>7}'
        )
    else:
        header = (
            f'{"exp":>3} {"size":>22} {"method":>8} {"median ms":>10} {"min ms":>8} {"cpu ms":>7} {"cv2 ms":>8} '
            f'{"x faster":>8} {"RSS MiB":>8} {"(base)":>7} {"undist ms":>9} {"rs.align":>8} {"ours/rs":>7}'
        )
    print(header)
    for exp in args.experiments:
        if exp == 'k4a' and not K4A_CALIBRATION.exists():
            print(f'  (experiment k4a skipped: {K4A_CALIBRATION} not found)')
            continue
        (sw, sh), (tw, th) = EXPERIMENTS[exp]
        for method in args.methods:
            cmd = [sys.executable, '-m', 'tmrp_ros.bench.core', '--frames', str(args.frames), '--child', exp, method]
            cmd += ['--threading', args.threading] + (['--load'] if args.load else [])
            cmd += ['--rate', repr(args.rate)] if args.rate else []
            cmd += ['--pin-threads'] if args.pin_threads else []
            out = subprocess.run(cmd, check=False, capture_output=True, text=True)
            if out.returncode != 0:
                last = (out.stderr.strip().splitlines() or ['no output'])[-1]
                print(f'{exp:>3} {method:>8}: the benchmark child failed (status {out.returncode}): {last}')
                continue
            r = json.loads(out.stdout.strip().splitlines()[-1])
            size = f'{sw}x{sh}->{tw}x{th}'
            if args.load:
                print(
                    f'{exp:>3} {size:>22} {method:>8} {r["quiet1_ms"]:9.2f} {r["quiet_ms"]:9.2f} '
                    f'{r["loaded_ms"]:10.2f} {r["loaded_ms"] / r["quiet1_ms"]:6.2f} '
                    f'{r["quiet1_ms"] / r["quiet_ms"]:7.2f}',
                    flush=True,
                )
                continue
            if 'rs_ms' in r:
                rs = f' {r["ours_undistorted_ms"]:9.2f} {r["rs_ms"]:8.2f} {r["ours_undistorted_ms"] / r["rs_ms"]:7.2f}'
            else:
                rs = f'  ({r.get("rs_note", "no rs.align")})'
            print(
                f'{exp:>3} {size:>22} {method:>8} {r["median_ms"]:10.2f} {r["min_ms"]:8.2f} {r["cpu_ms"]:7.2f} '
                f'{r["cv2_median_ms"]:8.1f} {r["cv2_median_ms"] / r["median_ms"]:8.1f} '
                f'{r["rss_peak_mib"]:8.0f} {r["rss_before_mib"]:7.0f}' + rs,
                flush=True,
            )
    if args.quality:
        configure_threading()
        print('\nquality at #1 on the ray-cast truth (wrong: |dz| > 2 %; leak: filled where the source cannot see)')
        print(f'{"method":>8} {"filled %":>9} {"wrong %":>8} {"leak %":>7} {"shadows filled %":>17}')
        for q in _quality():
            print(
                f'{q["method"]:>8} {q["filled_pct"]:9.2f} {q["wrong_pct"]:8.3f} {q["leak_pct"]:7.3f} '
                f'{q["shadow_filled_pct"]:17.2f}'
            )
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        msg = f'{text!r} is not a positive integer'
        raise argparse.ArgumentTypeError(msg)
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not (0.0 < value < float('inf')):
        msg = f'{text!r} is not a positive number'
        raise argparse.ArgumentTypeError(msg)
    return value


if __name__ == '__main__':
    sys.exit(main())
