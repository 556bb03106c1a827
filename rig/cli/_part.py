"""``rig part from-kicad``: a thin layer over :func:`rig.core.read_footprint` and :func:`rig.core.component_toml`."""

from __future__ import annotations

from pathlib import Path

from rig.core import (
    DEFAULT_LEAD_RULE,
    SpecError,
    UsageError,
    check_fits,
    component_toml,
    load_component,
    load_rig,
    read_footprint,
    write_bytes_atomic,
)

from ._common import path_arg, refuse_dataset_outputs

__all__ = ["cmd_part_from_kicad", "add_commands"]


def cmd_part_from_kicad(args) -> int:
    out = Path(args.out)
    refuse_dataset_outputs(out)
    if out.suffix != ".toml":
        raise UsageError(f"--out {out}: a component spec is a .toml file")
    if out.exists() and not args.force:
        raise UsageError(f"--out {out} exists; refusing to overwrite it (--force replaces it)")
    if args.lead_diameter_mm is not None and args.lead_diameter_mm <= 0:
        raise UsageError(f"--lead-diameter-mm must be positive, got {args.lead_diameter_mm:g}")
    part = read_footprint(
        args.footprint,
        name=out.stem,
        lead_rule=args.lead_from_drill or DEFAULT_LEAD_RULE,
        lead_diameter=args.lead_diameter_mm,
        pin_length_mm=args.pin_length_mm,
        body=args.body,
        body_height_mm=args.body_height_mm,
        origin=args.origin,
    )
    x0, y0 = part.origin_kicad_mm
    print(
        f"{part.footprint}: {len(part.spec.pins)} pins; origin at KiCad ({x0:g}, {y0:g}) mm; x = KiCad x, z = KiCad y"
    )
    for note in part.notes:
        print(f"  note: {note}")
    print(f"  {'pin':<6}{'x_mm':>10}{'z_mm':>10}{'diameter_mm':>13}   pad")
    for pin, pad in zip(part.spec.pins, part.pads):
        print(
            f"  {pin.name:<6}{pin.x_mm:10.4f}{pin.z_mm:10.4f}{pin.diameter_mm:13.4f}   "
            f"{pad['shape']} at ({pad['at_mm'][0]:g}, {pad['at_mm'][1]:g})"
        )
    b = part.spec.body
    print(
        f"  body: centre ({b.center_mm[0]:g}, {b.center_mm[1]:g}) mm, size {b.size_mm[0]:g} x {b.size_mm[1]:g} mm, "
        f"height {b.height_mm:g} mm"
    )
    path = write_bytes_atomic(out, component_toml(part).encode("utf-8"))
    spec = load_component(path)  # the file loads with the checks every spec gets
    rig = load_rig(args.rig)
    try:
        check_fits(spec, rig)
        print(f"  fits rig {rig.name}: every pin stays in the image at every shaft angle")
    except SpecError as exc:
        print(f"  does not fit rig {rig.name}: {exc.reason}")
    print(f"wrote {path}")
    return 0


def add_commands(sub) -> None:
    """Register ``rig part`` (its subcommand ``from-kicad``) on the ``rig`` parser's subparsers."""
    p = sub.add_parser("part", help="make a component spec from another tool's part (a KiCad footprint)")
    parts = p.add_subparsers(dest="part_command", required=True, metavar="SOURCE")
    p = parts.add_parser(
        "from-kicad",
        help="a component spec from a KiCad 6+ footprint's through-hole pads",
        description="Read a KiCad 6+ footprint (.kicad_mod): every numbered plated through-hole pad is a pin "
        "(x = KiCad x, z = KiCad y, no mirror), its lead diameter from the drill by a rule; the body box "
        "from the courtyard or fabrication outline. Writes a commented component TOML.",
    )
    p.add_argument("footprint", type=path_arg, help="the .kicad_mod file")
    p.add_argument("--out", type=path_arg, required=True, help="the component spec to write (NAME.toml; NAME names it)")
    lead = p.add_mutually_exclusive_group()
    lead.add_argument("--lead-diameter-mm", type=float, default=None, help="every lead's diameter, mm")
    lead.add_argument(
        "--lead-from-drill",
        default=None,
        metavar="RULE",
        help=f"minus:C (drill - C mm) or ratio:F (F x drill); default {DEFAULT_LEAD_RULE} (KLC F7.6)",
    )
    p.add_argument("--pin-length-mm", type=float, default=8.0, help="tip to root, mm (default 8)")
    p.add_argument(
        "--body",
        choices=("courtyard", "fab", "none"),
        default="courtyard",
        help="the outline whose bounding box is the body: F.CrtYd (default), F.Fab, or none (the pads' copper)",
    )
    p.add_argument("--body-height-mm", type=float, default=5.0, help="the body box's height, mm (default 5)")
    p.add_argument(
        "--origin",
        choices=("pins", "footprint"),
        default="pins",
        help="the gripper's axis: the centre of the pins' bounding box (default) or the footprint's origin",
    )
    p.add_argument("--rig", default="default", help="rig to check the part fits in the image (default default)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=cmd_part_from_kicad)
