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
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ._errors import SpecError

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
    "SensorSpec",
    "RenderSpec",
    "RigSpec",
    "resolve",
    "validation_reason",
    "load_component",
    "load_rig",
    "spec_path",
    "check_fits",
]

SCENES_DIR = Path(os.environ.get("RIG_SCENES", Path(__file__).resolve().parents[2] / "scenes"))


# strict: a bool or a string is not a number (pydantic's lax mode would read true as 1.0)
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)]


NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]


FiniteFloat = Annotated[float, Field(allow_inf_nan=False, strict=True)]


PositiveInt = Annotated[int, Field(gt=0, strict=True)]


# plausible ranges: a value outside them is almost always in the wrong unit (mm for um, rad for deg)
TiltDeg = Annotated[float, Field(ge=-45, le=45, allow_inf_nan=False, strict=True)]


AngleDeg = Annotated[float, Field(ge=-360, le=720, allow_inf_nan=False, strict=True)]


MAX_SPEC_BYTES = 1 << 20  # a spec is a few kB; anything over 1 MB is the wrong file


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PinSpec(_Model):
    name: str
    x_mm: FiniteFloat
    z_mm: FiniteFloat
    diameter_mm: Annotated[float, Field(gt=0, le=20, allow_inf_nan=False, strict=True)]
    length_mm: Annotated[float, Field(gt=0, le=500, allow_inf_nan=False, strict=True)]
    tip: Literal["flat", "chamfered", "rounded"] = "flat"
    tip_size_mm: NonNegFloat = 0.0  # chamfer leg or fillet radius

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
        return self


class BodySpec(_Model):
    """Box the pins stand out of; its bottom face is at the pins' root (tip + length)."""

    center_mm: tuple[FiniteFloat, FiniteFloat]  # (x, z) in the component frame
    size_mm: tuple[PositiveFloat, PositiveFloat]  # (x, z) extent
    height_mm: PositiveFloat


class ComponentSpec(_Model):
    """A through-hole part: pins in the component frame (x, z; the gripper's axis at the origin)."""

    name: str
    description: str = ""
    pins: list[PinSpec] = Field(min_length=1)
    body: BodySpec

    @model_validator(mode="before")
    @classmethod
    def _apply_pin_defaults(cls, data):
        if isinstance(data, dict) and isinstance(data.get("pins"), list):
            defaults = data.pop("pin_defaults", {}) or {}
            if not isinstance(defaults, dict):
                raise ValueError("pin_defaults: must be a table")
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
                gap = math.hypot(a.x_mm - b.x_mm, a.z_mm - b.z_mm) - (a.diameter_mm + b.diameter_mm) / 2
                if gap <= 0:
                    raise ValueError(
                        f"pins[{j}]: pin {b.name} overlaps pin {a.name} "
                        f"(centres {math.hypot(a.x_mm - b.x_mm, a.z_mm - b.z_mm):.3f} mm apart)"
                    )
        # a pin stands out of the body's bottom face or (a synthetic target) clear of it, never
        # across the body's edge, where the box would cut into the pin
        (cx, cz), (sx, sz) = self.body.center_mm, self.body.size_mm
        for i, p in enumerate(self.pins):
            r = p.diameter_mm / 2
            inside = abs(p.x_mm - cx) + r <= sx / 2 and abs(p.z_mm - cz) + r <= sz / 2
            outside = math.hypot(max(abs(p.x_mm - cx) - sx / 2, 0.0), max(abs(p.z_mm - cz) - sz / 2, 0.0)) >= r
            if not (inside or outside):
                raise ValueError(
                    f"pins[{i}]: pin {p.name} (x {p.x_mm:g}, z {p.z_mm:g}, radius {r:g} mm) overlaps "
                    f"the body's edge (body x {cx:g} +- {sx / 2:g}, z {cz:g} +- {sz / 2:g} mm)"
                )
        return self

    @property
    def layout_xz_mm(self) -> np.ndarray:
        """Nominal pin centres (N, 2), (x, z) in mm."""
        return np.array([[p.x_mm, p.z_mm] for p in self.pins])

    @property
    def diameters_mm(self) -> np.ndarray:
        return np.array([p.diameter_mm for p in self.pins])


class CameraSpec(_Model):
    focal_length_mm: PositiveFloat
    pixel_pitch_um: Annotated[float, Field(ge=0.5, le=100, allow_inf_nan=False, strict=True)]
    resolution_px: tuple[PositiveInt, PositiveInt]
    principal_point_px: tuple[FiniteFloat, FiniteFloat] | None = None  # default: sensor centre
    distance_to_axis_mm: PositiveFloat  # Lz
    f_number: NonNegFloat = 0.0  # 0: pinhole (no depth of field)
    focus_distance_mm: PositiveFloat | None = None  # default: Lz

    @property
    def principal_point(self) -> tuple[float, float]:
        if self.principal_point_px is not None:
            return self.principal_point_px
        return (self.resolution_px[0] / 2, self.resolution_px[1] / 2)


class AxisSpec(_Model):
    tilt_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)  # true (alpha, beta)
    calibration_error_deg: tuple[TiltDeg, TiltDeg] = (0.0, 0.0)  # calibrated - true


class ShootingSpec(_Model):
    angles_deg: list[AngleDeg] = Field(min_length=2)


