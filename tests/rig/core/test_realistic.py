"""The realistic rig and its parts: every value has its reason, every error source is on.

Every leaf field of `RigSpec` and `ComponentSpec` is classified below as an error source (with the
value that switches it off, the ideal) or as something else (geometry, a setting, a seed, with
why). A field added to the specs fails `test_every_field_is_classified` until it is classified,
and a new error source then fails `test_every_source_is_on` until the realistic rig (or its tin
parts) sets it to a non-ideal value.
"""

import re
import tomllib
import types
import typing
from pathlib import Path

import pytest
from pydantic import BaseModel

from rig.core import ComponentSpec, RigSpec, check_fits, load_component, load_rig

ROOT = Path(__file__).parents[3]
RIG_FILE = ROOT / "scenes/rigs/realistic.toml"
PART_FILES = [ROOT / "scenes/components/dp15-tin.toml", ROOT / "scenes/components/table1-4pin-tin.toml"]

# error source: its ideal (off) value
RIG_SOURCES = {
    "camera.f_number": 0.0,  # a pinhole: no defocus
    "axis.tilt_deg": (0.0, 0.0),
    "axis.calibration_error_deg": (0.0, 0.0),
    "shaft.model": "uniform",  # the papers' independent errors rather than a belt's
    "shaft.amplitude_deg": 0.0,
    "shaft.belt.windup_per_rev": 0.0,
    "shaft.belt.windup_spread": 0.0,
    "shaft.belt.backlash": 0.0,
    "shaft.belt.tooth_amplitude": 0.0,
    "shaft.belt.noise": 0.0,
    "runout.amplitude_um": 0.0,
    "grip.offset_mm": 0.0,
    "grip.rotation_deg": 0.0,
    "image.noise_um": 0.0,
    "image.quantisation_px": 0.0,
    "sensor.bit_depth": 16,
    "sensor.shot_noise": False,
    "sensor.distortion": (0.0, 0.0, 0.0, 0.0, 0.0),
    "sensor.calibration_distortion": None,  # None: calibrated to the true lens exactly
    "sensor.emva": None,  # None: no dark noise figures, no fixed patterns
    "sensor.emva.dark_noise_e": 0.0,
    "sensor.emva.dsnu_e": 0.0,
    "sensor.emva.prnu_percent": 0.0,
    "sensor.emva.hot_pixel_fraction": 0.0,
    "sensor.emva.hot_pixel_dark_e": 0.0,
    "optics.diffraction": False,
    "optics.vignetting_cos4": False,
    "backlight.falloff_at_corner": 0.0,
    "backlight.texture_amplitude": 0.0,
    "backlight.veiling_glare_fraction": 0.0,
}
RIG_OTHERS = {
    "name": "a label",
    "description": "a label",
    "camera.focal_length_mm": "geometry, told to the pipeline",
    "camera.pixel_pitch_um": "geometry, told to the pipeline",
    "camera.resolution_px": "geometry",
    "camera.principal_point_px": "geometry, told to the pipeline",
    "camera.distance_to_axis_mm": "geometry, told to the pipeline",
    "camera.focus_distance_mm": "where the lens focuses; f_number switches defocus on",
    "shooting.angles_deg": "the plan, not an error",
    "shaft.belt.tooth_period_deg": "the tooth term's period; tooth_amplitude is its size",
    "grip.model": "the law of the grip error; offset_mm and rotation_deg its size",
    "grip.tip_y_mm": "geometry",
    "grip.placement_tolerance_mm": "a stated tolerance the fits' checks allow, nothing drawn",
    "grip.placement_tolerance_deg": "a stated tolerance the fits' checks allow, nothing drawn",
    "runout.tolerance_um": "a stated tolerance the fits' checks allow, nothing drawn",
    "shaft.tolerance_deg": "a stated tolerance the fits' checks allow, nothing drawn",
    "image.model": "the law of analytic mode's image errors",
    "sensor.exposure": "a setting of the machine",
    "sensor.full_well_e": "replaced by sensor.emva",
    "sensor.read_noise_e": "replaced by sensor.emva",
    "sensor.black_level_dn": "an offset the pipeline knows",
    "sensor.calibration_includes_distortion": "whether the lens is calibrated; its residual is calibration_distortion",
    "sensor.emva.quantum_efficiency": "the images do not depend on it",
    "sensor.emva.system_gain_dn_per_e": "the DN scale",
    "sensor.emva.saturation_capacity_e": "with exposure, the shot noise's level; shot_noise is the source",
    "sensor.emva.serial": "seeds the fixed patterns",
    "render.spp": "the renderer's accuracy, not the hardware's",
    "render.sampler": "the renderer's sample pattern",
    "optics.wavelength_nm": "the PSF's width; diffraction is the source",
    "optics.wavelength_band_nm": "the PSF's width; diffraction is the source",
    "backlight.texture_scale_mm": "the texture's correlation length; texture_amplitude is its size",
    "backlight.texture_seed": "seeds the texture",
}
PIN_SOURCES = {
    "pins.tilt_bound_deg": 0.0,
    "pins.diameter_tolerance_mm": 0.0,
    "pins.out_of_round_ratio": 1.0,
    "pins.finish": "black",
}
COMPONENT_OTHERS = {
    "name": "a label",
    "description": "a label",
    "pins.name": "a label",
    "pins.x_mm": "the layout",
    "pins.z_mm": "the layout",
    "pins.diameter_mm": "the nominal size, told to the pipeline",
    "pins.length_mm": "geometry",
    "pins.bend_tolerance_deg": "a stated tolerance the fits' checks allow, nothing drawn",
    "pins.tip": "geometry",
    "pins.tip_size_mm": "geometry",
    "pins.roughness_alpha": "the tin's roughness; finish is the source",
    "body.center_mm": "geometry",
    "body.size_mm": "geometry",
    "body.height_mm": "geometry",
    "pins.section": "geometry: the cross-section's shape",
    "pins.side_mm": "geometry: a prism's sides",
    "pins.section_rotation_deg": "geometry: a prism's turn",
    "body.mesh": "geometry: the body as a mesh file",
    "body.mesh_scale": "geometry: the mesh file's unit",
    "body.mesh_offset_mm": "geometry: the mesh's placement",
    "body.mesh_rotation_deg": "geometry: the mesh's placement",
    "body.mesh_sha256": "the mesh file's checksum",
}


