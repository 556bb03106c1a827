"""PNG crops of DP15's three planned views that the old crowding rule flagged merged (docs/pipeline.md).

Usage: ``python scripts/crowding_crops.py [OUT]`` (default ``docs/img``).  Renders trial 1 view 1,
trial 6 view 2 and trial 26 view 5 of ``rig validate --component dp15 --angles auto`` (seed 0,
default rig; bit for bit the views rig render writes) and writes per view a crop around the pin pair,
4x enlarged, normalised grey, with the pair's true silhouette edges in green and the nominal
prediction shifted by the view's common shift (what the crowding rule compares with the
silhouettes) in red: the red of one pin reaches into the other's silhouette, the green shows the
bright gap between them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np

from pipeline.camera import project, rotate_about_axis, to_camera
from pipeline.edges import normalise
from rig.core import load_component, load_rig, round_trip
from rig.data import pipeline_entries, truth_payload
from rig.evaluate import manifest_calibration, part_model, view_features
from rig.render import MitsubaRenderer, RenderSettings, render_view
from rig.sim import Camera, commanded_angles, crop_window, describe_scene

VIEWS = [(1, 1, "A7", "B7"), (6, 2, "A8", "B7"), (26, 5, "A1", "B1")]
SCALE = 4


def main(out: Path) -> None:
    component, rig = load_component("dp15"), load_rig("default")
    commanded = commanded_angles("auto", component, rig)
    truth = round_trip(truth_payload(component, rig, np.deg2rad(commanded), 0, 30))
    window = crop_window(component, rig)
    manifest = round_trip(pipeline_entries(component, rig, commanded, window))
    calibration, model = manifest_calibration(manifest), part_model(component, rig)
    settings = RenderSettings(spp=rig.render.spp, sampler=rig.render.sampler)
    renderer = MitsubaRenderer(describe_scene(component, rig), settings, verbose=False)
    x0, y0 = window[:2]
    out.mkdir(parents=True, exist_ok=True)
    for trial, view, *pair in VIEWS:
        tt = truth["trials"][trial]
        dn, _ = render_view(renderer, rig, Camera.from_spec(rig), tt, window, 0, trial, view)
        features = view_features([dn], {**manifest, "commanded_deg": [commanded[view]]}, calibration, model)[0]
        pins = [model.names.index(p) for p in pair]
        edges = np.array([tt["views"][view]["pins"][i]["edges_L_uv"] for i in pins])[:, :, 0] - x0
        tips_v = np.array([tt["views"][view]["pins"][i]["tip_center_uv"][1] for i in pins]) - y0
        nominal = rotate_about_axis(model.nominal_tips_mm(), np.deg2rad(commanded[view]))
        half = calibration.focal_length_px * model.diameters_mm / (2 * to_camera(calibration, nominal)[:, 2])
        shifted_u = project(calibration, nominal)[:, 0] + features.shift_px[0] - x0
        c0, c1 = int(edges.min()) - 8, int(np.ceil(edges.max())) + 8
        r0, r1 = int(tips_v.max()) - 50, int(tips_v.max()) + 8
        grey = np.clip(normalise(dn, manifest["image"]["black_level_dn"], manifest["image"]["background_dn"]), 0, 1)
        crop = (255 * grey[r0:r1, c0:c1]).astype(np.uint8)
        big = cv2.resize(crop, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)
        big = cv2.cvtColor(big, cv2.COLOR_GRAY2BGR)
        for k, i in enumerate(pins):
            for u, colour, top in (
                *((e, (0, 200, 0), 0) for e in edges[k]),
                *((shifted_u[i] + s * half[i], (0, 0, 255), (r1 - r0) // 2) for s in (-1, 1)),
            ):
                x = int(round((u - c0) * SCALE))
                cv2.line(big, (x, top * SCALE), (x, (r1 - r0) * SCALE - 1), colour, 1)
        name = out / f"crowding-dp15-t{trial:02d}v{view}.png"
        cv2.imwrite(str(name), big)
        print(f"{name}: {pair[0]}, {pair[1]}; merged {[model.names[i] for i in np.flatnonzero(features.merged)]}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("docs/img"))
