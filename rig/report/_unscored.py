"""``rig report`` of a dataset without truth (``rig import``'s camera images) after ``rig estimate``.

Nothing is scored: the page shows what the pipeline concluded from the images alone.  Per pose
method the estimated tips (frame R at the first view's pose, mm) and each view's fit residual:
the RMS over the pins the fit used of the tip feature minus the estimated tip projected at the
fitted view angle (px).  With ``estimates-envelope.json``, each view of the first trial drawn
with line L, the interval every pin's envelope circle (centre and inscribed radius) covers on it
at that view, and the projected tips of the first pose method.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.camera import project, rotate_about_axis
from pipeline.features import line_L
from rig.core import COLOURS, figure_png, pyplot
from rig.data import read_png
from rig.evaluate import ESTIMATORS, manifest_calibration

from ._common import Report, failure_section, provenance_section
from ._html import image, num, paragraph, section, table, text_cell

__all__ = ["view_residuals_px", "unscored_report"]

NOTHING_SCORED = (
    "Nothing is scored: this dataset has no truth.json (its images came from a camera, through rig import), "
    "so the tips below are the pipeline's estimates, not errors against known positions."
)


def view_residuals_px(record: dict, calibration) -> np.ndarray:
    """Per view the RMS over the fitted pins of (tip feature - projected estimate), px (NaN where
    no pin of the view entered the fit, or the trial has no estimate)."""
    k = len(record["valid"])
    if record.get("tips_mm") is None or record.get("view_angles_rad") is None:
        return np.full(k, np.nan)
    tips = np.asarray(record["tips_mm"], float)
    angles = np.asarray([np.nan if a is None else a for a in record["view_angles_rad"]], float)
    obs = np.asarray(record["tips_uv"], float)
    valid = np.asarray(record["valid"], bool)
    out = np.full(k, np.nan)
    for view in range(k):
        if not valid[view].any() or not np.isfinite(angles[view]):
            continue
        predicted = project(calibration, rotate_about_axis(tips, angles[view]))
        d = obs[view, valid[view]] - predicted[valid[view]]
        out[view] = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
    return out


def _tips_table(method: str, est: dict, names: list[str]) -> str:
    rows = []
    for t in est["trials"]:
        tips = t.get("tips_mm")
        for p, name in enumerate(names):
            cells = [text_cell(t["trial"] if p == 0 else ""), text_cell(name)]
            if tips is None:
                cells += [
                    text_cell(f"no estimate: {t.get('reason') or t.get('error')}", bad=True),
                    num(None),
                    num(None),
                ]
            else:
                cells += [
                    num(v, f"estimates.{method}.{t['trial']}.{p}.{i}", signed=True) for i, v in enumerate(tips[p])
                ]
            rows.append(cells)
    return (
        f"<details{' open' if len(rows) <= 16 else ''}><summary><b>{method}</b>: {len(est['trials'])} trials, "
        f"{est['failures']} without an estimate</summary>"
        + table(["trial", "pin", "x (mm)", "y (mm)", "z (mm)"], rows, "frame R at the first view's pose")
        + "</details>"
    )


def _residual_table(method: str, est: dict, calibration, views: int) -> str:
    rows = []
    for t in est["trials"]:
        r = view_residuals_px(t, calibration)
        rows.append(
            [text_cell(t["trial"])]
            + [num(None if np.isnan(v) else v, f"residuals.{method}.{t['trial']}.{k}", 3) for k, v in enumerate(r)]
            + [num(t.get("rms_px"), digits=3)]
        )
    return (
        f"<details{' open' if len(rows) <= 16 else ''}><summary><b>{method}</b></summary>"
        + table(
            ["trial"] + [f"view {k} (px)" for k in range(views)] + ["fit rms (px)"],
            rows,
            "per view: RMS over the pins the fit used of the tip feature minus the estimated tip projected "
            "at the fitted view angle; '-': no pin of that view entered the fit",
        )
        + "</details>"
    )


def _envelope_png(folder: Path, manifest: dict, calibration, envelope: dict, pose: dict | None, names) -> bytes:
    """The first trial's views with line L, each pin's envelope interval on it and the projected tips."""
    plt = pyplot()
    x0, y0, w, h = manifest["image"]["window_px"]
    black, background = manifest["image"]["black_level_dn"], manifest["image"]["background_dn"]
    files = manifest["views"][0]["files"]
    env = envelope["trials"][0]
    fig, axes = plt.subplots(len(files), 1, figsize=(7.0, 7.0 * h / w * len(files) + 0.4), squeeze=False)
    v0, slope = line_L(calibration)
    cx = calibration.principal_point_px[0]
    circle = np.linspace(0.0, 2 * np.pi, 181)
    for k, (ax, name) in enumerate(zip(axes[:, 0], files)):
        dn = read_png(folder / name).astype(float)
        ax.imshow((dn - black) / (background - black), cmap="gray", vmin=0, vmax=1.2, extent=(x0, x0 + w, y0 + h, y0))
        u = np.array([x0, x0 + w], float)
        ax.plot(u, v0 + slope * (u - cx), color="#999", lw=0.6)
        angle = np.deg2rad(env["view_angles_deg"][k]) if env.get("view_angles_deg") else None
        if env.get("centres_xz_mm") is not None and angle is not None and np.isfinite(angle):
            for p, ((cxz, czz), r) in enumerate(zip(env["centres_xz_mm"], env["radii_mm"])):
                if r is None or not np.isfinite(cxz):
                    continue
                ring = np.stack([cxz + r * np.sin(circle), np.zeros_like(circle), czz + r * np.cos(circle)], axis=1)
                us = project(calibration, rotate_about_axis(ring, angle))[:, 0]
                lo, hi = float(us.min()), float(us.max())
                vs = v0 + slope * (np.array([lo, hi]) - cx)
                ax.plot([lo, hi], vs, color=COLOURS[p % len(COLOURS)], lw=3, solid_capstyle="butt")
        if pose is not None and pose["trials"][0].get("tips_mm") is not None:
            a = pose["trials"][0]["view_angles_rad"][k]
            if a is not None and np.isfinite(a):
                uv = project(calibration, rotate_about_axis(np.asarray(pose["trials"][0]["tips_mm"], float), a))
                ax.scatter(uv[:, 0], uv[:, 1], marker="+", s=40, color="#d62728", lw=1)
        ax.set_xlim(x0, x0 + w)
        ax.set_ylim(y0 + h, y0)
        ax.set_title(f"view {k}, commanded {manifest['commanded_deg'][k]:g} deg", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle(
        "trial 0: envelope intervals on line L (coloured, one per pin"
        + (f": {', '.join(names)}" if len(names) <= 8 else "")
        + "), projected tips (+), sensor px",
        fontsize=8,
    )
    fig.tight_layout()
    return figure_png(fig)


def unscored_report(folder: Path, manifest: dict, component, rig, estimates: dict) -> Report:
    """The page of a dataset without truth (see the module docstring)."""
    calibration = manifest_calibration(manifest)
    names = [p.name for p in component.pins]
    views = len(manifest["commanded_deg"])
    settings = manifest["settings"]
    trials = len(manifest["views"])
    pose = [m for m in ESTIMATORS if m in estimates]
    subtitle = [
        f"dataset {folder}: {trials} trials x {views} views from {settings.get('images_dir', '?')}, commanded "
        + ", ".join(f"{a:g}" for a in manifest["commanded_deg"])
        + " deg",
        f"methods {', '.join(estimates) or 'none'}; no truth.json: nothing is scored",
    ]
    sections = [section("Nothing is scored", paragraph(NOTHING_SCORED), "unscored")]
    if not estimates:
        sections.append(
            section("Estimates", paragraph(f"No estimates yet: run rig estimate {folder} --method METHOD."), "tips")
        )
    if pose:
        sections.append(section("Estimated tips", "\n".join(_tips_table(m, estimates[m], names) for m in pose), "tips"))
        sections.append(
            section(
                "Fit residuals per view",
                "\n".join(_residual_table(m, estimates[m], calibration, views) for m in pose),
                "residuals",
            )
        )
    if "envelope" in estimates:
        env = estimates["envelope"]
        rows = []
        for t in env["trials"]:
            for p, name in enumerate(names):
                c = t["centres_xz_mm"][p] if t.get("centres_xz_mm") is not None else None
                rows.append(
                    [text_cell(t["trial"] if p == 0 else ""), text_cell(name)]
                    + ([num(c[0], signed=True), num(c[1], signed=True)] if c else [num(None), num(None)])
                    + [
                        num(t["radii_mm"][p] if t.get("radii_mm") else None),
                        text_cell(t["status"][p] if t.get("status") else "-"),
                    ]
                )
        body = table(["trial", "pin", "centre x (mm)", "centre z (mm)", "radius (mm)", "status"], rows)
        if env["trials"] and env["trials"][0].get("centres_xz_mm") is not None:
            first_pose = estimates[pose[0]] if pose else None
            body += image(_envelope_png(folder, manifest, calibration, env, first_pose, names), "envelope regions")
        sections.append(section("Envelope regions over the images", body, "envelope"))
    failed = {
        m: [
            {"trial": t["trial"], "reason": t.get("reason"), "message": t.get("error")}
            for t in est["trials"]
            if (t.get("tips_mm") if m != "envelope" else t.get("centres_xz_mm")) is None
        ]
        for m, est in estimates.items()
    }
    degraded = {
        m: [{"trial": t["trial"], **n} for t in est["trials"] for n in (t.get("notes") or [])]
        for m, est in estimates.items()
    }
    sections.append(section("Failures by reason", failure_section(failed, degraded), "failures"))
    facts = [
        ("dataset", str(folder)),
        ("imported from", str(settings.get("images_dir", "?"))),
        ("trials", str(trials)),
        ("commanded angles (deg)", ", ".join(f"{a:g}" for a in manifest["commanded_deg"])),
        ("window (px)", str(manifest["image"]["window_px"])),
        ("images", f"{len(manifest.get('checksums', {}))} with SHA-256 checksums in manifest.json"),
    ]
    specs = {
        f"component {component.name}": component.model_dump(mode="json"),
        f"rig {rig.name}": rig.model_dump(mode="json"),
    }
    sections.append(provenance_section(facts, specs))
    methods = ", ".join(estimates) or "none"
    summary = f"{component.name} on {rig.name}, {trials} trials, methods {methods}; not scored (no truth)"
    return Report(f"rig report: {component.name} on {rig.name} (not scored)", subtitle, sections, summary)
