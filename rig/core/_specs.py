"""Scene specs: components and rigs, read from TOML into validated, typed models.

A name resolves to ``scenes/components/NAME.toml`` or ``scenes/rigs/NAME.toml``; anything with a
path separator or a ``.toml`` suffix is taken as a path.  Every problem with a file is raised as
:class:`SpecError`, whose message is one line naming the file, the field and the reason.
Lengths are in mm and angles in degrees in the files (the field names carry the unit).
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

from ._body_mesh import open_edge_count, pin_hits_body, placement_matrix, read_mesh
from ._errors import SpecError, UsageError

__all__ = [
    "SCENES_DIR",
    "PositiveFloat",
    "NonNegFloat",
    "FiniteFloat",
    "PositiveInt",
    "TiltDeg",
    "AngleDeg",
    "MAX_SPEC_BYTES",
    "PinSpec",
    "BodySpec",
    "ComponentSpec",
    "CameraSpec",
    "AxisSpec",
    "ShootingSpec",
    "BeltSpec",
    "ShaftSpec",
    "RunoutSpec",
    "GripSpec",
    "ImageSpec",
    "EmvaSpec",
    "SensorSpec",
    "RenderSpec",
    "OpticsSpec",
    "BacklightSpec",
    "RigSpec",
    "resolve",
    "validation_reason",
    "load_component",
    "load_rig",
    "spec_path",
    "check_fits",
    "check_value",
]

SCENES_DIR = Path(os.environ.get("RIG_SCENES", Path(__file__).resolve().parents[2] / "scenes"))


# strict: a bool or a string is not a number (pydantic's lax mode would read true as 1.0)
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]


NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]


FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]


PositiveInt = Annotated[int, Field(gt=0, strict=True)]


def _within(least: float | None, most: float | None, why: str) -> AfterValidator:
    """A physical bound on a number, refused with the reason: ``must be <= 90 (got 400.0): WHY``."""

    def check(value):
        if most is not None and value > most:
            raise ValueError(f"must be <= {most:g} (got {value!r}): {why}")
        if least is not None and value < least:
            raise ValueError(f"must be >= {least:g} (got {value!r}): {why}")
        return value

    return AfterValidator(check)


# plausible ranges: a value outside them is almost always in the wrong unit (mm for um, rad for deg)
TiltDeg = Annotated[
    FiniteFloat,
    _within(-45, 45, "an axis tilted beyond 45 deg from the camera's Y axis is not a rotational-vision rig (radians?)"),
]


AngleDeg = Annotated[float, Field(ge=-360, le=720, allow_inf_nan=False, strict=True)]

# the frame R's extent a part lives in: beyond half a metre from the axis nothing is in any camera's view
_PLACE_MM = _within(-500, 500, "half a metre from the gripper's axis is outside any rig's view (um for mm?)")


MAX_SPEC_BYTES = 1 << 20  # a spec is a few kB; anything over 1 MB is the wrong file


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PinSpec(_Model):
    """One pin of a component: where it stands, its size and its tip's shape (the component frame).

    Parameters
    ----------
    name : str
        Unique within the component (``P1``, ``P2``, ... when the TOML gives none).
    x_mm, z_mm : float
        The pin axis's position in the component frame (the gripper's axis at the origin), mm.
    diameter_mm : float
        In (0, 20] mm.
    length_mm : float
        From the tip (end-face centre) to the root at the body, in (0, 500] mm.
    tip : {"flat", "chamfered", "rounded"}, optional
        The end's shape (default ``flat``).
    tip_size_mm : float, optional
        Chamfer leg or fillet radius, mm: 0 for a flat tip, else in (0, radius) and shorter than
        the pin.
    finish : {"black", "tin"}, optional
        The lead's surface (default ``black``: it reflects nothing, the silhouette is the
        geometry's).  ``tin``: tin plating, a rough conductor (GGX microfacets, tin's complex
        index at the backlight's wavelength, ``rig.render.TIN_ETA``, ``rig.render.TIN_K``) that
        reflects the backlight at grazing angles, a bright rim that moves the silhouette's edge
        into the pin (docs/specs.md, "Shiny leads").
    roughness_alpha : float, optional
        GGX (Trowbridge-Reitz) roughness alpha of a ``tin`` finish, Mitsuba's ``alpha``
        (dimensionless; about 0.01 polished, 0.4 satin): in (0, 1]; must be 0 (the default) for
        ``black``.
    tilt_bound_deg : float, optional
        Bent pin: per part the pin leans from its root by a direction drawn uniformly over the
        cone of this half-angle about +Y (docs/specs.md, "Bent pins"), deg, in [0, 10]; 0 (the
        default) keeps it straight.
    bend_tolerance_deg : float, optional
        The drawing's bend tolerance: the lean up to which the machine accepts a lead, deg, in
        [0, 10] (the plausibility check's allowance, :func:`rig.evaluate.volume_limits_mm`); None
        (the default): ``tilt_bound_deg``.  Stated apart from the drawn bound, so that a study
        that draws straight pins of the same part (``rig budget``) checks them as the part.
    diameter_tolerance_mm : float, optional
        Per part the pin's true diameter is ``diameter_mm`` + U[-tol, tol], mm, in [0, 0.2]
        and below a quarter of the diameter; 0 (the default) keeps the nominal one.
    out_of_round_ratio : float, optional
        Largest over smallest diameter of an elliptic cross-section, in [1, 1.5], the mean of the
        two the (drawn) diameter and the major axis's direction drawn per part; 1 (the default)
        is round.
    section : {"round", "rect"}, optional
        The cross-section (default ``round``, a cylinder).  ``rect``: a rectangular prism of sides
        ``side_mm`` (docs/specs.md, "Square and rectangular pins"); its ``diameter_mm`` is then
        the inscribed circle's, the smaller side, set from ``side_mm`` (give none, or that one).
    side_mm : (2,) tuple of float, optional
        A ``rect`` section's sides (a along the pin's own x, b along its z before the rotation),
        each in (0, 20] mm; required for ``rect``, refused for ``round``.
    section_rotation_deg : float, optional
        A ``rect`` section's rotation about the pin's own axis (+Y), from x toward z, deg, in
        [-90, 90]; 0 (the default) puts side a along the component's x.

    Raises
    ------
    pydantic.ValidationError
        A value out of its range or of the wrong type, or a tip size that does not fit
        (:func:`load_component` reports it as a :class:`SpecError`).

    Examples
    --------
    >>> from rig.core import PinSpec, load_component
    >>> load_component("table1-2pin").pins[0]  # doctest: +NORMALIZE_WHITESPACE
    PinSpec(name='P1', x_mm=6.0, z_mm=8.0, diameter_mm=0.6, length_mm=8.0, tip='flat', tip_size_mm=0.0,
            finish='black', roughness_alpha=0.0, tilt_bound_deg=0.0, bend_tolerance_deg=None,
            diameter_tolerance_mm=0.0, out_of_round_ratio=1.0, section='round', side_mm=None,
            section_rotation_deg=0.0)
    >>> square = PinSpec(name="S", x_mm=0.0, z_mm=0.0, length_mm=6.0, section="rect", side_mm=(0.64, 0.64))
    >>> square.diameter_mm, round(square.reach_mm, 6)  # the inscribed and the circumscribed radius
    (0.64, 0.452548)
    >>> loose = PinSpec(name="T", x_mm=0.0, z_mm=0.0, diameter_mm=0.6, length_mm=8.0, diameter_tolerance_mm=0.05)
    >>> round(loose.reach_bound_mm, 6)  # the largest drawn radius
    0.325
    >>> PinSpec(name="P9", x_mm=0.0, z_mm=0.0, diameter_mm=0.6, length_mm=8.0, tip="chamfered", tip_size_mm=0.1).tip
    'chamfered'
    """

    name: str
    x_mm: Annotated[FiniteFloat, _PLACE_MM]
    z_mm: Annotated[FiniteFloat, _PLACE_MM]
    diameter_mm: Annotated[PositiveFloat, _within(None, 20, "a through-hole pin is under 20 mm across (um for mm?)")]
    length_mm: Annotated[PositiveFloat, _within(None, 500, "a through-hole pin is under half a metre long")]
    tip: Literal["flat", "chamfered", "rounded"] = "flat"
    tip_size_mm: NonNegFloat = 0.0  # chamfer leg or fillet radius
    finish: Literal["black", "tin"] = "black"
    roughness_alpha: Annotated[NonNegFloat, _within(None, 1, "GGX alpha 1 is already a matte surface")] = 0.0
    tilt_bound_deg: Annotated[FiniteFloat, _within(0, 10, "incoming inspection rejects a lead bent beyond 10 deg")] = (
        0.0
    )
    bend_tolerance_deg: (
        Annotated[FiniteFloat, _within(0, 10, "incoming inspection rejects a lead bent beyond 10 deg")] | None
    ) = None
    diameter_tolerance_mm: Annotated[
        FiniteFloat, _within(0, 0.2, "lead tolerances are tens of micrometres (um given as mm?)")
    ] = 0.0
    out_of_round_ratio: Annotated[
        FiniteFloat,
        _within(1, 1.5, "drawn wire is round to a few percent; beyond 1.5 it is a flattened lead, not a pin"),
    ] = 1.0
    section: Literal["round", "rect"] = "round"
    side_mm: (
        tuple[
            Annotated[PositiveFloat, _within(None, 20, "a through-hole pin is under 20 mm across (um for mm?)")],
            Annotated[PositiveFloat, _within(None, 20, "a through-hole pin is under 20 mm across (um for mm?)")],
        ]
        | None
    ) = None
    section_rotation_deg: Annotated[
        FiniteFloat, _within(-90, 90, "a rectangle turned by 180 deg is itself; beyond 90 deg it is in radians?")
    ] = 0.0

    @model_validator(mode="before")
    @classmethod
    def _rect_diameter(cls, data):
        # a rect pin's diameter is its inscribed circle's, one way: from its sides
        if isinstance(data, dict) and data.get("section") == "rect":
            sides = data.get("side_mm")
            if sides is None:
                raise ValueError("side_mm: a rect section needs its two sides (a, b), mm")
            if isinstance(sides, (list, tuple)) and len(sides) == 2 and all(isinstance(v, float) for v in sides):
                # a stored spec (a dataset's manifest) carries the derived diameter back
                if data.get("diameter_mm", min(sides)) != min(sides):
                    raise ValueError(
                        f"diameter_mm: a rect section's diameter is its inscribed circle's, the smaller side "
                        f"{min(sides):g} mm (got {data['diameter_mm']!r}); give side_mm only"
                    )
                data = {**data, "diameter_mm": min(sides)}
        return data

    @property
    def reach_mm(self) -> float:
        """The circumscribed radius of the cross-section (the farthest the pin's side is from its axis), mm."""
        if self.section == "rect":
            return math.hypot(*self.side_mm) / 2
        return self.diameter_mm / 2

    @property
    def reach_bound_mm(self) -> float:
        """The farthest any part's drawn pin can reach from its own axis, mm: a rect section's
        circumscribed radius, a round one's major semi-axis at the largest drawn diameter,
        ``(diameter_mm + diameter_tolerance_mm) q / (1 + q)`` for ``q = out_of_round_ratio``."""
        if self.section == "rect":
            return self.reach_mm
        q = self.out_of_round_ratio
        return (self.diameter_mm + self.diameter_tolerance_mm) * q / (1 + q)

    @property
    def deviates(self) -> bool:
        """Whether a part's draw gives this pin a tilt, a diameter or an ellipse of its own."""
        return self.tilt_bound_deg > 0 or self.diameter_tolerance_mm > 0 or self.out_of_round_ratio > 1

    @property
    def stated_bend_deg(self) -> float:
        """The bend the machine accepts, deg: ``bend_tolerance_deg``, else ``tilt_bound_deg``."""
        return self.tilt_bound_deg if self.bend_tolerance_deg is None else self.bend_tolerance_deg

    @model_validator(mode="after")
    def _tip_fits(self) -> PinSpec:
        radius = self.diameter_mm / 2
        if self.tip == "flat" and self.tip_size_mm > 0:
            raise ValueError("tip_size_mm: must be 0 for a flat tip")
        if self.tip != "flat" and not 0 < self.tip_size_mm < radius:
            raise ValueError(
                f"tip_size_mm: a {self.tip} tip needs 0 < tip_size_mm < radius {radius:g} mm (got {self.tip_size_mm:g})"
            )
        if self.tip_size_mm >= self.length_mm:
            raise ValueError("tip_size_mm: must be shorter than the pin")
        if self.section == "round" and (self.side_mm is not None or self.section_rotation_deg != 0):
            raise ValueError("side_mm, section_rotation_deg: only a rect section has sides")
        if self.section == "rect":
            if self.tip == "rounded":
                raise ValueError("tip: a rect section's tip is flat or chamfered (a rounded one is not modelled)")
            if self.deviates:
                raise ValueError(
                    "tilt_bound_deg, diameter_tolerance_mm, out_of_round_ratio: a rect section is drawn nominal "
                    "(its per-part deviations are not modelled)"
                )
        if self.diameter_tolerance_mm >= self.diameter_mm / 4:
            raise ValueError(
                f"diameter_tolerance_mm: must be below a quarter of the diameter {self.diameter_mm:g} mm "
                f"(got {self.diameter_tolerance_mm:g})"
            )
        # the tip shape must fit the smallest cross-section a draw can give
        smallest = (self.diameter_mm - self.diameter_tolerance_mm) / (1 + self.out_of_round_ratio)
        if self.tip != "flat" and self.tip_size_mm >= smallest:
            raise ValueError(
                f"tip_size_mm: a {self.tip} tip needs tip_size_mm below the smallest drawn radius "
                f"{smallest:g} mm (diameter tolerance and out-of-round)"
            )
        return self

    @model_validator(mode="after")
    def _finish_fits(self) -> PinSpec:
        if self.finish == "black" and self.roughness_alpha > 0:
            raise ValueError("roughness_alpha: must be 0 for a black finish (it reflects nothing)")
        if self.finish == "tin" and self.roughness_alpha == 0:
            raise ValueError("roughness_alpha: a tin finish needs a GGX roughness in (0, 1]")
        return self


_BodyMm = Annotated[PositiveFloat, _within(None, 1000, "a part over a metre across is not on a rotation stage")]


class BodySpec(_Model):
    """The part's body the pins stand out of: a box on the pins' roots, or a mesh file placed there.

    Give either the box (``center_mm``, ``size_mm``, ``height_mm``; its bottom face at the
    longest pin's root) or ``mesh`` with its placement, never both.  A mesh is in the *root
    frame*: x and z as the pins', y = 0 on the longest pin's root and +Y away from the tips
    (:mod:`rig.core._body_mesh`; docs/specs.md, "Bodies from meshes").

    Parameters
    ----------
    center_mm : (2,) tuple of float, optional
        (x, z) of the box's centre in the component frame, mm.
    size_mm : (2,) tuple of float, optional
        (x, z) extent, mm, both positive.
    height_mm : float, optional
        Extent along +Y above the pins' roots, mm, positive.
    mesh : str, optional
        An STL, OBJ, PLY or GLB file (read by trimesh); in a TOML a relative path is taken from
        the TOML's folder, and the loaded spec holds it absolute.  It must be watertight.
    mesh_scale : float, optional
        The file's unit in mm (default 1: the file is in mm; 25.4 for inches).
    mesh_offset_mm : (3,) tuple of float, optional
        Shift (x, y, z) of the scaled, rotated mesh in the root frame, mm (default none).
    mesh_rotation_deg : (3,) tuple of float, optional
        (a, b, c) deg: the mesh turns by ``Rz(c) Ry(b) Rx(a)`` (about the fixed x, then y, then z
        axes, counter-clockwise seen from each axis's positive end) before the shift.
    mesh_sha256 : str, optional
        The file's SHA-256 (hex), filled in on loading; a spec that gives one (a dataset's
        manifest) is refused when the file no longer matches it.

    Raises
    ------
    pydantic.ValidationError
        A size or height that is not positive, a value that is not a finite number, box fields
        with a mesh (or a mesh's fields without one), an incomplete box, or a mesh that cannot be
        read, is not watertight or is not the file the spec recorded.

    Examples
    --------
    >>> from rig.core import BodySpec, load_component
    >>> load_component("table1-2pin").body.size_mm
    (13.5, 3.0)
    >>> BodySpec(center_mm=(0.0, 0.0), size_mm=(10.0, 4.0), height_mm=3.0).is_mesh
    False
    """

    center_mm: tuple[Annotated[FiniteFloat, _PLACE_MM], Annotated[FiniteFloat, _PLACE_MM]] | None = None  # (x, z)
    size_mm: tuple[_BodyMm, _BodyMm] | None = None  # (x, z) extent
    height_mm: _BodyMm | None = None
    mesh: str | None = None
    mesh_scale: Annotated[PositiveFloat, _within(1e-6, 1e6, "a mesh unit is between a nanometre and a kilometre")] = 1.0
    mesh_offset_mm: tuple[
        Annotated[FiniteFloat, _PLACE_MM], Annotated[FiniteFloat, _PLACE_MM], Annotated[FiniteFloat, _PLACE_MM]
    ] = (0.0, 0.0, 0.0)
    mesh_rotation_deg: tuple[AngleDeg, AngleDeg, AngleDeg] = (0.0, 0.0, 0.0)
    mesh_sha256: Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")] | None = None

    @model_validator(mode="before")
    @classmethod
    def _read_the_mesh(cls, data):
        if not isinstance(data, dict) or not isinstance(data.get("mesh"), str):
            return data
        try:
            _, faces, sha = read_mesh(data["mesh"])
        except ValueError as exc:
            raise ValueError(f"mesh: {exc}") from None
        if data.get("mesh_sha256") not in (None, sha):
            raise ValueError(
                f"mesh: mesh {data['mesh']} has SHA-256 {sha[:12]}..., not the {str(data['mesh_sha256'])[:12]}... "
                "the spec recorded (the file changed)"
            )
        if (opened := open_edge_count(faces)) > 0:
            raise ValueError(
                f"mesh: mesh {data['mesh']} is not watertight ({opened} open edges): a body must be a closed surface"
            )
        return {**data, "mesh_sha256": sha}

    @model_validator(mode="after")
    def _box_or_mesh(self) -> BodySpec:
        box = {"center_mm": self.center_mm, "size_mm": self.size_mm, "height_mm": self.height_mm}
        if self.mesh is not None:
            given = [name for name, value in box.items() if value is not None]
            if given:
                raise ValueError(f"{given[0]}: a body is a box or a mesh, not both (drop the box's fields)")
        else:
            placed = {"mesh_scale": 1.0, "mesh_offset_mm": (0.0,) * 3, "mesh_rotation_deg": (0.0,) * 3}
            for name, default in placed.items():
                if getattr(self, name) != default:
                    raise ValueError(f"{name}: places a mesh, but the body gives no mesh")
            if self.mesh_sha256 is not None:
                raise ValueError("mesh_sha256: the body gives no mesh")
            missing = [name for name, value in box.items() if value is None]
            if missing:
                raise ValueError(f"{missing[0]}: a box body needs center_mm, size_mm and height_mm (or give a mesh)")
        return self

    @property
    def is_mesh(self) -> bool:
        """Whether the body is a mesh file (else a box)."""
        return self.mesh is not None

    def mesh_in_root_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """The placed mesh: vertices (V, 3) in the root frame, mm, and faces (F, 3).

        Raises
        ------
        ValueError
            The body is a box, or its file can no longer be read.
        """
        if self.mesh is None:
            raise ValueError("a box body has no mesh file")
        vertices, faces, _ = read_mesh(self.mesh)
        m = placement_matrix(self.mesh_scale, self.mesh_offset_mm, self.mesh_rotation_deg)
        return vertices @ m[:3, :3].T + m[:3, 3], faces  # a rotation times a positive scale keeps faces outward


class ComponentSpec(_Model):
    """A through-hole part: pins in the component frame (x, z; the gripper's axis at the origin).

    Read from ``scenes/components/NAME.toml`` by :func:`load_component`; a ``[pin_defaults]``
    table there fills in what each ``[[pins]]`` entry leaves out.

    Parameters
    ----------
    name : str
        The part's name (the file's stem when the TOML gives none).
    description : str, optional
        Free text.
    pins : list of PinSpec
        At least one; names unique, no two overlapping.
    body : BodySpec
        The box on the pins' roots, where a pin stands out of its bottom face or clear of it,
        never across its edge; or a mesh no pin enters below its root, at the largest reach and
        lean its spec allows (:attr:`PinSpec.reach_bound_mm`, :func:`rig.core.pin_hits_body`).

    Attributes
    ----------
    layout_xz_mm : (N, 2) ndarray
        Nominal pin centres (x, z), mm.
    diameters_mm : (N,) ndarray
        Pin diameters, mm.

    Raises
    ------
    pydantic.ValidationError
        No pins, a bad pin, two pins of one name, overlapping pins, a pin across the box body's
        edge or into the mesh body (:func:`load_component` reports it as a :class:`SpecError`
        naming ``pins[i]``).

    Examples
    --------
    >>> from rig.core import load_component
    >>> part = load_component("table1-2pin")
    >>> part.name, [p.name for p in part.pins]
    ('table1-2pin', ['P1', 'P2'])
    >>> part.layout_xz_mm
    array([[ 6. ,  8. ],
           [-4.5,  8. ]])
    """

    name: str
    description: str = ""
    pins: list[PinSpec] = Field(min_length=1)
    body: BodySpec

    @model_validator(mode="before")
    @classmethod
    def _apply_pin_defaults(cls, data):
        if not isinstance(data, dict):
            return data
        # taken out whether or not there are pins: without [[pins]] the fault is the missing pins
        defaults = data.pop("pin_defaults", {}) or {}
        if not isinstance(defaults, dict):
            raise ValueError("pin_defaults: must be a table")
        if isinstance(data.get("pins"), list):
            data["pins"] = [
                {**defaults, "name": f"P{i + 1}", **pin} if isinstance(pin, dict) else pin
                for i, pin in enumerate(data["pins"])
            ]
        return data

    @model_validator(mode="after")
    def _pins_apart(self) -> ComponentSpec:
        names = [p.name for p in self.pins]
        if len(set(names)) != len(names):
            raise ValueError("pins: pin names must be unique")
        for i, a in enumerate(self.pins):
            for j in range(i + 1, len(self.pins)):
                b = self.pins[j]
                gap = math.hypot(a.x_mm - b.x_mm, a.z_mm - b.z_mm) - (a.reach_mm + b.reach_mm)
                if gap <= 0:
                    raise ValueError(
                        f"pins[{j}]: pin {b.name} overlaps pin {a.name} "
                        f"(centres {math.hypot(a.x_mm - b.x_mm, a.z_mm - b.z_mm):.3f} mm apart)"
                    )
        if self.body.is_mesh:
            return self._pins_clear_of_mesh()
        # a pin stands out of the body's bottom face or (a synthetic target) clear of it, never
        # across the body's edge, where the box would cut into the pin (at its largest drawn
        # reach; a lean from the root keeps a pin below the face)
        (cx, cz), (sx, sz) = self.body.center_mm, self.body.size_mm
        for i, p in enumerate(self.pins):
            r = p.reach_bound_mm
            inside = abs(p.x_mm - cx) + r <= sx / 2 and abs(p.z_mm - cz) + r <= sz / 2
            outside = math.hypot(max(abs(p.x_mm - cx) - sx / 2, 0.0), max(abs(p.z_mm - cz) - sz / 2, 0.0)) >= r
            if not (inside or outside):
                raise ValueError(
                    f"pins[{i}]: pin {p.name} (x {p.x_mm:g}, z {p.z_mm:g}, radius {r:g} mm) overlaps "
                    f"the body's edge (body x {cx:g} +- {sx / 2:g}, z {cz:g} +- {sz / 2:g} mm)"
                )
        return self

    def _pins_clear_of_mesh(self) -> ComponentSpec:
        # the rule of rig.core.pin_hits_body; each pin's root is below the body's y = 0 by the
        # difference of its length from the longest's; a pin bends at its root, so its lean
        # widens the room it may take below
        vertices, faces = self.body.mesh_in_root_frame()
        longest = max(p.length_mm for p in self.pins)
        for i, p in enumerate(self.pins):
            shifted = vertices + (0.0, longest - p.length_mm, 0.0)
            # the worst pin a draw can give: its largest reach, leaning the most
            r, lean = p.reach_bound_mm, p.tilt_bound_deg
            why = pin_hits_body(shifted, faces, p.x_mm, p.z_mm, r, -p.length_mm, lean)
            if why is not None:
                leaning = f", leaning up to {lean:g} deg" if lean > 0 else ""
                raise ValueError(
                    f"pins[{i}]: pin {p.name} (x {p.x_mm:g}, z {p.z_mm:g}, radius up to {r:g} mm{leaning}) {why} "
                    f"(body mesh {self.body.mesh})"
                )
        return self

    @property
    def layout_xz_mm(self) -> np.ndarray:
        """Nominal pin centres (N, 2), (x, z) in mm."""
        return np.array([[p.x_mm, p.z_mm] for p in self.pins])

    @property
    def diameters_mm(self) -> np.ndarray:
        """Pin diameters (N,), mm, in the pins' order."""
        return np.array([p.diameter_mm for p in self.pins])


_SensorPx = Annotated[PositiveInt, _within(None, 65536, "no camera sensor is over 65536 pixels a side")]


class CameraSpec(_Model):
    """The rig's camera: lens, sensor and distance to the rotation axis (``[camera]``).

    ``principal_point_px`` is in continuous pixel coordinates (pixel centres at i + 0.5; default
    the sensor's centre); ``distance_to_axis_mm`` is Lz; ``f_number`` 0 is a pinhole.
    ``focal_length_mm`` is the pinhole's camera constant F (lens to sensor, what the calibration
    gives); with ``f_number`` N > 0 the renders use the thin lens that focuses
    ``focus_distance_mm`` s_f (default Lz) onto the sensor at F: focal length
    f = F s_f / (F + s_f), aperture diameter f / N (docs/specs.md, "Defocus").
    """

    focal_length_mm: Annotated[PositiveFloat, _within(None, 2000, "no camera lens is over 2 m in focal length")]
    pixel_pitch_um: Annotated[PositiveFloat, _within(0.5, 100, "camera pixels are 0.5 to 100 um across (mm for um?)")]
    resolution_px: tuple[_SensorPx, _SensorPx]
    principal_point_px: tuple[FiniteFloat, FiniteFloat] | None = None  # default: sensor centre
    distance_to_axis_mm: Annotated[
        PositiveFloat, _within(None, 10_000, "a part 10 m from the camera fills no pixel")
    ]  # Lz
    # N; 0: pinhole (no depth of field)
    f_number: Annotated[NonNegFloat, _within(None, 128, "no lens stops down beyond f/128")] = 0.0
    focus_distance_mm: (
        Annotated[PositiveFloat, _within(None, 1e6, "focus beyond a kilometre is focus at infinity")] | None
    ) = None  # s_f, along the optical axis; default: Lz

    @model_validator(mode="after")
    def _principal_point_on_sensor(self) -> CameraSpec:
        if self.principal_point_px is not None:
            (cx, cy), (width, height) = self.principal_point_px, self.resolution_px
            if not (0 <= cx <= width and 0 <= cy <= height):
                raise ValueError(
                    f"principal_point_px: ({cx:g}, {cy:g}) is off the {width}x{height} sensor: the optical "
                    "axis meets the sensor (pixels are counted from its corner, not its centre)"
                )
        return self

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) px: the spec's ``principal_point_px``, or the sensor's centre (W/2, H/2)."""
        if self.principal_point_px is not None:
            return self.principal_point_px
        return (self.resolution_px[0] / 2, self.resolution_px[1] / 2)


class AxisSpec(_Model):
    """The rotation axis's tilt from the camera's Y axis, true and as calibrated (``[axis]``).

    Parameters
    ----------
    tilt_deg : (2,) tuple of float, optional
        True (alpha about X, beta about Z), deg, each in [-45, 45]; the axis direction seen from
        the camera is Rx(alpha) Rz(beta) (0, 1, 0).  Default (0, 0).
    calibration_error_deg : (2,) tuple of float, optional
        Calibrated minus true tilt, deg: what the pipeline is told is off by this much
        (:func:`rig.sim.rig_calibration`).  Default (0, 0).

    Raises
    ------
    pydantic.ValidationError
        An angle outside [-45, 45] deg or not a finite number.

    Examples
    --------
    >>> from rig.core import AxisSpec, load_rig
    >>> load_rig("default").axis
    AxisSpec(tilt_deg=(0.0, 0.0), calibration_error_deg=(0.0, 0.0))
    >>> AxisSpec(tilt_deg=(0.3, -0.2)).tilt_deg
    (0.3, -0.2)
    """

    tilt_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)  # true (alpha, beta)
    calibration_error_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)  # calibrated - true


class ShootingSpec(_Model):
    """The commanded shaft angles of a run's views (``[shooting]``).

    Parameters
    ----------
    angles_deg : list of float
        At least 2, deg, each in [-360, 720]; view k is shot with the shaft commanded to
        ``angles_deg[k]`` (:func:`rig.sim.commanded_angles` resolves other plans).

    Raises
    ------
    pydantic.ValidationError
        Fewer than 2 angles, or one out of range or not a finite number.

    Examples
    --------
    >>> from rig.core import ShootingSpec, load_rig
    >>> load_rig("default").shooting.angles_deg
    [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
    >>> ShootingSpec(angles_deg=[0.0, 120.0, 240.0]).angles_deg[-1]
    240.0
    """

    angles_deg: list[AngleDeg] = Field(min_length=2, max_length=360)  # more than one view a degree adds nothing


_BELT_WHY = "a belt term is a fraction of the amplitude A; ten times A is A in the wrong scale"


class BeltSpec(_Model):
    """Belt-drive error terms, each a fraction of the shaft's amplitude_deg."""

    windup_per_rev: Annotated[FiniteFloat, _within(-10, 10, _BELT_WHY)] = 0.6  # elastic lag per revolution of travel
    # trial-to-trial relative spread of the wind-up (uniform +-)
    windup_spread: Annotated[NonNegFloat, _within(None, 1, "a spread beyond 100 % reverses the wind-up")] = 0.3
    backlash: Annotated[NonNegFloat, _within(None, 10, _BELT_WHY)] = 0.2  # lost motion after a reversal of direction
    tooth_amplitude: Annotated[NonNegFloat, _within(None, 10, _BELT_WHY)] = 0.15  # tooth-periodic term
    # shaft angle per belt tooth
    tooth_period_deg: Annotated[PositiveFloat, _within(None, 360, "a belt has at least one tooth a turn")] = 9.0
    noise: Annotated[NonNegFloat, _within(None, 10, _BELT_WHY)] = 0.05  # per-view random part, standard deviation


class ShaftSpec(_Model):
    """The shaft's angle-error model (``[shaft]``, :func:`rig.sim.shaft_angle_errors`).

    Parameters
    ----------
    model : {"uniform", "normal", "belt"}, optional
        ``uniform``: each later view's error uniform on [-A, A]; ``normal``: A x N(0, 1/3);
        ``belt``: wind-up, backlash, a tooth-periodic term and noise (``belt``).  Default
        ``uniform``.
    amplitude_deg : float, optional
        A, deg, in [0, 90] (default 0.5).
    belt : BeltSpec, optional
        The belt model's terms, each a fraction of A (``[shaft.belt]``).
    tolerance_deg : float, optional
        The drive's stated amplitude, deg, in [0, 90]: the model at this amplitude is what the
        plausibility check of the fitted angles assumes (:func:`rig.evaluate.angle_check`); None
        (the default): ``amplitude_deg``.  Stated apart from the drawn amplitude, so that a study
        that draws an exact shaft (``rig budget``) checks it as the machine would.

    Raises
    ------
    pydantic.ValidationError
        An unknown model or an amplitude out of range.

    Examples
    --------
    >>> from rig.core import ShaftSpec, load_rig
    >>> shaft = load_rig("default").shaft
    >>> shaft.model, shaft.amplitude_deg
    ('uniform', 0.5)
    >>> ShaftSpec(model="belt", amplitude_deg=0.2).belt.backlash
    0.2
    """

    model: Literal["uniform", "normal", "belt"] = "uniform"
    amplitude_deg: Annotated[
        NonNegFloat,
        _within(
            None, 90, "a shaft angle error beyond a quarter turn has no physical meaning (arcminutes for degrees?)"
        ),
    ] = 0.5
    belt: BeltSpec = BeltSpec()
    tolerance_deg: (
        Annotated[
            NonNegFloat,
            _within(
                None, 90, "a shaft angle error beyond a quarter turn has no physical meaning (arcminutes for degrees?)"
            ),
        ]
        | None
    ) = None

    @property
    def stated_deg(self) -> float:
        """The amplitude the machine states for its drive, deg: ``tolerance_deg``, else ``amplitude_deg``."""
        return self.amplitude_deg if self.tolerance_deg is None else self.tolerance_deg


class RunoutSpec(_Model):
    """Radial runout of the shaft (``[runout]``, :func:`rig.sim.draw_runout`).

    Parameters
    ----------
    amplitude_um : float, optional
        A, µm, non-negative (default 5): per view the rotation centre moves by a distance
        U[0, A] in a uniformly random direction in the (x, z) plane.

    Raises
    ------
    pydantic.ValidationError
        A negative or non-finite amplitude.

    Examples
    --------
    >>> from rig.core import RunoutSpec, load_rig
    >>> load_rig("default").runout.amplitude_um
    5.0
    >>> RunoutSpec(amplitude_um=0.0)
    RunoutSpec(amplitude_um=0.0, tolerance_um=None)
    >>> RunoutSpec(amplitude_um=0.0, tolerance_um=10.0).stated_um
    10.0
    """

    # per view the centre moves by U[0, A] in a random direction
    amplitude_um: Annotated[NonNegFloat, _within(None, 1000, "a runout over 1 mm is a loose part, not a bearing")] = 5.0
    tolerance_um: (
        Annotated[NonNegFloat, _within(None, 1000, "a runout over 1 mm is a loose part, not a bearing")] | None
    ) = None

    @property
    def stated_um(self) -> float:
        """The runout the machine states, µm: ``tolerance_um``, else ``amplitude_um``."""
        return self.amplitude_um if self.tolerance_um is None else self.tolerance_um


class GripSpec(_Model):
    """How coarsely the gripper holds the part, and the pin tips' height (``[grip]``, :func:`rig.sim.draw_grip`).

    Parameters
    ----------
    offset_mm : float, optional
        Bound on the x and z offsets of the part from the axis, mm (default 1).
    rotation_deg : float, optional
        Bound on the part's rotation about the axis, deg, in [0, 180] (default 1).
    model : {"normal", "uniform"}, optional
        ``normal``: bound x N(0, 1/3) as in paper 000; ``uniform``: on [-bound, bound].
    tip_y_mm : float, optional
        Height of the pin tips relative to plane A along +Y, mm (default -5: below it).
    placement_tolerance_mm, placement_tolerance_deg : float, optional
        The gripper's stated placement tolerance: the x and z offsets, mm, and the rotation about
        the axis, deg, up to which the machine accepts a part as gripped (the plausibility
        check's allowance, :func:`rig.evaluate.volume_limits_mm`); None (the default): the drawn
        bounds ``offset_mm``, ``rotation_deg``.  Stated apart from the drawn error, so that a study
        that grips the part exactly (``rig budget``) checks it as the machine would.

    Raises
    ------
    pydantic.ValidationError
        A negative bound, a rotation beyond 180 deg or an unknown model.

    Examples
    --------
    >>> from rig.core import GripSpec, load_rig
    >>> load_rig("default").grip
    GripSpec(offset_mm=1.0, rotation_deg=1.0, model='normal', tip_y_mm=-5.0, placement_tolerance_mm=None,
             placement_tolerance_deg=None)
    >>> GripSpec(model="uniform").tip_y_mm
    -5.0
    >>> GripSpec(offset_mm=0.0, rotation_deg=0.0, placement_tolerance_mm=1.0).stated_tolerance
    (1.0, 0.0)
    """

    # bound on the x and z offsets
    offset_mm: Annotated[NonNegFloat, _within(None, 20, "a part 20 mm off the gripper's axis is not gripped")] = 1.0
    # bound on the rotation about the axis
    rotation_deg: Annotated[
        NonNegFloat, _within(None, 180, "beyond half a turn a rotation bound wraps round to a smaller one")
    ] = 1.0
    model: Literal["normal", "uniform"] = "normal"  # normal: bound x N(0, 1/3) as in paper 000
    tip_y_mm: Annotated[FiniteFloat, _PLACE_MM] = -5.0  # height of the pin tips relative to plane A
    placement_tolerance_mm: (
        Annotated[NonNegFloat, _within(None, 20, "a part 20 mm off the gripper's axis is not gripped")] | None
    ) = None
    placement_tolerance_deg: (
        Annotated[NonNegFloat, _within(None, 180, "beyond half a turn a rotation bound wraps round to a smaller one")]
        | None
    ) = None

    @property
    def stated_tolerance(self) -> tuple[float, float]:
        """The placement tolerance the machine states, (mm, deg): the ``placement_tolerance_*``
        fields, else the drawn bounds."""
        return (
            self.offset_mm if self.placement_tolerance_mm is None else self.placement_tolerance_mm,
            self.rotation_deg if self.placement_tolerance_deg is None else self.placement_tolerance_deg,
        )


class ImageSpec(_Model):
    """Analytic mode's image errors (``[image]``, :func:`rig.sim.image_errors`): noise in µm at the
    sensor, edge quantisation in px."""

    # image noise amplitude at the sensor
    noise_um: Annotated[NonNegFloat, _within(None, 100, "noise over 100 um at the sensor is tens of pixels")] = 1.2
    # edge-localisation resolution
    quantisation_px: Annotated[NonNegFloat, _within(None, 10, "an edge quantised coarser than 10 px is no edge")] = 0.2
    model: Literal["paper", "round"] = "paper"  # paper: amplitude x N(0, 1/3); round: to the grid


class EmvaSpec(_Model):
    """A camera's EMVA 1288 figures: the standard's linear camera model (``[sensor.emva]``).

    Named as the standard's data sheets name them, so they can be copied from one.  In electrons
    e- and digital numbers DN; a pixel's mean signal is mu_y = K (mu_e + mu_d) + offset, its
    temporal variance sigma_y^2 = K^2 (sigma_d^2 + mu_e) + 1/12 DN^2 (docs/specs.md, "Sensor").
    The fixed patterns (DSNU, PRNU, hot pixels) are drawn from ``serial`` alone: the same in
    every view and trial of one camera, another camera (serial) has others.

    Parameters
    ----------
    quantum_efficiency : float
        eta, electrons per photon, in (0, 1].  The rig sets the backlight's signal in electrons
        (``exposure`` x ``saturation_capacity_e``), so eta does not change the images; it gives
        the backlight's photons per pixel, mu_p = mu_e / eta (:func:`rig.sim.sensor_model`).
    system_gain_dn_per_e : float
        K, DN per electron, positive.
    dark_noise_e : float
        sigma_d, temporal dark noise (read noise and dark-current shot noise), e- rms, >= 0.
    saturation_capacity_e : float
        mu_e.sat, electrons at which the pixel's signal clips, positive.
    dsnu_e : float, optional
        DSNU1288, the spatial standard deviation of the dark signal, e- (default 0).
    prnu_percent : float, optional
        PRNU1288, the spatial standard deviation of the photo-response, % of the signal, in
        [0, 100) (default 0).
    hot_pixel_fraction : float, optional
        Fraction of pixels that are hot, in [0, 1) (default 0).
    hot_pixel_dark_e : float, optional
        Extra dark signal of a hot pixel, e- per frame, >= 0 (default 0).
    serial : str, optional
        The camera's serial number: seeds its fixed patterns (default ``"0"``).

    Raises
    ------
    pydantic.ValidationError
        A value out of its range or of the wrong type.

    Examples
    --------
    >>> from rig.core import EmvaSpec
    >>> cam = EmvaSpec(quantum_efficiency=0.5, system_gain_dn_per_e=0.35, dark_noise_e=10.0,
    ...                saturation_capacity_e=11000.0, prnu_percent=0.8)
    >>> cam.dsnu_e, cam.prnu_percent, cam.serial
    (0.0, 0.8, '0')
    """

    quantum_efficiency: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)]  # eta
    system_gain_dn_per_e: Annotated[
        PositiveFloat, _within(None, 1000, "a gain above 1000 DN per electron is no camera's (electrons per DN?)")
    ]  # K
    dark_noise_e: Annotated[
        NonNegFloat, _within(None, 10_000, "a dark noise above 10 000 e- rms buries any signal (DN for e-?)")
    ]  # sigma_d, temporal
    saturation_capacity_e: Annotated[
        PositiveFloat, _within(None, 1e8, "no pixel holds 100 million electrons (photons or DN for e-?)")
    ]  # mu_e.sat
    dsnu_e: Annotated[NonNegFloat, _within(None, 10_000, "a DSNU above 10 000 e- buries any signal (DN for e-?)")] = (
        0.0  # DSNU1288, spatial sigma of the dark signal
    )
    prnu_percent: Annotated[float, Field(ge=0, lt=100, allow_inf_nan=False, strict=True)] = 0.0  # PRNU1288
    hot_pixel_fraction: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False, strict=True)] = 0.0
    hot_pixel_dark_e: Annotated[
        NonNegFloat, _within(None, 1e8, "no pixel holds 100 million electrons (DN for e-?)")
    ] = 0.0  # a hot pixel's extra dark signal per frame
    serial: Annotated[str, Field(strict=True)] = "0"  # seeds the fixed patterns


