# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Ray-cast scenes for the evaluation: what a registration gets wrong at silhouettes, with exact truth.

Each scene is a :class:`~tmrp_ros.core.synthetic.Caster` in the depth camera's optical frame (metres) with a colour
per material (RGB, uint8) for the RGB guide; ``objects`` is :class:`tmrp_ros.core.synthetic.Scene` (board with a
hole, sphere, pole, a patch that returns nothing). ``person``: a person-like figure (head, torso, arms, legs) in front
of a wall. ``workbench``: a table with boxes, a cylinder and thin cables (about one source pixel wide) in front of a
wall. ``grazing``: a floor and a wall seen at grazing angles and a step between two parallel planes.
``same_colour`` scenes paint every material alike: the colour cannot tell foreground from background there.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from tmrp_ros.core.synthetic import NOTHING, Caster, Scene

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ['SCENES', 'EvalScene', 'scene_by_name']


class _Hits:
    """The nearest hit so far of N rays, and its material."""

    def __init__(self, origin: NDArray[np.float64], dirs: NDArray[np.float64]) -> None:
        self.origin = origin
        self.dirs = dirs
        self.best = np.full(dirs.shape[0], np.inf)
        self.mat = np.full(dirs.shape[0], NOTHING, np.int8)

    def keep(self, s: NDArray[np.float64], mat: int, where: NDArray[np.bool_] | None = None) -> None:
        ok = (s > 1e-9) & (s < self.best)
        if where is not None:
            ok &= where
        self.best[ok] = s[ok]
        self.mat[ok] = mat

    def point(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.origin + np.where(np.isfinite(s), s, 0.0)[:, None] * self.dirs

    def plane(self, normal: tuple[float, float, float], through: tuple[float, float, float]) -> NDArray[np.float64]:
        n = np.asarray(normal, float)
        n /= np.linalg.norm(n)
        den = self.dirs @ n
        with np.errstate(divide='ignore', invalid='ignore'):
            s = ((np.asarray(through) - self.origin) @ n) / den
        return np.where(np.isfinite(s), s, np.inf)

    def ellipsoid(self, centre: tuple[float, float, float], axes: tuple[float, float, float]) -> NDArray[np.float64]:
        a = np.asarray(axes, float)
        o = (self.origin - np.asarray(centre)) / a
        d = self.dirs / a
        qa = np.einsum('ij,ij->i', d, d)
        qb = 2.0 * (d @ o)
        qc = o @ o - 1.0
        disc = qb * qb - 4 * qa * qc
        return np.where(disc >= 0, (-qb - np.sqrt(np.maximum(disc, 0))) / (2 * qa), np.inf)

    def cylinder(
        self, axis: int, centre: tuple[float, float, float], radius: float, extent: tuple[float, float]
    ) -> NDArray[np.float64]:
        """A cylinder along coordinate ``axis`` through ``centre``, its axis coordinate within ``extent``."""
        o = self.origin - np.asarray(centre)
        others = [k for k in range(3) if k != axis]
        d0, d1 = self.dirs[:, others[0]], self.dirs[:, others[1]]
        qa = d0 * d0 + d1 * d1
        qb = 2.0 * (d0 * o[others[0]] + d1 * o[others[1]])
        qc = o[others[0]] ** 2 + o[others[1]] ** 2 - radius * radius
        disc = qb * qb - 4 * qa * qc
        with np.errstate(divide='ignore', invalid='ignore'):
            s = np.where(disc >= 0, (-qb - np.sqrt(np.maximum(disc, 0))) / (2 * qa), np.inf)
        along = self.origin[axis] + np.where(np.isfinite(s), s, 0) * self.dirs[:, axis]
        return np.where((along >= extent[0]) & (along <= extent[1]), s, np.inf)

    def box(self, lo: tuple[float, float, float], hi: tuple[float, float, float]) -> NDArray[np.float64]:
        with np.errstate(divide='ignore', invalid='ignore'):
            t1 = (np.asarray(lo) - self.origin) / self.dirs
            t2 = (np.asarray(hi) - self.origin) / self.dirs
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        return np.where((tmax >= tmin) & (tmax > 0), tmin, np.inf)


@dataclasses.dataclass(frozen=True)
class _Person:
    def cast(
        self, origin: NDArray[np.float64], dirs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        h = _Hits(origin, dirs)
        h.keep(h.plane((0.05, 0.0, -1.0), (0.0, 0.0, 2.9)), 1)  # wall
        h.keep(h.plane((0.0, -1.0, 0.0), (0.0, 0.95, 0.0)), 3)  # floor
        h.keep(h.ellipsoid((0.0, -0.55, 1.55), (0.1, 0.12, 0.11)), 4)  # head
        h.keep(h.ellipsoid((0.0, -0.1, 1.6), (0.2, 0.33, 0.12)), 5)  # torso
        for x in (-0.26, 0.27):
            h.keep(h.cylinder(1, (x, 0.0, 1.58), 0.04, (-0.35, 0.2)), 6)  # arms
        for x in (-0.09, 0.1):
            h.keep(h.cylinder(1, (x, 0.0, 1.62), 0.07, (0.2, 0.95)), 7)  # legs
        return h.best, h.mat


@dataclasses.dataclass(frozen=True)
class _Workbench:
    def cast(
        self, origin: NDArray[np.float64], dirs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        h = _Hits(origin, dirs)
        h.keep(h.plane((0.0, 0.0, -1.0), (0.0, 0.0, 2.4)), 1)  # wall
        h.keep(h.box((-0.7, 0.3, 0.9), (0.7, 0.34, 1.9)), 3)  # table top
        h.keep(h.box((-0.45, 0.05, 1.2), (-0.2, 0.3, 1.45)), 4)  # box
        h.keep(h.box((0.1, -0.12, 1.35), (0.3, 0.3, 1.5)), 5)  # tall box
        h.keep(h.box((-0.1, 0.2, 1.05), (0.05, 0.3, 1.15)), 6)  # small block
        h.keep(h.cylinder(1, (0.45, 0.0, 1.3), 0.06, (0.08, 0.3)), 7)  # cylinder part
        # cables: horizontal and vertical, radius 3 mm (about one source pixel at 1.2 m for 320x288)
        h.keep(h.cylinder(0, (0.0, -0.25, 1.2), 0.003, (-0.6, 0.6)), 8)
        h.keep(h.cylinder(1, (-0.55, 0.0, 1.25), 0.003, (-0.6, 0.3)), 8)
        return h.best, h.mat


@dataclasses.dataclass(frozen=True)
class _Grazing:
    def cast(
        self, origin: NDArray[np.float64], dirs: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        h = _Hits(origin, dirs)
        h.keep(h.plane((0.0, -0.05, -1.0), (0.0, 0.0, 4.0)), 1)  # far wall
        h.keep(h.plane((0.0, -1.0, -0.02), (0.0, 0.35, 0.0)), 3)  # floor seen at a grazing angle
        # a wall strip nearly along the view direction (about 80 degrees from the camera axis)
        ang = math.radians(80.0)
        n = (math.cos(ang), 0.0, -math.sin(ang))
        s = h.plane(n, (-0.35, 0.0, 1.5))
        p = h.point(s)
        h.keep(s, 4, (p[:, 1] > -0.5) & (p[:, 1] < 0.3) & (p[:, 2] < 3.5))
        # a step: two parallel planes, the near one ending in a straight edge
        s = h.plane((0.3, 0.0, -1.0), (0.2, 0.0, 1.8))
        p = h.point(s)
        h.keep(s, 5, (p[:, 0] > 0.05) & (p[:, 1] > -0.5) & (p[:, 1] < 0.2))
        s = h.plane((0.3, 0.0, -1.0), (0.2, 0.0, 2.1))
        p = h.point(s)
        h.keep(s, 6, (p[:, 0] > -0.1) & (p[:, 1] > -0.5) & (p[:, 1] < 0.2))
        return h.best, h.mat


@dataclasses.dataclass(frozen=True)
class EvalScene:
    """A named scene: its caster and the RGB colour of each material (index = material id)."""

    name: str
    caster: Caster
    colours: NDArray[np.uint8]

    def rgb(self, material: NDArray[np.int8], depth_m: NDArray[np.float64]) -> NDArray[np.uint8]:
        """(Ht, Wt, 3) uint8: the target camera's picture, each material's colour shaded a little by distance."""
        base = self.colours[np.clip(material, 0, len(self.colours) - 1)].astype(np.float64)
        shade = np.where(np.isfinite(depth_m), 1.0 - 0.05 * np.nan_to_num(depth_m, nan=0.0), 0.0)
        rng = np.random.default_rng(7)
        noise = rng.normal(0.0, 2.0, base.shape)
        return np.clip(base * shade[..., None] + noise, 0, 255).astype(np.uint8)


def _palette(*colours: tuple[int, int, int]) -> NDArray[np.uint8]:
    return np.array([(0, 0, 0), *colours], np.uint8)


#: material 2 is unused outside ``objects``, where it is the patch that returns no depth (synthetic.NO_RETURN)
_DISTINCT = _palette((200, 190, 170), (20, 20, 20), (60, 120, 60), (230, 180, 150), (40, 70, 160), (200, 60, 50),
                     (90, 90, 90), (240, 220, 40))  # fmt: skip


def _same(n: int) -> NDArray[np.uint8]:
    return _palette(*([(128, 128, 128)] * n))


SCENES: dict[str, EvalScene] = {
    'objects': EvalScene('objects', Scene(0.7), _DISTINCT),
    'person': EvalScene('person', _Person(), _DISTINCT),
    'workbench': EvalScene('workbench', _Workbench(), _DISTINCT),
    'grazing': EvalScene('grazing', _Grazing(), _DISTINCT),
    'person_same_colour': EvalScene('person_same_colour', _Person(), _same(8)),
    'workbench_same_colour': EvalScene('workbench_same_colour', _Workbench(), _same(8)),
}


def scene_by_name(name: str) -> EvalScene:
    """The scene called ``name`` (one of SCENES)."""
    return SCENES[name]
