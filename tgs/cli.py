"""``tgs_interp [options] tgsfile``: compatible with Paul Bourke's tool, plus a few options of our own.

The CLI only parses options and calls :func:`tgs.interp.tgs_interp`; errors
print as ``file:line: what was expected`` and exit with status 2.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from .errors import TgsError
from .interp import InterpOptions, plan_interp, write_interp
from .script import read_script
from .state import state_warnings

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tgs_interp",
        description="Tween a Terragen Classic keyframe script and write the scripts a cluster renders: "
                    "stereo pairs, cube faces for domes, split per frame, eye or face.",
        epilog="Lengths (-s, -z, --zero-parallax) are in the script's terrain units. "
               "Render: Terragen.exe -hide -exit -w world.tgw -t terrain.ter -s script.tgs N",
    )
    p.add_argument("tgsfile", help="the keyframe script (every FRend is a keyframe)")
    p.add_argument("-n", type=int, default=1, metavar="N", dest="tweens",
                   help="tween frames between keyframes (default: 1)")
    p.add_argument("-c", type=int, choices=(5, 6), default=None, metavar="5|6", dest="cube",
                   help="cube views: 5 or 6 faces (zoom 1, render square images) (default: off)")
    p.add_argument("-s", type=float, default=None, metavar="E", dest="eye_separation",
                   help="stereo pairs with eye separation E (default: off)")
    p.add_argument("-p", type=float, default=0.0, metavar="DEG", dest="pitch_offset",
                   help="pitch offset in degrees; positive pitches the rig's nose down, for tilted domes (default: 0)")
    p.add_argument("-f", type=int, choices=(0, 1, 2, 6), default=0, metavar="0|1|2|6", dest="split",
                   help="split: 0 one file, 1 one per frame and view, 2 one per eye, 6 one per cube face (default: 0)")
    p.add_argument("-z", type=float, default=0.0, metavar="DZ", dest="height",
                   help="add DZ to the camera height (default: 0)")
    p.add_argument("-o", default=".", metavar="DIR", dest="outdir",
                   help="output directory (default: .); the names never collide with the input's "
                        "(-f 0 writes <stem>.interp.tgs)")
    p.add_argument("--width", type=int, default=None, metavar="W",
                   help="final stereo image width in pixels, for render-wider-then-crop (with --zero-parallax)")
    p.add_argument("--zero-parallax", type=float, default=None, metavar="F", dest="zero_parallax",
                   help="zero-parallax distance for stereo widening (with --width)")
    p.add_argument("--interp", choices=("spline", "linear"), default="spline",
                   help="tween positions along a Catmull-Rom spline (default) or straight lines")
    p.add_argument("--constant-speed", action="store_true", dest="constant_speed",
                   help="move at constant speed along the path (only the end keyframes stay on their frames)")
    p.add_argument("--spacing", type=float, default=30.0, metavar="M",
                   help="metres per terrain unit, for the sidecar's positions (default: 30)")
    p.add_argument("--image-prefix", default="", metavar="PREFIX", dest="image_prefix",
                   help="put PREFIX before every InitAnim image name (e.g. a directory)")
    p.add_argument("--force-tween", action="store_true", dest="force_tween",
                   help="tween a script whose frames are the cube views of one place (a skybox script), which is "
                        "refused otherwise: the in-between views belong to no face")
    p.add_argument("-q", "--quiet", action="store_true", help="print no summary")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tgs_interp`` console script; returns (and exits with) the status."""
    args = build_parser().parse_args(argv)
    opts = InterpOptions(tweens=args.tweens, cube=args.cube, eye_separation=args.eye_separation,
                         pitch_offset=args.pitch_offset, split=args.split, height=args.height, width=args.width,
                         zero_parallax=args.zero_parallax, interp=args.interp,
                         constant_speed=args.constant_speed, spacing=args.spacing, image_prefix=args.image_prefix,
                         force_tween=args.force_tween)
    try:
        script = read_script(args.tgsfile)
        for w in list(script.warnings) + state_warnings(script):
            print(f"{w}  (warning)", file=sys.stderr)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = plan_interp(script, opts)
        for w in caught:
            print(f"{w.message}  (warning)", file=sys.stderr)
        paths = write_interp(result, args.outdir)
    except TgsError as e:
        print(f"tgs_interp: {e}" if e.file is None else str(e), file=sys.stderr)
        sys.exit(2)
    if not args.quiet:
        n_frames = len({im.frame for im in result.images})
        print(f"{len(result.images)} images over {n_frames} frames in {len(result.scripts)} script(s), "
              f"sidecar {Path(paths[-1]).name}, in {args.outdir}")
        im = result.images[0]
        if im.render_width is not None:
            print(f"render each eye {im.render_width} pixels wide, then crop to {args.width} (see the sidecar)")
        if opts.cube:
            print("render the cube faces as square images")
    return 0


if __name__ == "__main__":  # pragma: no cover
    main()