def _models(annotation) -> list[type[BaseModel]]:
    """The pydantic models an annotation holds: itself, an Optional's, a list's items."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType, list, typing.Annotated):
        return [m for arg in typing.get_args(annotation) for m in _models(arg)]
    return []


def _paths(model: type[BaseModel], prefix: str = "") -> set[str]:
    """Every field of a model, dotted, nested models both as themselves and through their fields."""
    out = set()
    for name, field in model.model_fields.items():
        path = prefix + name
        nested = _models(field.annotation)
        if nested:
            for sub in nested:
                out |= _paths(sub, path + ".")
            if type(None) in typing.get_args(field.annotation):
                out.add(path)  # an optional table is itself a switch
        else:
            out.add(path)
    return out


def _get(spec, path: str):
    for part in path.split("."):
        spec = getattr(spec, part)
    return spec


def test_every_field_is_classified():
    assert _paths(RigSpec) == set(RIG_SOURCES) | set(RIG_OTHERS)
    assert _paths(ComponentSpec) == set(PIN_SOURCES) | set(COMPONENT_OTHERS)
    assert not set(RIG_SOURCES) & set(RIG_OTHERS)
    assert not set(PIN_SOURCES) & set(COMPONENT_OTHERS)


def test_every_source_is_on():
    rig = load_rig(str(RIG_FILE))
    off = [path for path, ideal in RIG_SOURCES.items() if _get(rig, path) == ideal]
    assert not off, f"realistic.toml leaves these sources ideal: {off}"
    assert rig.sensor.calibration_distortion != rig.sensor.distortion  # a residual, not a perfect calibration
    for file in PART_FILES:
        part = load_component(str(file))
        check_fits(part, rig)
        for pin in part.pins:
            off = [path for path, ideal in PIN_SOURCES.items() if getattr(pin, path.split(".")[1]) == ideal]
            assert not off, f"{file.name} pin {pin.name} leaves these sources ideal: {off}"


_VALUE_LINE = re.compile(r"^\s*[A-Za-z_][A-Za-z0-9_]*\s*=")
_REASONED = re.compile(r"^\s*[A-Za-z_][A-Za-z0-9_]*\s*=\s*[^#]+?\s+#\s*\S.{5,}$")


def _leaves(table: dict) -> int:
    return sum(_leaves(v) if isinstance(v, dict) else 1 for v in table.values())


@pytest.mark.parametrize("file", [RIG_FILE], ids=lambda f: f.name)
def test_every_rig_value_has_its_reason(file):
    lines = file.read_text().splitlines()
    values = [line for line in lines if _VALUE_LINE.match(line)]
    bare = [line for line in values if not _REASONED.match(line) and not line.startswith(("name =", "description ="))]
    assert not bare, f"{file.name}: values without a reason: {bare}"
    # one value a line: no value hides on a continuation line without its own comment
    assert len(values) == _leaves(tomllib.loads(file.read_text()))


@pytest.mark.parametrize("file", PART_FILES, ids=lambda f: f.name)
def test_every_pin_default_has_its_reason(file):
    text = file.read_text()
    table = text.split("[pin_defaults]\n", 1)[1].split("\n\n", 1)[0].splitlines()
    assert len(table) == len(tomllib.loads(text)["pin_defaults"])
    bare = [line for line in table if not _REASONED.match(line)]
    assert not bare, f"{file.name}: pin defaults without a reason: {bare}"
