"""A component spec from a KiCad 6+ footprint (``.kicad_mod``): pins from its through-hole pads.

**Frames.** A footprint is drawn in KiCad's top view of the board: x to the right, y *down* the
screen, mm, the part's body on the board's top side and its leads going down through it.  The rig
holds a part body up with its pins hanging down (+Y up along the pins, docs/conventions.md), which
is the part as it would be lowered onto the board, seen from above.  Looking down from +Y, the
component frame's +x is to the right and its +z is *down* the screen (X = Y × Z), so

    x_mm = x_kicad − x0,        z_mm = y_kicad − y0

with no mirror, (x0, y0) the origin chosen (the centre of the pins' bounding box, or the
footprint's own origin).  At commanded angle 0 the camera sits on the part's −z side, so it looks
at the footprint's top edge (smallest KiCad y) and sees KiCad's +x to the right in the image.

**Pins.** Every plated through-hole pad with a number is a pin, at the pad's centre; its lead
diameter comes from the pad's drill by a stated rule (default ``minus:0.2``: the finished hole is
the lead's maximum diameter plus 0.2 mm, KiCad's library convention KLC F7.6 after IPC-2222
class 2) or is given.  An oval drill (a slot) gives its smaller width: the rig's pins are round.
Not pins, each left out with a note: non-plated holes (mounting holes, locating pegs), plated
pads without a number or numbered ``MP`` (mechanical mounting pads), and SMD or connect pads.

**Body.** The box is the bounding box of the graphics on the courtyard (``F.CrtYd``) or
fabrication (``F.Fab``) layer; arcs and circles count with their true extremes.  A footprint
states no height, so the box's height is given (default 5 mm); ``none`` takes no outline from
the footprint and stands a box on the pads' copper instead, since a spec needs a body.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from kiutils.footprint import Footprint
from kiutils.items.fpitems import FpArc, FpCircle, FpLine, FpPoly, FpRect
from pydantic import ValidationError

from ._errors import SpecError
from ._specs import ComponentSpec, validation_reason

__all__ = [
    "DEFAULT_LEAD_RULE",
    "BODY_SOURCES",
    "FootprintPart",
    "lead_diameter_mm",
    "read_footprint",
    "component_toml",
]

DEFAULT_LEAD_RULE = "minus:0.2"  # KLC F7.6: hole = maximum lead diameter + 0.2 mm


BODY_SOURCES = {"courtyard": "F.CrtYd", "fab": "F.Fab", "none": None}


_MOUNTING_NUMBERS = ("", "MP")  # KiCad's numbers for mechanical pads (KLC: mounting pads are "MP")


@dataclass(frozen=True)
class FootprintPart:
    """A footprint read as a component: the spec, where each pin came from, what was left out.

    Attributes
    ----------
    spec : ComponentSpec
        The validated component (pins and body in the component frame, mm).
    source : pathlib.Path
        The footprint file.
    footprint : str
        The footprint's name in the file.
    origin_kicad_mm : (float, float)
        (x0, y0): the KiCad point that is the component frame's origin, mm.
    pads : list of dict
        Per pin, in the spec's order: ``number``, ``at_mm`` (KiCad x, y), ``shape``, ``drill_mm``
        (the drill's width, or (x, y) of a slot).
    notes : list of str
        One line per pad left out and per choice the file did not make (the lead rule, the body).
    """

    spec: ComponentSpec
    source: Path
    footprint: str
    origin_kicad_mm: tuple[float, float]
    pads: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def lead_diameter_mm(drill_mm: float, rule: str = DEFAULT_LEAD_RULE) -> float:
    """A lead's diameter from its hole's: ``minus:C`` is drill − C mm, ``ratio:F`` is F × drill.

    Parameters
    ----------
    drill_mm : float
        The finished hole's diameter (a slot's smaller width), mm.
    rule : str, optional
        ``minus:C`` (C mm, >= 0) or ``ratio:F`` (0 < F <= 1); default ``minus:0.2`` (KiCad's
        library convention KLC F7.6: the hole is the maximum lead diameter plus 0.2 mm).

    Returns
    -------
    float
        The lead's diameter, mm, rounded to 1e-9 mm (the decimal the file meant).

    Raises
    ------
    ValueError
        A rule that does not parse, or a diameter that is not positive.

    Examples
    --------
    >>> from rig.core import lead_diameter_mm
    >>> lead_diameter_mm(1.0), lead_diameter_mm(0.8, "ratio:0.75"), lead_diameter_mm(1.0, "minus:0.25")
    (0.8, 0.6, 0.75)
    """
    m = re.fullmatch(r"(minus|ratio):([0-9]*\.?[0-9]+)", rule.strip())
    if m is None:
        raise ValueError(f"lead rule {rule!r}: expected minus:C (drill - C mm) or ratio:F (F x drill)")
    kind, value = m.group(1), float(m.group(2))
    if kind == "ratio" and not 0 < value <= 1:
        raise ValueError(f"lead rule {rule!r}: the ratio must be in (0, 1]")
    lead = drill_mm - value if kind == "minus" else drill_mm * value
    if lead <= 0:
        raise ValueError(f"lead rule {rule!r} leaves no lead in a {drill_mm:g} mm hole")
    return round(lead, 9)


def _arc_extent(a: tuple, m: tuple, b: tuple) -> list[tuple[float, float]]:
    """The points that bound an arc through start a, mid m and end b: its ends and every axis
    extreme of its circle that lies on it."""
    (ax, ay), (mx, my), (bx, by) = a, m, b
    d = 2 * (ax * (my - by) + mx * (by - ay) + bx * (ay - my))
    if abs(d) < 1e-12:  # collinear: a straight segment
        return [a, m, b]
    ux = ((ax**2 + ay**2) * (my - by) + (mx**2 + my**2) * (by - ay) + (bx**2 + by**2) * (ay - my)) / d
    uy = ((ax**2 + ay**2) * (bx - mx) + (mx**2 + my**2) * (ax - bx) + (bx**2 + by**2) * (mx - ax)) / d
    r = math.hypot(ax - ux, ay - uy)

    def angle(p):
        return math.atan2(p[1] - uy, p[0] - ux) % (2 * math.pi)

    t0, tm, t1 = angle(a), angle(m), angle(b)
    ccw = (tm - t0) % (2 * math.pi) < (t1 - t0) % (2 * math.pi)  # the mid lies on the way a -> b, increasing
    start, span = (t0, (t1 - t0) % (2 * math.pi)) if ccw else (t1, (t0 - t1) % (2 * math.pi))
    points = [a, b]
    for k in range(4):
        t = k * math.pi / 2
        if (t - start) % (2 * math.pi) <= span:
            points.append((ux + r * math.cos(t), uy + r * math.sin(t)))
    return points


def _item_points(item) -> list[tuple[float, float]]:
    if isinstance(item, (FpLine, FpRect)):
        return [(item.start.X, item.start.Y), (item.end.X, item.end.Y)]
    if isinstance(item, FpCircle):
        r = math.hypot(item.end.X - item.center.X, item.end.Y - item.center.Y)
        return [(item.center.X - r, item.center.Y - r), (item.center.X + r, item.center.Y + r)]
    if isinstance(item, FpArc):
        return _arc_extent((item.start.X, item.start.Y), (item.mid.X, item.mid.Y), (item.end.X, item.end.Y))
    if isinstance(item, FpPoly):
        return [(p.X, p.Y) for p in item.coordinates]
    return []


def _load(path: Path) -> Footprint:
    if not path.is_file():
        raise SpecError(path, "", "no such file" + (" (a folder)" if path.is_dir() else ""))
    head = path.read_bytes()[:4096].lstrip()
    if head.startswith(b"(module"):
        raise SpecError(path, "", "a KiCad 5 footprint ((module ...)); open and save it in KiCad 6 or later")
    if not head.startswith(b"(footprint"):
        raise SpecError(path, "", "not a KiCad 6+ footprint (the file does not start with '(footprint')")
    try:
        return Footprint.from_file(str(path), encoding="utf-8")
    except Exception as exc:  # noqa: BLE001 - kiutils raises bare Exceptions on malformed files
        raise SpecError(path, "", f"not a readable KiCad footprint ({type(exc).__name__}: {exc})") from None


def _pad_drill(pad) -> tuple[float, float]:
    """The hole's (x, y) extent, mm, in the pad's own axes."""
    drill = pad.drill
    if drill is None or not drill.diameter:
        return (0.0, 0.0)
    if drill.oval and drill.width:
        return (float(drill.diameter), float(drill.width))
    return (float(drill.diameter), float(drill.diameter))


def read_footprint(
    path,
    *,
    name: str | None = None,
    lead_rule: str = DEFAULT_LEAD_RULE,
    lead_diameter: float | None = None,
    pin_length_mm: float = 8.0,
    body: str = "courtyard",
    body_height_mm: float = 5.0,
    origin: str = "pins",
) -> FootprintPart:
    """A component spec from a KiCad 6+ footprint file (the module docstring gives the rules).

    Parameters
    ----------
    path : str or path-like
        The ``.kicad_mod`` file.
    name : str, optional
        The component's name (default the footprint's).
    lead_rule : str, optional
        How a lead's diameter follows from its drill (:func:`lead_diameter_mm`); default
        ``minus:0.2``.
    lead_diameter : float, optional
        Every lead's diameter, mm, instead of the rule.
    pin_length_mm : float, optional
        Tip to root (the body's bottom face), mm (default 8; a footprint does not state it).
    body : {"courtyard", "fab", "none"}, optional
        The layer whose outline's bounding box is the body (``none``: the pads' copper).
    body_height_mm : float, optional
        The box's height above the pins' roots, mm (default 5).
    origin : {"pins", "footprint"}, optional
        The component frame's origin (the gripper's axis): the centre of the pins' bounding box
        (default) or the footprint's origin.

    Returns
    -------
    FootprintPart

    Raises
    ------
    SpecError
        One line naming the file: missing, a KiCad 5 or unreadable file, no through-hole pad, a
        bad lead rule, no outline on the body's layer, or a spec the checks refuse (overlapping
        pins, a pin across the body's edge, ...).

    Examples
    --------
    >>> from rig.core import read_footprint
    >>> part = read_footprint("tests/data/footprints/TO-92_Inline.kicad_mod")
    >>> [(p.name, p.x_mm, p.z_mm, p.diameter_mm) for p in part.spec.pins]
    [('1', -1.27, 0.0, 0.55), ('2', 0.0, 0.0, 0.55), ('3', 1.27, 0.0, 0.55)]
    """
    path = Path(path)
    fp = _load(path)
    if body not in BODY_SOURCES:
        raise SpecError(path, "", f"body source {body!r}: expected courtyard, fab or none")
    if origin not in ("pins", "footprint"):
        raise SpecError(path, "", f"origin {origin!r}: expected pins or footprint")
    notes, pins = [], []
    for pad in fp.pads:
        label = f"pad {pad.number!r} at ({pad.position.X:g}, {pad.position.Y:g})"
        if pad.type == "np_thru_hole":
            notes.append(f"{label}: a non-plated hole (mounting hole or locating peg), not a pin: left out")
        elif pad.type != "thru_hole":
            notes.append(f"{label}: a {pad.type} pad (no hole), not a pin: left out")
        elif pad.number in _MOUNTING_NUMBERS:
            notes.append(f"{label}: a plated mechanical pad (number {pad.number!r}), not a pin: left out")
        elif _pad_drill(pad) == (0.0, 0.0):
            notes.append(f"{label}: a through-hole pad without a drill: left out")
        else:
            pins.append(pad)
    if not pins:
        raise SpecError(path, "", "no through-hole pad with a number: nothing to take as a pin")

    try:
        diameters = [
            lead_diameter if lead_diameter is not None else lead_diameter_mm(min(_pad_drill(p)), lead_rule)
            for p in pins
        ]
    except ValueError as exc:
        raise SpecError(path, "", str(exc)) from None
    if lead_diameter is None:
        notes.append(f"lead diameters from the drills by the rule {lead_rule} (an oval drill gives its smaller width)")
    else:
        notes.append(f"lead diameter {lead_diameter:g} mm for every pin, as given")
    xs, ys = [float(p.position.X) for p in pins], [float(p.position.Y) for p in pins]
    x0, y0 = ((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2) if origin == "pins" else (0.0, 0.0)

    layer = BODY_SOURCES[body]
    if layer is None:
        points = []
        for p in pins:
            half_x, half_y = float(p.size.X) / 2, float(p.size.Y) / 2
            if round(float(p.position.angle or 0.0)) % 180 == 90:
                half_x, half_y = half_y, half_x
            points += [(p.position.X - half_x, p.position.Y - half_y), (p.position.X + half_x, p.position.Y + half_y)]
        notes.append("body: no outline taken from the footprint (--body none); the box covers the pads' copper")
    else:
        points = [pt for item in fp.graphicItems if getattr(item, "layer", None) == layer for pt in _item_points(item)]
        if not points:
            raise SpecError(path, "", f"no graphics on layer {layer} for the body ({body}); try another --body")
        notes.append(f"body: bounding box of the {layer} outline ({body}), height {body_height_mm:g} mm as given")
    bx, by = [p[0] for p in points], [p[1] for p in points]

    def mm(v: float) -> float:
        return round(float(v), 9) + 0.0  # the decimal the file meant; + 0.0 turns -0.0 into 0.0

    names, seen = [], {}
    for p in pins:
        seen[p.number] = seen.get(p.number, 0) + 1
        names.append(p.number if seen[p.number] == 1 else f"{p.number}-{seen[p.number]}")
    for n, k in seen.items():
        if k > 1:
            notes.append(f"pad number {n!r} is on {k} holes: named {n}, {n}-2, ...")
    data = {
        "name": name or fp.entryName or path.stem,
        "description": (fp.description or f"from {path.name}").strip(),
        "pins": [
            {
                "name": n,
                "x_mm": mm(p.position.X - x0),
                "z_mm": mm(p.position.Y - y0),
                "diameter_mm": float(d),
                "length_mm": float(pin_length_mm),
            }
            for n, p, d in zip(names, pins, diameters)
        ],
        "body": {
            "center_mm": [mm((min(bx) + max(bx)) / 2 - x0), mm((min(by) + max(by)) / 2 - y0)],
            "size_mm": [mm(max(bx) - min(bx)), mm(max(by) - min(by))],
            "height_mm": float(body_height_mm),
        },
    }
    try:
        spec = ComponentSpec.model_validate(data)
    except ValidationError as exc:
        field_name, reason = validation_reason(exc.errors()[0], ComponentSpec)
        raise SpecError(path, field_name, reason) from None
    pads = [
        {"number": p.number, "at_mm": (float(p.position.X), float(p.position.Y)), "shape": p.shape, "drill_mm": d}
        for p, d in zip(pins, (_pad_drill(p) for p in pins))
    ]
    return FootprintPart(spec, path, fp.entryName or path.stem, (mm(x0), mm(y0)), pads, notes)


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def component_toml(part: FootprintPart) -> str:
    """The TOML text of a footprint's component, with comments on where each value came from.

    Parameters
    ----------
    part : FootprintPart
        From :func:`read_footprint`.

    Returns
    -------
    str
        A component spec that :func:`rig.core.load_component` reads back to ``part.spec``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import component_toml, load_component, read_footprint
    >>> part = read_footprint("tests/data/footprints/DIP-8_W7.62mm.kicad_mod")
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     out = Path(folder) / "dip8.toml"
    ...     _ = out.write_text(component_toml(part))
    ...     print(load_component(out) == part.spec)
    True
    """
    spec = part.spec
    x0, y0 = part.origin_kicad_mm
    lines = [
        f"# From the KiCad footprint {part.footprint} ({part.source.name}) by rig part from-kicad.",
        "# Frame: component x = KiCad x - x0, component z = KiCad y - y0 (KiCad's top view, y down the screen;",
        "# the part body up, pins down, seen from +Y: no mirror). At commanded angle 0 the camera looks at the",
        f"# footprint's top edge. Origin (x0, y0) = ({x0:g}, {y0:g}) mm in KiCad coordinates.",
        "# Not from the footprint: the pin length, the tip shape and the body's height.",
    ]
    lines += [f"# note: {n}" for n in part.notes]
    lines += [
        f"name = {_toml_str(spec.name)}",
        f"description = {_toml_str(spec.description)}",
        "",
    ]
    for pin, pad in zip(spec.pins, part.pads):
        drill = pad["drill_mm"]
        hole = f"drill {drill[0]:g}" if drill[0] == drill[1] else f"oval drill {drill[0]:g} x {drill[1]:g}"
        lines += [
            f"[[pins]]  # pad {pad['number']}: {pad['shape']} at KiCad ({pad['at_mm'][0]:g}, {pad['at_mm'][1]:g}), "
            f"{hole} mm",
            f"name = {_toml_str(pin.name)}",
            f"x_mm = {pin.x_mm!r}",
            f"z_mm = {pin.z_mm!r}",
            f"diameter_mm = {pin.diameter_mm!r}",
            f"length_mm = {pin.length_mm!r}",
            f'tip = "{pin.tip}"',
            "",
        ]
    b = spec.body
    lines += [
        "[body]  # box on the pins' roots",
        f"center_mm = [{b.center_mm[0]!r}, {b.center_mm[1]!r}]",
        f"size_mm = [{b.size_mm[0]!r}, {b.size_mm[1]!r}]",
        f"height_mm = {b.height_mm!r}",
    ]
    return "\n".join(lines) + "\n"
