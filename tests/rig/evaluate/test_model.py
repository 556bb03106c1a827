"""What the pipeline is told of a part: the round model by default, the spec's sections when asked."""

import numpy as np
import pytest

from rig.core import PinSpec, UsageError, load_component, load_rig
from rig.evaluate import SECTION_SOURCES, layout_of, part_model
from rig.sim import rect_corners


def test_by_default_the_pipeline_keeps_its_round_model():
    part, rig = load_component("header-2x5-square"), load_rig("default")
    assert SECTION_SOURCES[0] == "round"
    assert layout_of(part).sections is None and part_model(part, rig).end_faces is None
    assert np.array_equal(layout_of(part).diameters, np.full(10, 0.64))  # the inscribed circles


@pytest.mark.parametrize("rotation_deg", [0.0, 17.0, -60.0])
def test_the_spec_sections_reach_as_far_as_the_rigs_corners(rotation_deg):
    pin = PinSpec(
        name="S", x_mm=0.0, z_mm=0.0, length_mm=6.0, section="rect", side_mm=(0.8, 0.5),
        section_rotation_deg=rotation_deg, tip="chamfered", tip_size_mm=0.1,
    )  # fmt: skip
    part = load_component("header-2x5-square").model_copy(update={"pins": [pin], "body": None})
    (section,) = layout_of(part, "spec").sections
    (face,) = part_model(part, load_rig("default"), "spec").end_faces
    phi = np.linspace(-np.pi, np.pi, 181)
    d = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    # the simulator's own corners (rig.sim.rect_corners), projected on each direction
    assert np.allclose(section.support_mm(d), (d @ rect_corners([pin])[0].T).max(axis=1), atol=1e-12)
    assert np.allclose(face.support_mm(d), (d @ rect_corners([pin], 0.1)[0].T).max(axis=1), atol=1e-12)


@pytest.mark.parametrize("tip, size, rim", [("flat", 0.0, 0.3), ("chamfered", 0.1, 0.2), ("rounded", 0.05, 0.25)])
def test_a_round_pins_end_face_is_its_section_less_the_tip_shape(tip, size, rim):
    pin = PinSpec(name="P", x_mm=0.0, z_mm=0.0, diameter_mm=0.6, length_mm=8.0, tip=tip, tip_size_mm=size)
    part = load_component("table1-2pin").model_copy(update={"pins": [pin]})
    (face,) = part_model(part, load_rig("default"), "spec").end_faces
    assert face.shape == "round" and face.radial_mm(np.array([1.0, 0.0])) == pytest.approx(rim)
    assert layout_of(part, "spec").sections[0].support_mm(np.array([0.0, 1.0])) == pytest.approx(0.3)


def test_an_unknown_source_is_refused_naming_the_choices():
    with pytest.raises(UsageError, match="unknown pin sections 'square' \\(choose from round, spec\\)"):
        layout_of(load_component("table1-2pin"), "square")
    with pytest.raises(UsageError, match="unknown pin sections"):
        part_model(load_component("table1-2pin"), load_rig("default"), "square")
