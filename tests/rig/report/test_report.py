"""rig report: the page of a real scored dataset and of a real rig sweep, opened in headless Chromium.

The pages are built from real runs (render + estimate + score + rig occlusion --check; rig sweep on
a tiny analytic sweep file).  Chromium's DOM dump says whether every image decoded (the page's own
check) and gives every ``data-key`` cell, which must equal the JSON it names at the precision shown.
"""

import json
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rig.cli import main
from rig.report import failure_section, image, page, section

CHROMIUM = Path("/usr/bin/chromium")
needs_chromium = pytest.mark.skipif(
    not CHROMIUM.is_file(), reason="/usr/bin/chromium missing: install it with scripts/setup.sh"
)
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--virtual-time-budget=5000",
]

SWEEPS = {
    # two axes, analytic: a plot against each; two views are too few for the iterative fit of
    # two pins, so its cells there fail, each trial with its error
    "analytic": """
name = "report-analytic"
component = "table1-2pin"
seed = 2
trials = 4
mode = "analytic"
methods = ["iterative", "joint"]

[grid]
angle_error_deg = [0.1, 0.5]
views = [2, 6]
""",
    # rendered with the envelope: its pitch error
    "rendered": """
name = "report-rendered"
component = "table1-4pin"
seed = 2
trials = 2
mode = "rendered"
methods = ["joint", "envelope"]

[grid]
spp = [4]
views = [6, 8]
""",
}
# per sweep: the plots against the swept axes, and the pitch histogram with the envelope
SWEEP_IMAGES = {
    "analytic": ["max error vs angle_error_deg", "max error vs views"],
    "rendered": ["max error vs views", "pitch error histogram 10.5 mm"],
}