class BeltSpec(_Model):
    """Belt-drive error terms, each a fraction of the shaft's amplitude_deg."""

    windup_per_rev: FiniteFloat = 0.6  # elastic lag per revolution of travel
    windup_spread: NonNegFloat = 0.3  # trial-to-trial relative spread of the wind-up (uniform +-)
    backlash: NonNegFloat = 0.2  # lost motion after a reversal of direction
    tooth_amplitude: NonNegFloat = 0.15  # tooth-periodic term
    tooth_period_deg: PositiveFloat = 9.0  # shaft angle per belt tooth
    noise: NonNegFloat = 0.05  # per-view random part, standard deviation


class ShaftSpec(_Model):
    model: Literal["uniform", "normal", "belt"] = "uniform"
    amplitude_deg: Annotated[float, Field(ge=0, le=90, allow_inf_nan=False, strict=True)] = 0.5
    belt: BeltSpec = BeltSpec()


class RunoutSpec(_Model):
    amplitude_um: NonNegFloat = 5.0  # per view the centre moves by U[0, A] in a random direction


class GripSpec(_Model):
    offset_mm: NonNegFloat = 1.0  # bound on the x and z offsets
    # bound on the rotation about the axis
    rotation_deg: Annotated[float, Field(ge=0, le=180, allow_inf_nan=False, strict=True)] = 1.0
    model: Literal["normal", "uniform"] = "normal"  # normal: bound x N(0, 1/3) as in paper 000
    tip_y_mm: FiniteFloat = -5.0  # height of the pin tips relative to plane A


class ImageSpec(_Model):
    noise_um: NonNegFloat = 1.2  # image noise amplitude at the sensor
    quantisation_px: NonNegFloat = 0.2  # edge-localisation resolution
    model: Literal["paper", "round"] = "paper"  # paper: amplitude x N(0, 1/3); round: to the grid


class SensorSpec(_Model):
    """The camera's sensor after the optics: linear image (background 1) -> digital numbers.

    A pixel seeing the backlight collects ``exposure * full_well_e`` electrons on average; shot
    noise is Poisson in the electrons, read noise Gaussian; the gain maps full well to the top
    code of ``bit_depth`` bits.  Distortion is OpenCV's (k1, k2, p1, p2, k3) on the true camera.
    """

    exposure: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)] = 0.8  # background / full well
    full_well_e: PositiveFloat = 10000.0  # electrons at saturation (sets the shot noise)
    read_noise_e: NonNegFloat = 5.0  # electrons rms
    black_level_dn: NonNegFloat = 0.0  # offset added before quantisation
    bit_depth: Literal[8, 12, 16] = 12
    shot_noise: Annotated[bool, Field(strict=True)] = True
    distortion: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 0.0, 0.0, 0.0)
    # False: the pipeline is told there is none
    calibration_includes_distortion: Annotated[bool, Field(strict=True)] = True

    @property
    def gain_dn_per_e(self) -> float:
        return (2**self.bit_depth - 1) / self.full_well_e


class RenderSpec(_Model):
    """How the rig's renders integrate a pixel (:class:`rig.render.RenderSettings`)."""

    spp: PositiveInt = 64
    sampler: Literal["multijitter", "stratified", "independent"] = "multijitter"


class RigSpec(_Model):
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
        if not path.is_file():
            raise SpecError(path, "", "no such file")
        return path
    path = SCENES_DIR / kind / f"{text}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in (SCENES_DIR / kind).glob("*.toml"))
        raise SpecError(path, "", f"no {kind[:-1]} named '{text}' (known: {', '.join(known) or 'none'})")
    return path


def _field_name(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part not in ("function-after", "function-before") and not str(part).startswith("function"):
            out += ("." if out else "") + str(part)
    return out


def validation_reason(error: dict, model: type[BaseModel]) -> tuple[str, str]:
    """(field, reason) for one pydantic error, in the user's terms."""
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
    size = path.stat().st_size
    if size > MAX_SPEC_BYTES:  # refused before reading: a spec is a few kB
        raise SpecError(
            path, "", f"{size} bytes is too large for a spec (limit {MAX_SPEC_BYTES} bytes); is it the right file?"
        )
    raw = path.read_bytes()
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
    """Load and validate a component spec (a name in scenes/components/ or a path)."""
    return _load("components", ComponentSpec, name_or_path)


def load_rig(name_or_path) -> RigSpec:
    """Load and validate a rig spec (a name in scenes/rigs/ or a path)."""
    return _load("rigs", RigSpec, name_or_path)


def spec_path(spec: BaseModel) -> str:
    """The file a spec was loaded from (its name for specs built in code)."""
    return str(getattr(spec, "_path", spec.name))


def check_fits(component: ComponentSpec, rig: RigSpec) -> None:
    """Every nominal pin (its full width at the tip) stays inside the image at every shaft angle.

    Raises SpecError naming the component file and the pin.
    """
    cam = rig.camera
    fx = cam.focal_length_mm / (cam.pixel_pitch_um * 1e-3)
    cx, cy = cam.principal_point
    width, height = cam.resolution_px
    angles = np.deg2rad(np.arange(0.0, 360.0, 0.25))
    for i, pin in enumerate(component.pins):
        x = pin.x_mm * np.cos(angles) + pin.z_mm * np.sin(angles)
        z = -pin.x_mm * np.sin(angles) + pin.z_mm * np.cos(angles) + cam.distance_to_axis_mm
        if np.any(z <= pin.diameter_mm):
            raise SpecError(
                spec_path(component),
                f"pins[{i}]",
                f"pin {pin.name} reaches the camera (Lz = {cam.distance_to_axis_mm:g} mm)",
            )
        half = pin.diameter_mm / 2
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
