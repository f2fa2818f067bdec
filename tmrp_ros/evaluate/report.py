# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The evaluation's report: a Markdown file with the tables and PNG pictures (error maps, band zooms, side by side)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from tmrp_ros.evaluate import metrics

if TYPE_CHECKING:
    from pathlib import Path

    from numpy.typing import NDArray

    from tmrp_ros.evaluate.run import RealResult, SceneResult

#: Error map colours (BGR): right (grey by depth), wrong surface, false fill, missed (measurable, empty), empty.
WRONG = (40, 40, 230)
FALSE = (220, 60, 220)
MISSED = (220, 120, 30)
PICTURE_METHODS = ('zbuffer-mesh', 'zbuffer', 'zbuffer+rgb', 'k4a', 'rs.align')


#: Pictures wider than this are scaled down (the report stays a few MB).
MAX_WIDTH_PX = 1920


def write_picture(out_dir: Path, stem: str, img: NDArray[Any], *, photo: bool = False, nearest: bool = False) -> str:
    """Write img (BGR) as stem.png, or stem.jpg (quality 88) for photographs, at most MAX_WIDTH_PX wide."""
    if img.shape[1] > MAX_WIDTH_PX:
        h = round(img.shape[0] * MAX_WIDTH_PX / img.shape[1])
        img = cv2.resize(img, (MAX_WIDTH_PX, h), interpolation=cv2.INTER_NEAREST if nearest else cv2.INTER_AREA)
    name = f'{stem}.jpg' if photo else f'{stem}.png'
    params = [cv2.IMWRITE_JPEG_QUALITY, 88] if photo else [cv2.IMWRITE_PNG_COMPRESSION, 9]
    cv2.imwrite(str(out_dir / name), img, params)
    return name


def colourise(depth_m: NDArray[np.floating], lo: float, hi: float) -> NDArray[Any]:
    """(H, W, 3) BGR: depth through a turbo colour map between lo and hi metres, black where empty."""
    d = np.asarray(depth_m, np.float64)
    scaled = np.clip((np.nan_to_num(d, nan=hi) - lo) / max(hi - lo, 1e-6) * 255.0, 0, 255).astype(np.uint8)
    out = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    out[~np.isfinite(d)] = 0
    return out