def chromium(*args: str) -> str:
    profile = tempfile.mkdtemp(prefix="rig-report-chromium-")
    try:
        done = subprocess.run(
            [str(CHROMIUM), *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True, timeout=90
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


class Dom(HTMLParser):
    """The body's attributes, the images' sources and every data-key cell's text."""

    def __init__(self, text: str):
        super().__init__()
        self.body, self.images, self.keys, self._open = {}, [], {}, []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "body":
            self.body = a
        if tag == "img":
            self.images.append(a.get("src", ""))
        if "data-key" in a:
            self._open.append([a["data-key"], ""])

    def handle_data(self, data):
        for entry in self._open:
            entry[1] += data

    def handle_endtag(self, tag):
        if tag == "td" and self._open:
            key, text = self._open.pop()
            assert key not in self.keys, f"data-key {key} twice"
            self.keys[key] = text.strip()


def dump(path: Path) -> Dom:
    dom = Dom(chromium("--dump-dom", path.resolve().as_uri()))
    assert dom.body.get("data-images-ok") == "true", dom.body.get("data-images-failed")
    assert int(dom.body["data-images"]) == len(dom.images)
    assert all(src.startswith("data:image/png;base64,") for src in dom.images)
    return dom


def screenshot(path: Path, tmp_path: Path) -> None:
    shot = tmp_path / "report.png"
    chromium(f"--screenshot={shot}", "--window-size=1280,3000", path.resolve().as_uri())
    import cv2

    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (3000, 1280)
    # a blank or unstyled page is nearly one colour; this one has a header band, tables and plots
    assert shot.stat().st_size > 50_000 and img.std() > 20


def path_value(payload, path: str):
    for part in path.split("."):
        payload = payload[int(part)] if isinstance(payload, list) else payload[part]
    return payload


def assert_shown(text: str, value, key: str) -> None:
    """The cell shows ``value`` at its own precision ('-' for None / NaN)."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        assert text == "-", f"{key}: {text!r} for {value}"
        return
    decimals = len(text.split(".")[1]) if "." in text else 0
    assert abs(float(text) - value) <= 0.5 * 10.0**-decimals * (1 + 1e-9), f"{key}: {text} vs {value}"


# --------------------------------------------------------------------------- a scored dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "set"
    assert main(["render", "--component", "table1-4pin", "--trials", "2", "--spp", "4", "--out", str(out)]) == 0
    for m in ("iterative", "joint", "envelope"):
        assert main(["estimate", str(out), "--method", m]) == 0
    assert main(["score", str(out)]) == 0
    assert (
        main(
            [
                "occlusion",
                "--component",
                "table1-4pin",
                "--json",
                str(out / "occlusion" / "occlusion.json"),
                "--check",
                str(out / "occlusion" / "check"),
                "--step-deg",
                "30",
                "--spp",
                "4",
            ]
        )
        == 0
    )
    return out


@pytest.mark.render
def test_report_of_a_dataset_prints_the_path_and_a_summary(dataset, capsys):
    capsys.readouterr()
    assert main(["report", str(dataset)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f"wrote {dataset / 'report.html'}")
    best = min(s["max_error_mm"] for s in json.loads((dataset / "score.json").read_text())["methods"].values())
    assert f"best max error {best:.4f} mm" in out[0] and "0 failures" in out[0]
    text = (dataset / "report.html").read_text()
    assert "<link" not in text and "http://" not in text and "https://" not in text  # opens from disk alone


@pytest.mark.render
@needs_chromium
def test_dataset_page_in_chromium_images_load_and_numbers_match(dataset, tmp_path):
    assert main(["report", str(dataset)]) == 0
    page_path = dataset / "report.html"
    dom = dump(page_path)
    # tip errors, pitch histogram, polar plot, contact sheet
    assert len(dom.images) == 4
    score = json.loads((dataset / "score.json").read_text())
    occlusion = json.loads((dataset / "occlusion" / "occlusion.json").read_text())
    estimates = {m: json.loads((dataset / f"estimates-{m}.json").read_text()) for m in score["methods"]}
    families = set()
    for key, text in dom.keys.items():
        family, _, rest = key.partition(".")
        families.add(family)
        if family == "methods":
            value = path_value(score, key)
        elif family == "occlusion":
            value = path_value(occlusion, rest)
        elif family == "timings":
            m, stage = rest.split(".")
            values = [t[stage] for t in estimates[m]["trials"] if t.get(stage) is not None]
            value = float(np.median(values)) if values else None
        elif family in ("failures", "degraded"):
            m, reason = rest.split(".", 1)
            records = score["methods"][m]["failed" if family == "failures" else "degraded"]
            value = sum((f.get("reason") or f["error"]) == reason for f in records)
        else:
            raise AssertionError(f"unexpected key {key}")
        assert_shown(text, value, key)
    assert {"methods", "occlusion", "timings"} <= families
    for m in score["methods"]:
        assert {f"methods.{m}.max_error_mm", f"methods.{m}.failures"} <= set(dom.keys)
    assert {
        "methods.envelope.pitch_error_mm.max",
        "timings.joint.fit_ms",
        "timings.envelope.envelope_ms",
        "occlusion.check.agreement.agree",
        "methods.joint.per_pin.3.bound_mm.2",
    } <= set(dom.keys)
    screenshot(page_path, tmp_path)


@pytest.mark.render
def test_dataset_page_without_occlusion_says_how_to_make_it(dataset, tmp_path):
    bare = tmp_path / "bare"
    shutil.copytree(dataset, bare, ignore=shutil.ignore_patterns("occlusion", "report.html"))
    assert main(["report", str(bare)]) == 0
    text = (bare / "report.html").read_text()
    assert "rig occlusion --component table1-4pin" in text and "contact sheet" in text
    assert text.count("<img") == 3  # the polar plot is drawn from the dataset's specs all the same


@pytest.mark.render
def test_report_refuses_what_it_cannot_use_in_one_line(dataset, tmp_path, capsys):
    unscored = tmp_path / "unscored"
    shutil.copytree(dataset, unscored, ignore=shutil.ignore_patterns("score.json", "report.html"))
    older = json.loads((dataset / "occlusion" / "occlusion.json").read_text())
    del older["selection"], older["check"]["spp"]  # as an older rig occlusion wrote it
    (tmp_path / "older.json").write_text(json.dumps(older))
    capsys.readouterr()
    for args, words in (
        (["report", str(tmp_path / "none")], "not a folder"),
        (
            ["report", str(dataset), "--occlusion", str(tmp_path / "older.json")],
            "(no selection, check.spp); rerun rig occlusion",
        ),
        (["report", str(tmp_path)], "neither a sweep folder"),
        (["report", str(unscored)], "rig score"),
        (["report", str(dataset), "--occlusion", str(tmp_path / "no.json")], "no.json: no such occlusion output"),
    ):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (unscored / "report.html").exists()


# --------------------------------------------------------------------------- a sweep


@pytest.fixture(
    scope="module",
    params=[pytest.param(name, marks=[pytest.mark.render] if name == "rendered" else []) for name in SWEEPS],
)
def sweep(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"report-{request.param}")
    (folder / "sweep.toml").write_text(SWEEPS[request.param])
    out = folder / "out"
    assert main(["sweep", str(folder / "sweep.toml"), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
    return request.param, out


def _sweep_value(key: str, cells: list, trials, run: dict):
    family, _, rest = key.partition(".")
    if family == "cells":
        cell, method, field = rest.split(".", 2)
        record = next(c for c in cells if c["cell"] == int(cell) and c["method"] == method)
        return path_value(record, field)
    if family == "summary":
        method, field = rest.split(".")
        mine = [c for c in cells if c["method"] == method]
        errs = [c["max_error_mm"] for c in mine if c["max_error_mm"] is not None]
        return {
            "trials": sum(c["trials"] for c in mine),
            "failures": sum(c["failures"] for c in mine),
            "best_max_error_mm": min(errs),
            "worst_max_error_mm": max(errs),
        }[field]
    if family == "timings":
        method, column = rest.split(".")
        return float(trials.loc[trials["method"] == method, column].median())
    if family == "failures":
        method, reason = rest.split(".", 1)
        return sum(c["failure_reasons"].get(reason, 0) for c in cells if c["method"] == method)
    if family == "run":
        return path_value(run, rest)
    raise AssertionError(f"unexpected key {key}")


@needs_chromium
def test_sweep_page_in_chromium_images_load_and_numbers_match(sweep, tmp_path):
    kind, out = sweep
    dom = dump(out / "report.html")
    cells = json.loads((out / "cells.json").read_text())
    trials = pd.read_parquet(out / "trials.parquet")
    run = json.loads((out / "run.json").read_text())
    for key, text in dom.keys.items():
        assert_shown(text, _sweep_value(key, cells, trials, run), key)
    for c in cells:
        assert f"cells.{c['cell']}.{c['method']}.max_error_mm" in dom.keys
    method = cells[0]["method"]
    assert {f"summary.{method}.worst_max_error_mm", f"timings.{method}.fit_ms", "run.trials_per_s"} <= set(dom.keys)
    if kind == "rendered":
        assert "cells.0.envelope.abs_pitch_error_mm.max" in dom.keys and "timings.envelope.envelope_ms" in dom.keys
    else:  # the failed trials are counted by their error, and their cells have no statistic
        reasons = {r for c in cells if c["method"] == "iterative" for r in c["failure_reasons"]}
        assert len(reasons) == 1
        assert [k for k in dom.keys if k.startswith("failures.")] == [f"failures.iterative.{reasons.pop()}"]
        assert "equations for 5 unknowns" in (out / "report.html").read_text()  # the error itself is shown
        assert dom.keys["summary.iterative.failures"] == "8" and dom.keys["cells.0.iterative.max_error_mm"] == "-"
    screenshot(out / "report.html", tmp_path)


def test_sweep_page_plots_every_swept_axis(sweep):
    kind, out = sweep
    text = (out / "report.html").read_text()
    alts = re.findall(r'<img alt="([^"]*)"', text)
    assert alts == [*SWEEP_IMAGES[kind], "occlusion polar plot"]
    assert f"report-{kind}" in text and "LocalCluster" in text


# --------------------------------------------------------------------------- pieces


@needs_chromium
def test_the_image_check_reports_a_broken_image(tmp_path):
    import cv2

    ok, png = cv2.imencode(".png", np.zeros((4, 4), np.uint8))
    html = page("t", [], [section("s", image(png.tobytes(), "good") + image(b"not a png", "broken"), "s")])
    (tmp_path / "p.html").write_text(html)
    dom = Dom(chromium("--dump-dom", (tmp_path / "p.html").as_uri()))
    assert dom.body["data-images-ok"] == "false" and json.loads(dom.body["data-images-failed"]) == ["broken"]


def test_failures_are_counted_by_reason_or_else_by_error():
    html = failure_section(
        {
            "joint": [
                {"trial": 0, "reason": "pins_merged", "message": "P2 merged in 7 of 8 views"},
                {"trial": 3, "reason": "pins_merged", "message": "P1 merged in 8 of 8 views"},
                {"trial": 5, "error": "singular matrix"},
            ]
        },
        {"joint": [{"trial": 1, "view": 2, "reason": "no_pins_visible", "message": "blank"}]},
    )
    assert 'data-key="failures.joint.pins_merged">2<' in html and 'data-key="failures.joint.singular matrix">1<' in html
    assert (
        "trial\u00a00, trial\u00a03" in html and "P2 merged in 7 of 8 views" in html and "merges with another" in html
    )
    assert 'data-key="degraded.joint.no_pins_visible">1<' in html and "trial\u00a01\u00a0view\u00a02" in html
    assert "No failed trials" in failure_section({"joint": []}) and "Left out" not in failure_section({"joint": []})
