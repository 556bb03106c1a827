"""``rig import``: a thin layer over :func:`rig.data.import_images`."""

from __future__ import annotations

import json

from rig.core import UsageError, load_component, load_rig, software_versions
from rig.data import import_images
from rig.sim import commanded_angles

from ._common import add_spec_arguments, path_arg

__all__ = ["cmd_import", "add_commands"]


def _window(text: str | None):
    if text is None:
        return None
    try:
        window = [int(v) for v in text.split(",")]
    except ValueError:
        window = []
    if len(window) != 4:
        raise UsageError(f"--window-px {text!r}: expected x0,y0,width,height in whole pixels")
    return window


def cmd_import(args) -> int:
    component, rig = load_component(args.component), load_rig(args.rig)
    angles = commanded_angles(args.angles, component, rig)
    manifest = import_images(
        args.images,
        component,
        rig,
        angles,
        args.out,
        window_px=_window(args.window_px),
        pattern=args.pattern,
        software=software_versions(),
        force=args.force,
    )
    m = json.loads(manifest.read_text())
    x0, y0, w, h = m["image"]["window_px"]
    print(
        f"wrote {manifest.parent} ({len(m['views'])} trials x {len(angles)} views of {w}x{h} px at ({x0}, {y0}), "
        f"{m['image']['bit_depth']}-bit; no truth: it can be estimated and reported, not scored)"
    )
    return 0


def add_commands(sub) -> None:
    """Register ``rig import`` on the ``rig`` parser's subparsers."""
    p = sub.add_parser(
        "import",
        help="make a dataset (no truth) from a folder of camera images",
        description="Check a folder of 8/12/16-bit mono PNG or TIFF camera images (one folder per part, "
        "or a file-name pattern) against the rig's sensor and the window, and write a dataset: "
        "manifest.json, the images as 16-bit PNGs with SHA-256 checksums, no truth.json. rig estimate "
        "and rig report then work on it; nothing is scored.",
    )
    p.add_argument("images", type=path_arg, metavar="IMAGES_DIR", help="folder of one folder per part, or of images")
    add_spec_arguments(p)
    p.add_argument(
        "--angles",
        required=True,
        help="the commanded shaft angle of each view, deg, in view order: 0,45,90 (or paper for k*45 deg)",
    )
    p.add_argument("--out", type=path_arg, required=True, help="the dataset folder to write (new or empty)")
    p.add_argument(
        "--window-px",
        default=None,
        metavar="X0,Y0,W,H",
        help="where the images sit on the sensor, px (default the whole sensor of the rig)",
    )
    p.add_argument(
        "--pattern",
        default=None,
        help="file names in a flat IMAGES_DIR, {trial} and {view} standing for numbers: part{trial}_view{view}.tif",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a dataset in --out: removes only the rig's own files there, as rig render --force",
    )
    p.set_defaults(func=cmd_import)
