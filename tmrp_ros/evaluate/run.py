# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
What the evaluation computes: every method on the ray-cast scenes (against truth) and on the real recordings.

Methods (labels in the report): ``zbuffer`` (edge completion, the default), ``zbuffer+rgb`` (with the RGB guide),
``zbuffer-mesh`` (edge completion off: the mesh as before), ``tmrp`` (the paper's method), ``k4a`` (the Azure Kinect
SDK's CPU algorithm), ``splat`` (depth_image_proc's register) and ``rs.align`` (librealsense, when pyrealsense2
imports; undistorted cameras only). The synthetic camera pair is the Azure-Kinect-like one of
:func:`tmrp_ros.core.synthetic.camera_pair` without lens distortion, so that every peer runs on it.
"""

from __future__ import annotations

import dataclasses
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from tmrp_ros.core import Registration, TmrpError
from tmrp_ros.core import synthetic as syn
from tmrp_ros.evaluate import metrics
from tmrp_ros.evaluate.scenes import SCENES, EvalScene

if TYPE_CHECKING:
    from pathlib import Path

    from numpy.typing import NDArray

    from tmrp_ros.core import CameraModel, RigidTransform

METHODS = ('zbuffer', 'zbuffer+rgb', 'zbuffer-mesh', 'tmrp', 'k4a', 'splat', 'rs.align')
SIZES: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    'small': ((160, 144), (640, 360)),
    'paper': ((320, 288), (1280, 720)),
}


@dataclasses.dataclass
class Registered:
    """One method's registered depth (float32 m, NaN empty) of one frame, or why it did not run."""

    method: str
    depth_m: NDArray[np.float32] | None
    note: str = ''
    ms: float = float('nan')


class Methods:
    """The methods, set up once per camera pair; ``run`` registers one frame with each."""

    def __init__(
        self, source: CameraModel, target: CameraModel, t: RigidTransform, methods: tuple[str, ...] = METHODS
    ) -> None:
        """Build each method's state (registrations, rs.align's software device when it is wanted and usable)."""
        self.source, self.target, self.t = source, target, t
        self.methods = methods
        self.regs: dict[str, Registration] = {}
        zbuffer = Registration(source, target, t) if {'zbuffer', 'zbuffer+rgb'} & set(methods) else None
        for m in methods:
            if m in ('zbuffer', 'zbuffer+rgb') and zbuffer is not None:  # one state: the guide is per frame
                self.regs[m] = zbuffer
            elif m == 'zbuffer-mesh':
                self.regs[m] = Registration(source, target, t, edge_completion=False)
            elif m in ('tmrp', 'k4a', 'splat'):
                self.regs[m] = Registration(source, target, t, m)  # type: ignore[arg-type]
        self.rs: Any = None
        self.rs_note = ''
        if 'rs.align' in methods:
            from tmrp_ros.bench import rs_align

            self.rs_note = rs_align.available() or ''
            if not self.rs_note and (source.is_distorted or target.is_distorted):
                self.rs_note = 'rs.align takes undistorted cameras only'
            if not self.rs_note:
                self.rs = rs_align.RsAlign(source, target, t)

    def run(self, depth_mm: NDArray[np.uint16], rgb: NDArray[np.uint8] | None) -> list[Registered]:
        """Every method on one frame (uint16 mm); zbuffer+rgb needs the target's RGB image."""
        out: list[Registered] = []
        for m in self.methods:
            if m == 'rs.align':
                if self.rs is None:
                    out.append(Registered(m, None, self.rs_note))
                    continue
                from tmrp_ros.bench.rs_align import depth_axis_to_target_z

                t0 = time.perf_counter()
                raw = self.rs.align(depth_mm)
                ms = (time.perf_counter() - t0) * 1e3
                axis_m = np.where(raw > 0, raw.astype(np.float32) * np.float32(0.001), np.float32(np.nan))
                out.append(Registered(m, depth_axis_to_target_z(axis_m, self.target, self.t), ms=ms))
                continue
            if m == 'zbuffer+rgb' and rgb is None:
                out.append(Registered(m, None, 'no RGB image'))
                continue
            t0 = time.perf_counter()
            res = self.regs[m].register(depth_mm, guide=rgb if m == 'zbuffer+rgb' else None)
            ms = (time.perf_counter() - t0) * 1e3
            d = res.depth
            out.append(Registered(m, np.where(d > 0, d.astype(np.float32) * np.float32(0.001), np.nan), ms=ms))
        return out

    def close(self) -> None:
        """Release rs.align's device."""
        if self.rs is not None:
            self.rs.close()


@dataclasses.dataclass
class SceneResult:
    """One ray-cast scene: its frame, truth, RGB, band, and each method's registration and figures."""

    scene: EvalScene
    frame: syn.SyntheticFrame
    rgb: NDArray[np.uint8]
    band: NDArray[np.bool_]
    meas: NDArray[np.bool_]
    registered: list[Registered]
    quality: dict[str, metrics.Quality]


