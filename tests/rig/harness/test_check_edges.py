"""rig check-edges on a tiny render: operators against the analytic tangent projection."""

import pytest

from rig.harness import check_edges


@pytest.mark.render
def test_area_operator_is_unbiased_on_renders_and_is_picked(default_rig):
    out = check_edges(default_rig, spps=(16,), bit_depths=(12,), rows=6)
    assert set(out["operators"]) == {"moment", "area", "crossing"}
    assert out["operator"] == min(out["operators"], key=lambda op: out["operators"][op]["max_abs_bias_px"])
    # box-filtered renders: the area operator's bias is the render's own (<= 0.005 px, rig check-render)
    # plus its sampling noise at 16 spp and a few hundred edges
    assert out["operators"]["area"]["max_abs_bias_px"] < 0.01
    for s in out["settings"]:
        assert s["samples"] > 50
        assert s["std_px"] < 0.2  # every edge matched to its own analytic line, none to a neighbour
