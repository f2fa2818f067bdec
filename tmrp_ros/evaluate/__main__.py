# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
``python -m tmrp_ros.evaluate``: the quality report a user reads before choosing a method.

Every method on the ray-cast scenes (known truth; :mod:`.scenes`, figures defined in :mod:`.metrics`) and on the
real recordings in ../shared/data (agreement with the Azure Kinect SDK-congruent method ``k4a`` and with the
footprint methods ``rs.align`` and ``splat``), written to a folder: report.md with the tables, PNG pictures (error
maps, band zooms, raw and registered side by side) and report.json with every figure.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from tmrp_ros.process.cli import ArgumentParser, comma_list
from tmrp_ros.process.threads import configure_threading

DEFAULT_DATA = Path(__file__).resolve().parents[3] / 'shared' / 'data'


def _parser() -> ArgumentParser:
    from tmrp_ros.evaluate.run import METHODS, SIZES
    from tmrp_ros.evaluate.scenes import SCENES

    p = ArgumentParser(prog='python -m tmrp_ros.evaluate', description=__doc__.split('\n\n')[1] if __doc__ else None)
    p.add_argument(
        '--out', type=Path, default=Path('evaluation'), help='folder for report.md, report.json and the PNGs'
    )
    p.add_argument('--size', choices=sorted(SIZES), default='paper',
                   help='camera pair: paper = 320x288 -> 1280x720 (default), small = 160x144 -> 640x360 (CI)')  # fmt: skip
    p.add_argument('--scenes', type=comma_list(tuple(SCENES)), default=list(SCENES), help='comma-separated scenes')
    p.add_argument('--methods', type=comma_list(METHODS), default=list(METHODS), help='comma-separated methods')
    p.add_argument('--data', type=Path, default=DEFAULT_DATA, help='folder with azure-kinect/ and realsense/')
    p.add_argument('--no-real', action='store_true', help='skip the real recordings')
    p.add_argument('--no-pictures', action='store_true', help='tables only')
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the evaluation and write the report; returns the exit status."""
    configure_threading()
    args = _parser().parse_args(argv)
    from tmrp_ros.evaluate import report
    from tmrp_ros.evaluate.run import SIZES, evaluate_real, evaluate_scenes

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    results, (source, target, _t) = evaluate_scenes(args.size, args.scenes, tuple(args.methods))
    real, notes = ([], ['real recordings skipped (--no-real)']) if args.no_real else evaluate_real(args.data)
    pictures: dict[str, list[str]] = {}
    if not args.no_pictures:
        for res in results:
            pictures[res.scene.name] = report.scene_pictures(res, out)
        for k, res_r in enumerate(real):
            pictures[res_r.name] = report.real_pictures(res_r, out, f'real{k}')
    (src_w, src_h), (dst_w, dst_h) = SIZES[args.size]
    lines = [
        '# tmrp_ros evaluation',
        '',
        f'Ray-cast scenes, a {src_w}x{src_h} depth camera into a {dst_w}x{dst_h} RGB camera (Azure-Kinect-like '
        'intrinsics and extrinsic, no lens distortion so that every peer runs). Figures (definitions in '
        '`tmrp_ros/evaluate/metrics.py`): *coverage* of measurable pixels outside the edge band; *wrong* (off by more '
        'than max(2 cm, 2 %)) and *false fill* (filled where the depth camera cannot see) as shares of all pixels '
        'outside the band; MAE and p99 over the right pixels; in the **edge band** (within 1.5 source pixels of a '
        'depth jump > 3 %, of an invalid sample or of the raster border, in the target image) the share of '
        'measurable pixels filled right and the share of filled pixels that are wrong or false fills.',
        '',
        *report.scene_table(results),
        '',
    ]
    if real:
        lines += [
            '## Real recordings',
            '',
            'No truth: agreement between methods (shares of all target pixels; "other surface": both valid, differ '
            'by more than max(2 cm, 2 %)).',
            '',
            *report.real_table(real),
            '',
        ]
    lines += [f'- {n}' for n in notes + [n for r in real for n in r.notes]]
    if pictures:
        lines += ['', '## Pictures', '']
        for key, files in pictures.items():
            lines += [f'### {key}', ''] + [f'![{f}]({f})' for f in files] + ['']
    lines += [f'Run: `python -m tmrp_ros.evaluate --size {args.size}` in {time.monotonic() - t0:.0f} s.', '']
    (out / 'report.md').write_text('\n'.join(lines))
    figures = {
        'size': args.size,
        'scenes': {res.scene.name: {m: vars(q) for m, q in res.quality.items()} for res in results},
        'real': {res_r.name: {f'{m} vs {ref}': vars(a) for (m, ref), a in res_r.agreement.items()} for res_r in real},
        'notes': notes,
    }
    (out / 'report.json').write_text(json.dumps(figures, indent=1))
    print('\n'.join(report.scene_table(results)))
    if real:
        print('\n'.join(report.real_table(real)))
    for n in notes:
        print(n)
    print(f'report: {out / "report.md"}')
    del source, target
    return 0


if __name__ == '__main__':
    sys.exit(main())