def evaluate_scenes(size: str, scene_names: list[str], methods: tuple[str, ...]) -> tuple[list[SceneResult], Any]:
    """Every method on every named scene at ``size`` (see SIZES); returns the results and the camera pair."""
    src_size, dst_size = SIZES[size]
    source, target, t = syn.camera_pair(src_size, dst_size, distorted=False)
    runner = Methods(source, target, t, methods)
    results = []
    try:
        for name in scene_names:
            scene = SCENES[name]
            frame = syn.render_frame(source, target, t, scene=scene.caster)
            truth = frame.truth
            assert truth is not None
            rgb = scene.rgb(truth.material, truth.depth_m)
            band = metrics.band_of(source, target, t, frame.depth_m)
            meas = metrics.measurable(truth, src_size)
            registered = runner.run(frame.depth_mm, rgb)
            quality = {
                r.method: metrics.quality(r.depth_m, truth, band, meas) for r in registered if r.depth_m is not None
            }
            results.append(SceneResult(scene, frame, rgb, band, meas, registered, quality))
    finally:
        runner.close()
    return results, (source, target, t)


@dataclasses.dataclass
class RealResult:
    """One real recording's frame: the raw images, each method's registration, agreement with the references."""

    name: str
    depth_raw_mm: NDArray[np.uint16]
    rgb: NDArray[np.uint8] | None
    registered: list[Registered]
    agreement: dict[tuple[str, str], metrics.Agreement]
    notes: list[str]


def _agreements(registered: list[Registered], refs: tuple[str, ...]) -> dict[tuple[str, str], metrics.Agreement]:
    got = {r.method: r.depth_m for r in registered if r.depth_m is not None}
    out = {}
    for ref in refs:
        if ref not in got:
            continue
        for m, d in got.items():
            if m != ref and d is not None and got[ref] is not None:
                out[(m, ref)] = metrics.agreement(d, got[ref])
    return out


def evaluate_real(data_dir: Path) -> tuple[list[RealResult], list[str]]:
    """The Azure Kinect and RealSense recordings under data_dir (skipped with a note where absent or unreadable)."""
    results: list[RealResult] = []
    notes: list[str] = []
    k4a_mkv = data_dir / 'azure-kinect' / 'recording.mkv'
    if k4a_mkv.exists():
        try:
            from tmrp_ros.tools.k4a import read_recording as read_k4a

            rec = read_k4a(k4a_mkv)
            cal = rec.calibration()
            frame = rec.frames[0]
            assert frame.depth is not None
            rgb = None if frame.color is None else np.ascontiguousarray(frame.color[..., ::-1])
            wanted: tuple[str, ...] = ('zbuffer', 'zbuffer+rgb', 'zbuffer-mesh', 'tmrp', 'k4a', 'splat')
            runner = Methods(cal.depth_camera, cal.color_camera, cal.depth_to_color, wanted)
            runner.regs['k4a'] = cal.registration('k4a')  # the SDK's own calibration numbers
            registered = runner.run(frame.depth, rgb)
            results.append(
                RealResult(
                    f'Azure Kinect ({rec.depth_mode} -> {rec.color_resolution})',
                    frame.depth,
                    rgb,
                    registered,
                    _agreements(registered, ('k4a', 'splat')),
                    [],
                )
            )
        except ImportError as err:
            notes.append(f'Azure Kinect recording skipped: {err} (pip install av)')
        except TmrpError as err:
            notes.append(f'Azure Kinect recording skipped: {err}')
    else:
        notes.append(f'Azure Kinect recording skipped: {k4a_mkv} not found')
    rs_bag = data_dir / 'realsense' / 'single_depth_color_640x480.bag'
    if rs_bag.exists():
        try:
            from tmrp_ros.bag.realsense import read_recording as read_rs

            rs_rec = read_rs(rs_bag)
            stamp, raw = rs_rec.depth[0]
            rgb = min(rs_rec.colour, key=lambda c: abs(c[0] - stamp))[1] if rs_rec.colour else None
            wanted = ('zbuffer', 'zbuffer+rgb', 'zbuffer-mesh', 'tmrp', 'k4a', 'splat', 'rs.align')
            runner = Methods(rs_rec.source, rs_rec.target, rs_rec.T_target_source, wanted)
            try:
                registered = runner.run(raw, rgb)
            finally:
                runner.close()
            extra = [r.note for r in registered if r.note]
            results.append(
                RealResult(
                    'RealSense D435 (640x480 -> 640x480)',
                    raw,
                    rgb,
                    registered,
                    _agreements(registered, ('rs.align', 'splat')),
                    extra,
                )
            )
        except ImportError as err:
            notes.append(f'RealSense recording skipped: {err} (pip install rosbags)')
        except TmrpError as err:
            notes.append(f'RealSense recording skipped: {err}')
    else:
        notes.append(f'RealSense recording skipped: {rs_bag} not found')
    return results, notes