def error_map(depth_m: NDArray[np.floating], res: SceneResult) -> NDArray[Any]:
    """(H, W, 3) BGR: right pixels grey by depth, wrong red, false fills magenta, missed blue, band outlined."""
    truth = res.frame.truth
    assert truth is not None
    d = np.asarray(depth_m, np.float64)
    filled = np.isfinite(d)
    with np.errstate(invalid='ignore'):
        right = (
            filled
            & res.meas
            & (np.abs(d - truth.depth_m) <= np.maximum(metrics.TOL_ABS_M, metrics.TOL_REL * truth.depth_m))
        )
    grey = np.clip(255 - np.nan_to_num(truth.depth_m, nan=0.0) * 50.0, 60, 230).astype(np.uint8)
    out = np.zeros((*d.shape, 3), np.uint8)
    out[right] = np.stack([grey] * 3, axis=-1)[right]
    out[filled & res.meas & ~right] = WRONG
    out[filled & ~res.meas] = FALSE
    out[~filled & res.meas] = MISSED
    edge = res.band & ~cv2.erode(res.band.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    out[edge & ~filled & ~res.meas] = (70, 70, 70)
    return out


def _label(img: NDArray[Any], text: str) -> NDArray[Any]:
    out: NDArray[Any] = np.array(img, copy=True)
    scale = max(0.4, img.shape[1] / 900.0)
    cv2.putText(out, text, (6, int(22 * scale) + 4), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 2, cv2.LINE_AA)
    return out


def _zoom_window(res: SceneResult, size: int) -> tuple[int, int]:
    """Top-left corner of the size x size crop with the most band pixels where methods disagree with the truth."""
    weight = cv2.boxFilter(res.band.astype(np.float32), -1, (size, size), normalize=False)
    h, w = res.band.shape
    half = size // 2
    weight[:half, :] = weight[-half:, :] = 0
    weight[:, :half] = weight[:, -half:] = 0
    y, x = np.unravel_index(int(np.argmax(weight)), weight.shape)
    return max(0, min(h - size, int(y) - half)), max(0, min(w - size, int(x) - half))


def scene_pictures(res: SceneResult, out_dir: Path) -> list[str]:
    """Write the scene's pictures; returns their file names."""
    truth = res.frame.truth
    assert truth is not None
    name = res.scene.name
    got = {r.method: r.depth_m for r in res.registered if r.depth_m is not None}
    finite = truth.depth_m[np.isfinite(truth.depth_m)]
    lo, hi = float(np.percentile(finite, 1)), float(np.percentile(finite, 99))
    files = []
    # side by side: raw source depth (scaled to the target's height), registered over the RGB, guided, truth
    h, w = truth.depth_m.shape
    raw = colourise(res.frame.depth_m, lo, hi)
    raw = cv2.resize(raw, (int(raw.shape[1] * h / raw.shape[0]), h), interpolation=cv2.INTER_NEAREST)
    rgb_bgr = np.ascontiguousarray(res.rgb[..., ::-1])
    panels = [_label(raw, 'raw depth (source)'), _label(rgb_bgr, 'RGB (target)')]
    for m in ('zbuffer', 'zbuffer+rgb'):
        if m in got:
            over = colourise(got[m], lo, hi)
            blend = np.where(np.isfinite(got[m])[..., None], (0.75 * over + 0.25 * rgb_bgr).astype(np.uint8), rgb_bgr)
            panels.append(_label(blend, f'{m} over RGB'))
    files.append(write_picture(out_dir, f'{name}_side_by_side', np.hstack(panels), photo=True))
    # error maps of the methods, one row
    maps = [_label(error_map(got[m], res), m) for m in PICTURE_METHODS if m in got]
    files.append(write_picture(out_dir, f'{name}_errors', np.vstack([np.hstack(maps[i : i + 2]) if i + 1 < len(maps) else
                                                     np.hstack([maps[i], np.zeros_like(maps[i])])
                                                     for i in range(0, len(maps), 2)])))  # fmt: skip
    # a band zoom: nearest-upscaled crops of the error maps and the truth
    size = max(32, w // 10)
    y0, x0 = _zoom_window(res, size)

    def zoom(img: NDArray[Any]) -> NDArray[Any]:
        crop = img[y0 : y0 + size, x0 : x0 + size]
        return np.asarray(cv2.resize(crop, (4 * size, 4 * size), interpolation=cv2.INTER_NEAREST), np.uint8)

    crops = [_label(zoom(colourise(truth.depth_m, lo, hi)), 'truth')]
    crops += [_label(zoom(error_map(got[m], res)), m) for m in PICTURE_METHODS if m in got]
    files.append(write_picture(out_dir, f'{name}_band_zoom', np.hstack(crops), nearest=True))
    return files


def real_pictures(res: RealResult, out_dir: Path, stem: str) -> list[str]:
    """Raw depth, RGB and each registration over the RGB, side by side."""
    got = {r.method: r.depth_m for r in res.registered if r.depth_m is not None}
    raw_m = np.where(res.depth_raw_mm > 0, res.depth_raw_mm * 0.001, np.nan)
    finite = raw_m[np.isfinite(raw_m)]
    lo, hi = float(np.percentile(finite, 1)), float(np.percentile(finite, 99))
    any_d = next(iter(got.values()))
    h, w = any_d.shape
    raw = colourise(raw_m, lo, hi)
    raw = cv2.resize(raw, (int(raw.shape[1] * h / raw.shape[0]), h), interpolation=cv2.INTER_NEAREST)
    rgb_bgr = np.zeros((h, w, 3), np.uint8) if res.rgb is None else np.ascontiguousarray(res.rgb[..., ::-1])
    panels = [_label(raw, 'raw depth'), _label(rgb_bgr, 'RGB')]
    dim = (rgb_bgr // 3).astype(np.uint8)
    for m in ('zbuffer', 'zbuffer+rgb', 'k4a', 'rs.align'):
        if m in got:
            over = colourise(got[m], lo, hi)
            panels.append(_label(np.where(np.isfinite(got[m])[..., None], over, dim).astype(np.uint8), m))
    rows = [np.hstack(panels[i : i + 3]) for i in range(0, len(panels) - len(panels) % 3, 3)]
    if len(panels) % 3:
        rest = panels[len(panels) - len(panels) % 3 :]
        rest += [np.zeros_like(panels[1])] * (3 - len(rest))
        rows.append(np.hstack(rest))
    widths = {r.shape[1] for r in rows}
    width = max(widths)
    rows = [
        np.hstack([r, np.zeros((r.shape[0], width - r.shape[1], 3), np.uint8)]) if r.shape[1] < width else r
        for r in rows
    ]
    return [write_picture(out_dir, f'{stem}_side_by_side', np.vstack(rows), photo=True)]


def pct(x: float) -> str:
    """A share as a percentage with two decimals."""
    return f'{100.0 * x:.2f}'


def scene_table(results: list[SceneResult]) -> list[str]:
    """The Markdown table: one row per (scene, method)."""
    lines = [
        '| scene | method | coverage % | wrong % | false fill % | MAE mm | p99 mm | band right % | band wrong % | ms |',
        '|---|---|---:|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for res in results:
        for r in res.registered:
            if r.depth_m is None:
                lines.append(f'| {res.scene.name} | {r.method} | {r.note} | | | | | | | |')
                continue
            q = res.quality[r.method]
            lines.append(
                f'| {res.scene.name} | {r.method} | {pct(q.coverage)} | {pct(q.wrong)} | {pct(q.false_fill)} | '
                f'{q.mae_mm:.2f} | {q.p99_mm:.1f} | {pct(q.band_right)} | {pct(q.band_wrong)} | {r.ms:.1f} |'
            )
    return lines


def real_table(results: list[RealResult]) -> list[str]:
    """The Markdown table of agreement between methods on the real recordings."""
    lines = [
        '| recording | method | reference | both valid % | only method % | only reference % | median mm | p95 mm | '
        'other surface % |',
        '|---|---|---|---:|---:|---:|---:|---:|---:|',
    ]
    for res in results:
        for (m, ref), a in res.agreement.items():
            lines.append(
                f'| {res.name} | {m} | {ref} | {pct(a.both)} | {pct(a.only_a)} | {pct(a.only_b)} | '
                f'{a.median_mm:.2f} | {a.p95_mm:.1f} | {pct(a.differ)} |'
            )
    return lines
