"""The occlusion section of ``rig report``: free shooting intervals as a polar plot, the run's
commanded views predicted against what the features saw, and ``rig occlusion --check``'s renders.

The polar plot is drawn at report time from the run's component and rig
(:func:`rig.sim.free_intervals`, :func:`rig.harness.polar_plot_png`), with the
settings of a ``rig occlusion --json`` output when there is one.  That output is found at
``--occlusion PATH`` (the JSON, or a folder holding it), else in ``DIR/occlusion/`` or
``DIR/occlusion.json``; its check's contact sheet is read from where the check wrote it.  Keys on
the page: ``occlusion.PATH`` is PATH into that JSON.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import occlusion as occ
from rig.core import ReportError
from rig.harness import polar_plot_png
from rig.sim import DEFAULT_MARGIN_PX, free_intervals, split_at_zero

from ._html import esc, fmt, image, num, paragraph, table, text_cell

__all__ = ["PAYLOAD_KEYS", "CHECK_KEYS", "load_occlusion", "commanded_view_verdicts", "occlusion_section"]

# what the page reads of a `rig occlusion --json` payload (and of its "check", when there is one)
PAYLOAD_KEYS = {
    "component",
    "rig",
    "method",
    "grip",
    "margin_px",
    "free_intervals_deg",
    "chosen_angles_deg",
    "k",
    "selection",
    "predicted_error_um",
    "largest_feasible_k",
}


CHECK_KEYS = {
    "agreement",
    "confusion",
    "views",
    "step_deg",
    "spp",
    "prediction",
    "planned_views_swept",
    "planned_views_observed_touching",
    "disagreements",
    "contact_sheet",
    "dir",
}


def _is_occlusion_payload(payload) -> bool:
    return isinstance(payload, dict) and {"free_intervals_deg", "chosen_angles_deg", "method"} <= set(payload)


def _missing_keys(payload: dict) -> list[str]:
    missing = sorted(PAYLOAD_KEYS - set(payload))
    if isinstance(payload.get("check"), dict):
        missing += [f"check.{k}" for k in sorted(CHECK_KEYS - set(payload["check"]))]
    return missing


def load_occlusion(folder: Path, explicit: Path | None = None) -> tuple[dict, Path] | None:
    """The ``rig occlusion`` JSON for a report and its path, or None when there is none.

    Parameters
    ----------
    folder : the report's DIR, searched in ``occlusion/`` (any *.json) and ``occlusion.json``
    explicit : the occlusion output to use (``rig report --occlusion``), a JSON file or a folder
        holding one; an unusable one is an error
    """
    if explicit is not None:
        candidates = sorted(explicit.rglob("*.json")) if explicit.is_dir() else [explicit]
        if not explicit.exists():
            raise ReportError(f"{explicit}: no such occlusion output (file or folder)")
    else:
        candidates = [folder / "occlusion.json", *sorted((folder / "occlusion").glob("*.json"))]
    for path in candidates:
        if path.is_file():
            try:
                payload = json.loads(path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError):
                payload = None
            if _is_occlusion_payload(payload):
                missing = _missing_keys(payload)
                if missing:  # e.g. written by an older rig before the field existed
                    raise ReportError(
                        f"{path}: not the occlusion output (rig occlusion's JSON) this report reads "
                        f"(no {', '.join(missing)}); rerun rig occlusion to refresh it"
                    )
                return payload, path
    if explicit is not None:
        raise ReportError(f"{explicit}: holds no occlusion output (the JSON rig occlusion writes)")
    return None


def _contact_sheet(check: dict, json_path: Path) -> Path | None:
    """Where the check's contact sheet is: as recorded, or relative to the JSON's folder (the
    recorded path may be relative to wherever ``rig occlusion`` ran)."""
    recorded = Path(check["contact_sheet"])
    base = json_path.parent
    for p in (recorded, base / recorded, base / Path(check["dir"]).name / recorded.name, base / recorded.name):
        if p.is_file():
            return p
    return None


def _intervals(ivs) -> str:
    return ", ".join(f"{a:.1f}-{b:.1f}" for a, b in ivs) or "none"


def commanded_view_verdicts(usable_deg: np.ndarray, commanded_deg, estimates: dict | None) -> str:
    """Per commanded view: predicted free at every grip in bounds (inside the usable intervals)
    against the trials in which the features found a hidden or merged pin."""
    angles = np.asarray(commanded_deg, float)
    predicted = occ.in_intervals(np.deg2rad(angles), np.deg2rad(usable_deg))
    rows = []
    touched = None
    if estimates is not None:
        flags = [np.asarray(t["hidden"], bool) | np.asarray(t["merged"], bool) for t in estimates["trials"]]
        touched = np.sum([f.any(axis=1) for f in flags], axis=0)
    for k, (a, p) in enumerate(zip(angles, predicted)):
        observed = "-" if touched is None else f"{int(touched[k])} of {len(estimates['trials'])} trials"
        # a may-touch view seen free is the plan's margin at work; a free one seen touching is a miss
        differ = touched is not None and touched[k] > 0 and bool(p)
        rows.append(
            [text_cell(k), num(a, digits=2), text_cell("free" if p else "may touch"), text_cell(observed, bad=differ)]
        )
    note = (
        "predicted: inside the usable intervals (free at every grip pose within the rig's bounds and "
        "every angle within the belt error); observed: trials in which the features of this view found a "
        "pin hidden or merged with another (estimates"
        + (f"-{estimates['method']}.json)" if estimates else " not available)")
        + "; red: a view predicted free and seen touching"
    )
    return table(["view", "commanded (deg)", "predicted", "observed hidden or merged"], rows, note)


def occlusion_section(
    component, rig, found: tuple[dict, Path] | None, commanded_deg=None, estimates: dict | None = None
) -> str:
    """HTML body of the occlusion section.

    Parameters
    ----------
    component, rig : the run's specs (the plot is drawn for them)
    found : :func:`load_occlusion`'s result or None
    commanded_deg : the run's commanded angles (drawn as the chosen angles when there is no JSON)
    estimates : a pose method's estimates of the run, for the observed verdicts per view
    """
    parts = []
    payload, path = found if found else (None, None)
    if payload is not None and (payload["component"], payload["rig"]) != (component.name, rig.name):
        parts.append(
            paragraph(
                f"{path} is for {payload['component']} on {payload['rig']}, not this run's "
                f"{component.name} on {rig.name}: its intervals and check are shown as recorded, "
                "the plot is drawn for this run with its settings.",
                note=True,
            )
        )
    method, grip = (payload["method"], payload["grip"]) if payload else ("exact", "box")
    margin = payload["margin_px"] if payload else DEFAULT_MARGIN_PX
    plan = free_intervals(component, rig, method=method, grip=grip, margin_px=margin)
    shown = commanded_deg if commanded_deg is not None else (payload["chosen_angles_deg"] if payload else [])
    what = "the run's commanded angles" if commanded_deg is not None else "the chosen angles"
    title = f"{component.name} on {rig.name}: {method}, grip {grip}, margin {margin:g} px, belt {plan.belt_deg:g} deg"
    parts.append(image(polar_plot_png(component, plan, shown, title), "occlusion polar plot", "polar"))
    parts.append(
        paragraph(
            f"Camera angle around the part (0 deg at the bottom); blue lines: {what}. Usable "
            f"intervals (deg): {_intervals(split_at_zero(plan.usable_deg))}.",
            note=True,
        )
    )
    if commanded_deg is not None:
        parts.append("<h3>Commanded views: predicted against observed</h3>")
        parts.append(commanded_view_verdicts(plan.usable_deg, commanded_deg, estimates))
    if payload is None:
        parts.append(
            paragraph(
                "No rig occlusion output found (DIR/occlusion/*.json or --occlusion PATH), so no "
                "render check. To add the contact sheet of predicted against observed verdicts:"
            )
        )
        parts.append(
            f"<pre>rig occlusion --component {esc(component.name)} --rig {esc(rig.name)} "
            f"--json DIR/occlusion/occlusion.json --check DIR/occlusion/check</pre>"
        )
        return "\n".join(parts)
    parts.append(f"<h3>rig occlusion output <code>{esc(path)}</code></h3>")
    parts.append(
        table(
            ["K", "selection", "chosen angles (deg)", "worst pin's CRB (um)", "largest feasible K"],
            [
                [
                    num(payload["k"], "occlusion.k", 0),
                    text_cell(payload["selection"]),
                    text_cell(
                        ", ".join(f"{a:.2f}" for a in payload["chosen_angles_deg"]) or payload.get("problem") or "-",
                        wrap=True,
                    ),
                    text_cell(", ".join(f"{n} {fmt(v, 2)}" for n, v in payload["predicted_error_um"].items()) or "-"),
                    num(payload["largest_feasible_k"], "occlusion.largest_feasible_k", 0),
                ]
            ],
        )
    )
    check = payload.get("check")
    if not check:
        parts.append(
            paragraph(
                "The output has no render check: rerun rig occlusion with --check DIR to add the contact sheet.",
                note=True,
            )
        )
        return "\n".join(parts)
    a, c = check["agreement"], check["confusion"]
    parts.append(
        f"<h3>Render check: {check['views']} renders every {check['step_deg']:g} deg at {check['spp']} spp</h3>"
    )
    parts.append(paragraph(f"prediction: {check['prediction']}", note=True))
    parts.append(
        table(
            ["", "observed free", "observed touching"],
            [
                [
                    text_cell("predicted free"),
                    num(
                        c["predicted_free"]["observed_free"],
                        "occlusion.check.confusion.predicted_free.observed_free",
                        0,
                    ),
                    num(
                        c["predicted_free"]["observed_touch"],
                        "occlusion.check.confusion.predicted_free.observed_touch",
                        0,
                    ),
                ],
                [
                    text_cell("predicted touching"),
                    num(
                        c["predicted_touch"]["observed_free"],
                        "occlusion.check.confusion.predicted_touch.observed_free",
                        0,
                    ),
                    num(
                        c["predicted_touch"]["observed_touch"],
                        "occlusion.check.confusion.predicted_touch.observed_touch",
                        0,
                    ),
                ],
            ],
        )
    )
    parts.append(
        table(
            [
                "agree",
                "disagree",
                f"disagree > {a['far_deg']:g} deg from a boundary",
                "planned angles swept",
                "planned seen touching",
            ],
            [
                [
                    num(a["agree"], "occlusion.check.agreement.agree", 0),
                    num(a["disagree"], "occlusion.check.agreement.disagree", 0),
                    num(a["disagree_far"], "occlusion.check.agreement.disagree_far", 0, bad=a["disagree_far"] > 0),
                    num(check["planned_views_swept"], "occlusion.check.planned_views_swept", 0),
                    num(
                        check["planned_views_observed_touching"],
                        "occlusion.check.planned_views_observed_touching",
                        0,
                        bad=check["planned_views_observed_touching"] > 0,
                    ),
                ]
            ],
        )
    )
    if check["disagreements"]:
        parts.append(
            table(
                ["angle (deg)", "predicted", "observed", "to boundary (deg)"],
                [
                    [
                        num(d["angle_deg"], digits=2),
                        text_cell(d["predicted"]),
                        text_cell(d["observed"]),
                        num(d["distance_to_boundary_deg"], digits=3),
                    ]
                    for d in check["disagreements"]
                ],
            )
        )
    sheet = _contact_sheet(check, path)
    if sheet is None:
        parts.append(paragraph(f"contact sheet {check['contact_sheet']} not found (moved?)", note=True))
    else:
        parts.append(image(sheet.read_bytes(), "occlusion contact sheet"))
        parts.append(
            paragraph(
                "contact sheet: renders at nominal grip, each titled with its angle and both "
                "verdicts (red where they differ)",
                note=True,
            )
        )
    return "\n".join(parts)