_Distortion = Annotated[FiniteFloat, _within(-10, 10, "a coefficient beyond +-10 folds the image over itself")]


class SensorSpec(_Model):
    """The camera's sensor after the optics: linear image (background 1) -> digital numbers.

    A pixel seeing the backlight collects ``exposure * full_well_e`` electrons on average; shot
    noise is Poisson in the electrons, read noise Gaussian; the gain maps full well to the top
    code of ``bit_depth`` bits.  Distortion is OpenCV's (k1, k2, p1, p2, k3) on the true camera.

    Parameters
    ----------
    exposure : float, optional
        The backlight's signal as a fraction of the full well, in (0, 1] (default 0.8).
    full_well_e : float, optional
        Electrons at saturation (default 10000; sets the shot noise).
    read_noise_e : float, optional
        Read noise, electrons rms (default 5).
    black_level_dn : float, optional
        Offset added before quantisation, DN (default 0).
    bit_depth : {8, 12, 16}, optional
        The camera's bits per pixel (default 12); the PNGs hold the DN as is.
    shot_noise : bool, optional
        Draw Poisson shot noise (default True).
    distortion : (5,) tuple of float, optional
        OpenCV (k1, k2, p1, p2, k3) of the true lens (default all 0).
    calibration_includes_distortion : bool, optional
        False: the pipeline is told the lens has none (default True).
    calibration_distortion : (5,) tuple of float, optional
        OpenCV (k1, k2, p1, p2, k3) the pipeline is told, when the machine's calibration of the
        lens differs from ``distortion`` (default: ``distortion`` itself, or five zeros when
        ``calibration_includes_distortion`` is false; given, that flag must stay true).
    emva : EmvaSpec, optional
        The camera's EMVA 1288 figures (``[sensor.emva]``): gain, dark noise, saturation
        capacity and the fixed patterns.  Given, it replaces ``full_well_e`` and
        ``read_noise_e`` (which must then stay at their defaults); absent (the default), those two and
        ``bit_depth`` imply the same linear model without fixed patterns
        (:func:`rig.sim.sensor_model`).

    Attributes
    ----------
    gain_dn_per_e : float
        DN per electron: ``emva.system_gain_dn_per_e``, else (2**bit_depth - 1) / full_well_e.
    calibrated_distortion : (5,) tuple of float
        OpenCV (k1, k2, p1, p2, k3) the pipeline is told (``calibration_distortion`` or its default).

    Raises
    ------
    pydantic.ValidationError
        A value out of its range, a bit depth other than 8, 12 or 16, a non-boolean flag, or
        ``full_well_e`` or ``read_noise_e`` off its default beside ``[sensor.emva]``.

    Examples
    --------
    >>> from rig.core import SensorSpec, load_rig
    >>> sensor = load_rig("default").sensor
    >>> sensor.bit_depth, round(sensor.gain_dn_per_e, 4)
    (12, 0.4095)
    >>> SensorSpec(bit_depth=16, full_well_e=65535.0).gain_dn_per_e
    1.0
    >>> lens = (-0.1, 0.05, 0.0, 0.0, 0.0)
    >>> SensorSpec(distortion=lens).calibrated_distortion
    (-0.1, 0.05, 0.0, 0.0, 0.0)
    >>> SensorSpec(distortion=lens, calibration_includes_distortion=False).calibrated_distortion
    (0.0, 0.0, 0.0, 0.0, 0.0)
    >>> SensorSpec(distortion=lens, calibration_distortion=(-0.09, 0.05, 0.0, 0.0, 0.0)).calibrated_distortion
    (-0.09, 0.05, 0.0, 0.0, 0.0)
    """

    # background / full well
    exposure: Annotated[PositiveFloat, _within(None, 1, "beyond the full well the backlight saturates")] = 0.8
    # electrons at saturation (sets the shot noise)
    full_well_e: Annotated[PositiveFloat, _within(None, 1e7, "no sensor pixel holds 10 million electrons")] = 10000.0
    read_noise_e: Annotated[NonNegFloat, _within(None, 1000, "read noise over 1000 e rms is no camera")] = 5.0  # rms
    # offset added before quantisation
    black_level_dn: Annotated[NonNegFloat, _within(None, 65535, "the top code of a 16-bit camera is 65535")] = 0.0
    bit_depth: Literal[8, 12, 16] = 12
    shot_noise: Annotated[bool, Field(strict=True)] = True
    distortion: tuple[_Distortion, _Distortion, _Distortion, _Distortion, _Distortion] = (0.0, 0.0, 0.0, 0.0, 0.0)
    # False: the pipeline is told there is none
    calibration_includes_distortion: Annotated[bool, Field(strict=True)] = True
    # the lens as calibrated; None: the true lens (zeros when the calibration does not include it)
    calibration_distortion: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    emva: EmvaSpec | None = None  # a camera's EMVA 1288 figures; None: full_well_e and read_noise_e

    @model_validator(mode="after")
    def _one_calibrated_lens(self) -> SensorSpec:
        if self.calibration_distortion is not None and not self.calibration_includes_distortion:
            raise ValueError(
                "calibration_distortion: a calibrated lens is given, so calibration_includes_distortion "
                "must stay true (leave out one of the two)"
            )
        return self

    @model_validator(mode="after")
    def _one_sensor_model(self) -> SensorSpec:
        if self.emva is not None:
            # at its default a first-model field is ignored (a copy of default.toml, a spec's own dump)
            for legacy, emva in (("full_well_e", "saturation_capacity_e"), ("read_noise_e", "dark_noise_e")):
                default = type(self).model_fields[legacy].default
                if getattr(self, legacy) != default:
                    raise ValueError(
                        f"{legacy}: [sensor.emva] gives the sensor; its {emva} replaces {legacy} "
                        f"(leave {legacy} out or at {default:g})"
                    )
        return self

    @property
    def calibrated_distortion(self) -> tuple[float, float, float, float, float]:
        """OpenCV (k1, k2, p1, p2, k3) the pipeline is told: ``calibration_distortion``, else the true
        ``distortion`` or, when the calibration does not include it, zeros."""
        if self.calibration_distortion is not None:
            return self.calibration_distortion
        return self.distortion if self.calibration_includes_distortion else (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def gain_dn_per_e(self) -> float:
        """DN per electron: EMVA's K, else full well maps to the top code, (2**bit_depth - 1) / full_well_e."""
        if self.emva is not None:
            return self.emva.system_gain_dn_per_e
        return (2**self.bit_depth - 1) / self.full_well_e


class RenderSpec(_Model):
    """How the rig's renders integrate a pixel (:class:`rig.render.RenderSettings`).

    Parameters
    ----------
    spp : int, optional
        Samples per pixel, positive (default 64; a square for ``multijitter`` and ``stratified``).
    sampler : {"multijitter", "stratified", "independent"}, optional
        Mitsuba's sampler (default ``multijitter``).

    Raises
    ------
    pydantic.ValidationError
        A count that is not a positive whole number, or an unknown sampler.

    Examples
    --------
    >>> from rig.core import RenderSpec, load_rig
    >>> load_rig("default").render
    RenderSpec(spp=64, sampler='multijitter')
    >>> RenderSpec(spp=16).sampler
    'multijitter'
    """

    spp: Annotated[PositiveInt, _within(None, 65536, "beyond 65536 samples a pixel a render only takes longer")] = 64
    sampler: Literal["multijitter", "stratified", "independent"] = "multijitter"


_WAVELENGTH_NM = _within(
    200, 2000, "a camera's light is 200 to 2000 nm, ultraviolet to short-wave infrared (um for nm?)"
)


class OpticsSpec(_Model):
    """The lens's diffraction and vignetting (``[optics]``; docs/specs.md, "Diffraction and vignetting").

    Parameters
    ----------
    diffraction : bool, optional
        Blur the renders by the incoherent Airy PSF of the camera's circular aperture (default
        false).  Needs ``camera.f_number`` > 0: the aperture that sets the depth of field sets the
        Airy pattern, at the working f-number F / D (camera constant over pupil diameter).
    wavelength_nm : float, optional
        The light's wavelength, nm, in [200, 2000] (default 550).
    wavelength_band_nm : (2,) tuple of float, optional
        (shortest, longest) wavelength of a flat spectrum, nm, each in [200, 2000], shortest
        first: the PSF is the band's average of the Airy patterns (default none: one wavelength).
        Given, it replaces ``wavelength_nm`` (which must then stay at its default).
    vignetting_cos4 : bool, optional
        Natural vignetting: the image's irradiance falls as cos^4 of the chief ray's field angle
        (default false).

    Raises
    ------
    pydantic.ValidationError
        A wavelength out of range, a band whose ends are not in order, ``wavelength_nm`` off its
        default beside a band, or a non-boolean flag.

    Examples
    --------
    >>> from rig.core import OpticsSpec, load_rig
    >>> load_rig("default").optics
    OpticsSpec(diffraction=False, wavelength_nm=550.0, wavelength_band_nm=None, vignetting_cos4=False)
    >>> OpticsSpec(diffraction=True, wavelength_band_nm=(450.0, 650.0)).wavelengths_nm(3)
    (450.0, 550.0, 650.0)
    """

    diffraction: Annotated[bool, Field(strict=True)] = False
    wavelength_nm: Annotated[FiniteFloat, _WAVELENGTH_NM] = 550.0
    wavelength_band_nm: (
        tuple[
            Annotated[FiniteFloat, _WAVELENGTH_NM],
            Annotated[FiniteFloat, _WAVELENGTH_NM],
        ]
        | None
    ) = None  # a flat spectrum over (shortest, longest)
    vignetting_cos4: Annotated[bool, Field(strict=True)] = False

    @model_validator(mode="after")
    def _one_spectrum(self) -> OpticsSpec:
        if self.wavelength_band_nm is not None:
            low, high = self.wavelength_band_nm
            if low > high:
                raise ValueError(f"wavelength_band_nm: shortest first (got {low:g}, {high:g})")
            default = type(self).model_fields["wavelength_nm"].default
            if self.wavelength_nm != default:
                raise ValueError(
                    f"wavelength_nm: wavelength_band_nm gives the spectrum (leave wavelength_nm out or at {default:g})"
                )
        return self

    def wavelengths_nm(self, count: int) -> tuple[float, ...]:
        """The spectrum's wavelengths, nm: ``wavelength_nm``, or ``count`` evenly spaced across the band."""
        if self.wavelength_band_nm is None:
            return (self.wavelength_nm,)
        return tuple(float(w) for w in np.linspace(*self.wavelength_band_nm, count))


class BacklightSpec(_Model):
    """The backlight's non-uniformity and the lens's veiling glare (``[backlight]``; docs/specs.md).

    Every field's default leaves the backlight uniform (radiance 1) and the lens glare-free.

    Parameters
    ----------
    falloff_at_corner : float, optional
        Smooth radial fall-off of the backlight's radiance about its centre: the fraction lost
        where the sensor's corner sees it (radiance 1 - falloff (rho / rho_corner)^2), in [0, 0.9]
        (default 0).
    texture_amplitude : float, optional
        The diffuser's texture: standard deviation of its multiplicative, band-limited noise, a
        fraction of the radiance, in [0, 0.2] (default 0).
    texture_scale_mm : float, optional
        The texture's correlation length l on the backlight, mm, in [0.05, 100] (default 2):
        correlation exp(-d^2 / (2 l^2)) at distance d.
    texture_seed : int, optional
        Seeds the texture (default 0): one backlight's texture is the same in every view and trial.
    veiling_glare_fraction : float, optional
        Veiling glare: this fraction of the sensor's mean backlight level is added to every pixel,
        in [0, 0.5] (default 0).

    Raises
    ------
    pydantic.ValidationError
        A value out of its range or of the wrong type.

    Examples
    --------
    >>> from rig.core import BacklightSpec, load_rig
    >>> load_rig("default").backlight.veiling_glare_fraction
    0.0
    >>> BacklightSpec(falloff_at_corner=0.05, texture_amplitude=0.01).texture_scale_mm
    2.0
    """

    falloff_at_corner: Annotated[
        FiniteFloat, _within(0, 0.9, "a backlight losing over 90 % to its corners leaves no contrast there")
    ] = 0.0
    texture_amplitude: Annotated[
        FiniteFloat, _within(0, 0.2, "a diffuser mottled beyond 20 % is not a diffuser (percent for a fraction?)")
    ] = 0.0
    texture_scale_mm: Annotated[
        FiniteFloat, _within(0.05, 100, "a diffuser's grain is 0.05 to 100 mm on the backlight (um for mm?)")
    ] = 2.0
    texture_seed: Annotated[int, Field(ge=0, strict=True)] = 0
    veiling_glare_fraction: Annotated[
        FiniteFloat,
        _within(0, 0.5, "glare above half the backlight washes the silhouettes out (percent for a fraction?)"),
    ] = 0.0

    @property
    def uniform(self) -> bool:
        """Whether the backlight is uniform and glare-free (every effect off)."""
        return self.falloff_at_corner == 0 and self.texture_amplitude == 0 and self.veiling_glare_fraction == 0


def _radial_fold(k1: float, k2: float, k3: float) -> float | None:
    """Where OpenCV's radial model r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6) (normalised radii) stops
    increasing: r_d at the first r > 0 where dr_d/dr = 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6 = 0, or
    None where it increases for every r.  Inside that distorted radius the model is one-to-one."""
    roots = np.roots([7.0 * k3, 5.0 * k2, 3.0 * k1, 1.0])  # in s = r^2; leading zeros dropped
    real = roots.real[(np.abs(roots.imag) <= 1e-12 * np.abs(roots)) & (roots.real > 0)]
    if not real.size:
        return None
    r = float(np.sqrt(real.min()))
    return r * (1.0 + k1 * r**2 + k2 * r**4 + k3 * r**6)


class RigSpec(_Model):
    """A whole rig: camera, axis, shooting angles, shaft, runout, grip, image errors, sensor and render.

    Read from ``scenes/rigs/NAME.toml`` by :func:`load_rig`; every table but ``[camera]`` and
    ``[shooting]`` has defaults.  Lengths in mm and angles in degrees, as the field names say.

    Parameters
    ----------
    name : str
        The rig's name (the file's stem when the TOML gives none).
    description : str, optional
        Free text.
    camera : CameraSpec
        ``focal_length_mm``, ``pixel_pitch_um``, ``resolution_px`` (width, height),
        ``principal_point_px`` (default the centre), ``distance_to_axis_mm`` (Lz), ``f_number``
        and ``focus_distance_mm`` (default Lz).
    axis : AxisSpec, optional
    shooting : ShootingSpec
    shaft : ShaftSpec, optional
    runout : RunoutSpec, optional
    grip : GripSpec, optional
    image : ImageSpec, optional
        Analytic mode's ``noise_um``, ``quantisation_px`` and ``model`` (``paper`` or ``round``).
    sensor : SensorSpec, optional
    render : RenderSpec, optional
    optics : OpticsSpec, optional
        Diffraction (needs ``camera.f_number`` > 0) and vignetting; default off.
    backlight : BacklightSpec, optional
        The backlight's fall-off and texture and the veiling glare; default uniform, no glare.

    Raises
    ------
    pydantic.ValidationError
        A missing table or field, an unknown field, a value out of its range, or a lens
        (``sensor.distortion``, ``sensor.calibration_distortion``) whose radial model folds inside
        the sensor (:func:`load_rig` reports it as a :class:`SpecError`).

    Examples
    --------
    >>> from rig.core import load_rig
    >>> rig = load_rig("default")
    >>> rig.name, rig.camera.resolution_px, rig.camera.distance_to_axis_mm
    ('default', (1280, 960), 121.0)
    >>> rig.model_copy(update={"name": "lab"}).name
    'lab'
    """

    name: str
    description: str = ""
    camera: CameraSpec
    axis: AxisSpec = AxisSpec()
    shooting: ShootingSpec
    shaft: ShaftSpec = ShaftSpec()
    runout: RunoutSpec = RunoutSpec()
    grip: GripSpec = GripSpec()
    image: ImageSpec = ImageSpec()
    sensor: SensorSpec = SensorSpec()
    render: RenderSpec = RenderSpec()
    optics: OpticsSpec = OpticsSpec()
    backlight: BacklightSpec = BacklightSpec()

    @model_validator(mode="after")
    def _diffraction_has_an_aperture(self) -> RigSpec:
        if self.optics.diffraction and self.camera.f_number <= 0:
            raise ValueError(
                "optics.diffraction: needs camera.f_number > 0 (the aperture sets the Airy pattern; 0 is a pinhole)"
            )
        return self

    @model_validator(mode="after")
    def _lens_inverts_over_the_sensor(self) -> RigSpec:
        cam = self.camera
        f_px = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
        (cx, cy), (width, height) = cam.principal_point, cam.resolution_px
        corner_px = max(np.hypot(u - cx, v - cy) for u in (0, width) for v in (0, height))
        lenses = {"sensor.distortion": self.sensor.distortion}
        if self.sensor.calibration_distortion is not None:
            lenses["sensor.calibration_distortion"] = self.sensor.calibration_distortion
        for field, (k1, k2, _, _, k3) in lenses.items():
            fold = _radial_fold(k1, k2, k3)
            if fold is not None and fold * f_px <= corner_px:
                raise ValueError(
                    f"{field}: the radial lens model folds {fold * f_px:.1f} px from the principal point "
                    f"(r_d(r) stops increasing there), inside the sensor, whose farthest corner is "
                    f"{corner_px:.1f} px away: the image cannot be undistorted there"
                )
        return self


_UNIT_HINTS = {
    "mm": "lengths are in mm",
    "deg": "angles are in degrees",
    "um": "this field is in µm",
    "px": "this field is in pixels",
}


def resolve(kind: str, name_or_path: str | os.PathLike) -> Path:
    """Path of a spec: a name looks in scenes/<kind>/, a path is taken as is."""
    text = str(name_or_path)
    if os.sep in text or "/" in text or text.endswith(".toml"):
        path = Path(text)
        if not _is_file(path):
            raise SpecError(path, "", "no such file")
        return path
    path = SCENES_DIR / kind / f"{text}.toml"
    if not _is_file(path):
        known = sorted(p.stem for p in (SCENES_DIR / kind).glob("*.toml"))
        raise SpecError(path, "", f"no {kind[:-1]} named '{text}' (known: {', '.join(known) or 'none'})")
    return path


def _is_file(path: Path) -> bool:
    """Whether ``path`` is a file; a name the OS refuses (too long, say) is a SpecError."""
    try:
        return path.is_file()
    except OSError as exc:
        raise SpecError(path, "", f"not a usable path ({(exc.strerror or str(exc)).lower()})") from None


def _field_name(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part not in ("function-after", "function-before") and not str(part).startswith("function"):
            out += ("." if out else "") + str(part)
    return out


def validation_reason(error: dict, model: type[BaseModel]) -> tuple[str, str]:
    """(field, reason) for one pydantic error, in the user's terms.

    A field given in the wrong unit (``pixel_pitch_mm`` for ``pixel_pitch_um``) is named as such;
    a value out of its range gets the bound and, for a field with a unit, the unit.

    Parameters
    ----------
    error : dict
        One entry of ``pydantic.ValidationError.errors()``.
    model : type of pydantic.BaseModel
        The model that was validated (for the known fields of the table at fault).

    Returns
    -------
    field : str
        Dotted path of the field (``camera.pixel_pitch_um``, ``pins[1]``); ``""`` for the whole spec.
    reason : str
        What is wrong, in one line.

    Examples
    --------
    >>> from pydantic import ValidationError
    >>> from rig.core import PinSpec, validation_reason
    >>> try:
    ...     PinSpec(name="P1", x_mm=0.0, z_mm=0.0, diameter_mm=-0.6, length_mm=8.0)
    ... except ValidationError as exc:
    ...     print(validation_reason(exc.errors()[0], PinSpec))
    ('diameter_mm', 'must be positive (got -0.6)')
    """
    field = _field_name(error["loc"])
    kind = error["type"]
    if kind == "missing":
        return field, "required field is missing"
    if kind == "extra_forbidden":
        leaf = field.rsplit(".", 1)[-1].split("[")[0]
        stem = re.sub(r"_[a-z]+$", "", leaf)
        known = _known_fields(model, error["loc"][:-1])
        # a unit suffix swapped for another: both names end in one ("runout_model" is not "runout" in a unit)
        same_stem = [k for k in known if re.sub(r"_[a-z]+$", "", k) == stem != k and k != leaf and stem != leaf]
        if same_stem:
            unit = same_stem[0].rsplit("_", 1)[-1]
            return field, f"wrong unit: expected {same_stem[0]} ({_UNIT_HINTS.get(unit, unit)})"
        return field, f"unknown field (allowed: {', '.join(sorted(known))})"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        ctx = error.get("ctx", {})
        bound = next(ctx[k] for k in ("gt", "ge", "lt", "le") if k in ctx)
        word = {
            "greater_than": f"> {bound}",
            "greater_than_equal": f">= {bound}",
            "less_than": f"< {bound}",
            "less_than_equal": f"<= {bound}",
        }[kind]
        if kind == "greater_than" and bound == 0:
            word = "positive"
        unit = _leaf_unit(field)
        hint = f"; {_UNIT_HINTS[unit]}" if unit in _UNIT_HINTS and word != "positive" else ""
        return field, f"must be {word} (got {error['input']!r}){hint}"
    if kind == "finite_number":
        return field, f"must be a finite number (got {error['input']!r})"
    if kind in ("int_parsing", "int_type", "int_from_float"):
        return field, f"expected a whole number (got {error['input']!r})"
    if kind in ("float_parsing", "float_type"):
        return field, f"expected a number (got {error['input']!r}); units belong in the field name"
    if kind in ("bool_parsing", "bool_type"):
        return field, f"expected true or false (got {error['input']!r})"
    if kind in ("string_type", "list_type", "tuple_type", "dict_type", "model_type", "model_attributes_type"):
        want = {
            "string_type": "a string",
            "list_type": "a list",
            "tuple_type": "a list",
            "dict_type": "a table",
            "model_type": "a table",
            "model_attributes_type": "a table",
        }[kind]
        return field, f"expected {want} (got {_short(error['input'])})"
    if kind in ("too_short", "too_long"):
        ctx = error.get("ctx", {})
        if kind == "too_short" and "min_length" in ctx:
            return field, f"needs at least {ctx['min_length']} entries (got {ctx.get('actual_length', '?')})"
        return field, f"has too many entries (at most {ctx.get('max_length', '?')})"
    if kind == "literal_error" and "expected" in error.get("ctx", {}):
        return field, f"must be {error['ctx']['expected']} (got {_short(error['input'])})"
    msg = error["msg"].removeprefix("Value error, ")
    if ": " in msg and not field:  # model-level check naming its own field
        field, msg = msg.split(": ", 1)
    elif ": " in msg and re.match(r"^[a-z_\[\]0-9.]+: ", msg):
        sub, msg = msg.split(": ", 1)
        field = f"{field}.{sub}" if field and not sub.startswith(field) else sub
    return field, msg


def _leaf_unit(field: str) -> str:
    """The unit suffix of a field name ("" when it has none): ``camera.pixel_pitch_um`` -> ``um``."""
    leaf = field.rsplit(".", 1)[-1].split("[")[0]
    return leaf.rsplit("_", 1)[-1] if "_" in leaf else ""


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _known_fields(model: type[BaseModel], loc: tuple) -> list[str]:
    for part in loc:
        if isinstance(part, int):
            continue
        info = model.model_fields.get(part)
        if info is None:
            return []
        ann = info.annotation
        inner = getattr(ann, "__args__", (ann,))
        sub = next((a for a in inner if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if sub is None:
            return []
        model = sub
    names = list(model.model_fields)
    if model is ComponentSpec:
        names.append("pin_defaults")
    return names


def _load(kind: str, model: type[BaseModel], name_or_path) -> BaseModel:
    path = resolve(kind, name_or_path)
    try:
        size = path.stat().st_size
        if size > MAX_SPEC_BYTES:  # refused before reading: a spec is a few kB
            raise SpecError(
                path, "", f"{size} bytes is too large for a spec (limit {MAX_SPEC_BYTES} bytes); is it the right file?"
            )
        raw = path.read_bytes()
    except OSError as exc:  # no permission, say
        raise SpecError(path, "", f"cannot be read ({(exc.strerror or str(exc)).lower()})") from None
    if not raw.strip():
        raise SpecError(path, "", "empty file")
    if b"\0" in raw:
        raise SpecError(path, "", "binary file (holds NUL bytes), not a TOML spec")
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SpecError(path, "", f"not UTF-8 text (byte {exc.start}): a binary file or another encoding") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(path, "", f"invalid TOML: {exc}") from None
    data.setdefault("name", path.stem)
    body = data.get("body")
    if kind == "components" and isinstance(body, dict) and isinstance(body.get("mesh"), str):
        body["mesh"] = str((path.parent / body["mesh"]).resolve())  # a mesh's path is the TOML's relative
    try:
        spec = model.model_validate(data)
    except ValidationError as exc:
        # a wrong unit shows as an unknown field plus a missing one: report the unknown field
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        field, reason = validation_reason(errors[0], model)
        raise SpecError(path, field, reason) from None
    object.__setattr__(spec, "_path", path)  # for error messages about the file later on
    return spec


def load_component(name_or_path) -> ComponentSpec:
    """Load and validate a component spec (a name in scenes/components/ or a path).

    Parameters
    ----------
    name_or_path : str or path-like
        A name (``table1-2pin`` is ``SCENES_DIR/components/table1-2pin.toml``) or, with a path
        separator or a ``.toml`` suffix, a file.  Lengths in mm in the file.

    Returns
    -------
    ComponentSpec
        The validated, frozen spec.

    Raises
    ------
    SpecError
        No such file or name (the known names are listed), a file over 1 MB, empty, binary, not
        UTF-8 or not TOML, or a field that is missing, unknown (a wrong unit suffix is named as
        such) or invalid; the message names the file and the field.

    Examples
    --------
    >>> from rig.core import SpecError, load_component
    >>> part = load_component("table1-2pin")
    >>> part.name, len(part.pins), part.pins[0].diameter_mm
    ('table1-2pin', 2, 0.6)
    >>> try:
    ...     load_component("no-such-part")
    ... except SpecError as exc:
    ...     print(exc.reason.split(" (")[0])
    no component named 'no-such-part'
    """
    return _load("components", ComponentSpec, name_or_path)


def load_rig(name_or_path) -> RigSpec:
    r"""Load and validate a rig spec (a name in scenes/rigs/ or a path).

    Parameters
    ----------
    name_or_path : str or path-like
        A name (``default`` is ``SCENES_DIR/rigs/default.toml``) or, with a path separator or a
        ``.toml`` suffix, a file.  Lengths in mm, angles in degrees in the file.

    Returns
    -------
    RigSpec
        The validated, frozen spec.

    Raises
    ------
    SpecError
        No such file or name, a file over 1 MB, empty, binary, not UTF-8 or not TOML, or a field
        that is missing, unknown (a wrong unit suffix is named as such) or invalid; the message
        names the file and the field.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.core import SpecError, load_rig
    >>> load_rig("default").camera.focal_length_mm
    16.0
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "lab.toml"
    ...     _ = path.write_text("[camera]\nfocal_length_mm = 16.0\npixel_pitch_mm = 0.0048\n")
    ...     try:
    ...         load_rig(path)
    ...     except SpecError as exc:
    ...         print(exc.field, "|", exc.reason)
    camera.pixel_pitch_mm | wrong unit: expected pixel_pitch_um (this field is in µm)
    """
    return _load("rigs", RigSpec, name_or_path)


def spec_path(spec: BaseModel) -> str:
    """The file a spec was loaded from (its name for specs built in code)."""
    return str(getattr(spec, "_path", spec.name))


def check_fits(component: ComponentSpec, rig: RigSpec) -> None:
    """Every nominal pin (its full width at the tip) stays inside the image at every shaft angle.

    The nominal layout (no grip offset) is turned through a full revolution in 0.25 deg steps
    and each pin's tip width projected with the rig's pinhole (no tilt).

    Parameters
    ----------
    component : ComponentSpec
    rig : RigSpec

    Returns
    -------
    None

    Raises
    ------
    SpecError
        Naming the component file and ``pins[i]``: the pin reaches the camera, or leaves the
        field of view at some shaft angle (the angle and the pixel coordinates are given).

    Examples
    --------
    >>> from rig.core import SpecError, check_fits, load_component, load_rig
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> check_fits(part, rig)
    >>> tele = rig.model_copy(update={"camera": rig.camera.model_copy(update={"focal_length_mm": 50.0})})
    >>> try:
    ...     check_fits(part, tele)
    ... except SpecError as exc:
    ...     print(exc.field, "|", exc.reason.split(" (")[0])
    pins[0] | pin P1 leaves the camera's field of view at shaft angle 12.25 deg
    """
    cam = rig.camera
    fx = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
    cx, cy = cam.principal_point
    width, height = cam.resolution_px
    angles = np.deg2rad(np.arange(0.0, 360.0, 0.25))
    for i, pin in enumerate(component.pins):
        x = pin.x_mm * np.cos(angles) + pin.z_mm * np.sin(angles)
        z = -pin.x_mm * np.sin(angles) + pin.z_mm * np.cos(angles) + cam.distance_to_axis_mm
        if np.any(z <= 2 * pin.reach_mm):
            raise SpecError(
                spec_path(component),
                f"pins[{i}]",
                f"pin {pin.name} reaches the camera (Lz = {cam.distance_to_axis_mm:g} mm)",
            )
        half = pin.reach_mm  # a prism's full width reaches its circumscribed circle
        u_lo = cx + fx * (x - half) / z
        u_hi = cx + fx * (x + half) / z
        v_tip = cy - fx * rig.grip.tip_y_mm / z
        bad = (u_lo < 0) | (u_hi > width) | (v_tip < 0) | (v_tip > height)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise SpecError(
                spec_path(component),
                f"pins[{i}]",
                f"pin {pin.name} leaves the camera's field of view at shaft angle {np.rad2deg(angles[k]):g} deg "
                f"(u {u_lo[k]:.1f}..{u_hi[k]:.1f}, v {v_tip[k]:.1f} px; image {width}x{height} of rig "
                f"{spec_path(rig)})",
            )


def check_value(model: type[BaseModel], field: str, value, name: str) -> None:
    """Refuse a value given for a spec field outside its file (a command-line flag overriding it)
    with the field's own type, bounds and reason.

    Parameters
    ----------
    model : type of pydantic.BaseModel
        The spec model that holds the field (:class:`ShaftSpec`, :class:`ImageSpec`, ...).
    field : str
        The field's name in ``model`` (``amplitude_deg``).
    value : object
        The value to check.
    name : str
        What the message names the value as (the flag: ``--angle-error-deg``).

    Returns
    -------
    None

    Raises
    ------
    UsageError
        The field would refuse the value: ``NAME: REASON``, the reason as a spec file would get it.

    Examples
    --------
    >>> from rig.core import ShaftSpec, UsageError, check_value
    >>> check_value(ShaftSpec, "amplitude_deg", 0.5, "--angle-error-deg")
    >>> try:
    ...     check_value(ShaftSpec, "amplitude_deg", 400.0, "--angle-error-deg")
    ... except UsageError as exc:
    ...     print(str(exc).split(":")[:2])
    ['--angle-error-deg', ' must be <= 90 (got 400.0)']
    """
    info = model.model_fields[field]
    try:
        TypeAdapter(Annotated[(info.annotation, *info.metadata)]).validate_python(value)
    except ValidationError as exc:
        _, reason = validation_reason({**exc.errors()[0], "loc": (field,)}, model)
        raise UsageError(f"{name}: {reason}") from None
