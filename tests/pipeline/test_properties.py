"""Property-based tests (hypothesis): the spec loader and the pipeline's entry points on random input.

Each either returns a result that passes the stage's own consistency checks (shapes as documented,
finite wherever the result is reported valid) or raises the stage's documented error (SpecError for
specs, ValueError with a message for the pipeline) -- never another exception.

Profiles: ``ci`` (default; derandomized, so a CI run is reproducible) and ``thorough``
(HYPOTHESIS_PROFILE=thorough, 2000 examples per property, random).
"""

import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from pipeline import edges as E
from pipeline import envelope as V
from pipeline import occlusion as O
from pipeline import pose as P
from pipeline.camera import Calibration, project, rotate_about_axis, rotate_xz

_COMMON = dict(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)
settings.register_profile("ci", max_examples=60, derandomize=True, database=None, **_COMMON)
settings.register_profile("thorough", max_examples=2000, database=None, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

CAL = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0, (0.003, -0.002))
finite = dict(allow_nan=False, allow_infinity=False)


def _documented(exc: BaseException) -> None:
    """A pipeline stage may refuse input only with a ValueError that says why."""
    assert isinstance(exc, ValueError) and not isinstance(exc, np.linalg.LinAlgError), repr(exc)  # not numpy's own
    assert str(exc).strip(), f"{type(exc).__name__} without a message"


# --------------------------------------------------------------------------- spec loader


def toml_value(value) -> str:
    """A Python value (from a TOML document) written back as TOML (inline tables and arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_document(data: dict) -> str:
    return "".join(f"{json.dumps(k, ensure_ascii=False)} = {toml_value(v)}\n" for k, v in data.items())


text = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)
keys = st.one_of(
    st.sampled_from(
        [
            "x_mm",
            "z_mm",
            "diameter_mm",
            "length_mm",
            "tip",
            "tip_size_mm",
            "name",
            "pins",
            "body",
            "center_mm",
            "size_mm",
            "height_mm",
            "camera",
            "spp",
            "focal_length_mm",
            "angles_deg",
            "bit_depth",
            "model",
            "pin_defaults",
        ]
    ),
    text,
)
leaves = st.one_of(
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(),
    text,
    st.sampled_from([0, 1, -1, 0.0, 0.6, 8.0, 1e300, -0.0, "flat", "chamfered", "belt"]),
)
values = st.recursive(
    leaves, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4), max_leaves=12
)

GOOD_COMPONENT = {
    "name": "probe",
    "pin_defaults": {"diameter_mm": 0.6, "length_mm": 8.0},
    "pins": [{"x_mm": 6.0, "z_mm": 8.0}, {"x_mm": -4.5, "z_mm": 8.0, "tip": "rounded", "tip_size_mm": 0.1}],
    "body": {"center_mm": [0.75, 8.0], "size_mm": [13.5, 3.0], "height_mm": 5.0},
}


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, base):
    """A spec document with a few random edits: a value replaced, a key removed or one added."""
    doc = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "remove", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(values)
        elif action == "remove":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(keys)] = draw(values)
        else:
            parent.append(draw(values))
    return doc


def _rig_document() -> dict:
    import tomllib
    from pathlib import Path

    return tomllib.loads((Path(__file__).parents[2] / "scenes/rigs/default.toml").read_text())


def _load_or_spec_error(tmp_path, content, loader):
    from rig.core import SpecError

    path = tmp_path / "spec.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    try:
        return loader(path)
    except SpecError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message, message
        return None


@given(doc=st.one_of(mutated(GOOD_COMPONENT), st.dictionaries(keys, values, max_size=6)))
@example(doc={**GOOD_COMPONENT, "runout_model": 1})  # once reported as "wrong unit: expected runout"
@example(doc={**GOOD_COMPONENT, "pins": [{"x_mm": True, "z_mm": 8.0}]})  # true was read as 1.0
@example(doc={"\n": []})  # a newline in a key's name split the message over two lines
def test_component_loader_gives_a_spec_or_a_spec_error(tmp_path, default_rig, doc):
    from rig.core import SpecError, check_fits, load_component

    spec = _load_or_spec_error(tmp_path, toml_document(doc), load_component)
    if spec is not None:
        assert all(math.isfinite(v) for v in spec.layout_xz_mm.ravel()) and np.all(spec.diameters_mm > 0)
        try:
            check_fits(spec, default_rig)
        except SpecError as exc:
            assert "\n" not in str(exc)


@given(doc=mutated(_rig_document()))
def test_rig_loader_gives_a_spec_or_a_spec_error(tmp_path, doc):
    from rig.core import load_rig

    spec = _load_or_spec_error(tmp_path, toml_document(doc), load_rig)
    if spec is not None:
        assert spec.camera.focal_length_mm > 0 and len(spec.shooting.angles_deg) >= 2


@given(raw=st.binary(max_size=300) | st.text(max_size=300))
def test_spec_loader_on_arbitrary_bytes(tmp_path, raw):
    from rig.core import load_component

    _load_or_spec_error(tmp_path, raw, load_component)


# --------------------------------------------------------------------------- edges

edge_options = st.builds(
    E.EdgeOptions,
    operator=st.sampled_from(E.OPERATORS),
    half_window_px=st.integers(1, 6),
    level=st.floats(0.1, 0.9),
    min_contrast=st.floats(0.0, 1.0),
)


def _check_profile_edges(found: E.ProfileEdges, n_profiles: int, length: int, options: E.EdgeOptions) -> None:
    n = len(found.position_px)
    assert found.profile.shape == found.polarity.shape == found.contrast.shape == (n,)
    assert np.all((found.profile >= 0) & (found.profile < n_profiles))
    assert set(np.unique(found.polarity)) <= {-1, 1}
    assert np.all(np.isfinite(found.position_px)) and np.all(np.isfinite(found.contrast))
    assert np.all((found.position_px >= 0) & (found.position_px <= length)), found.position_px
    assert np.all(found.contrast >= options.min_contrast)


@given(
    profiles=st.integers(1, 4).flatmap(
        lambda p: st.integers(2, 48).flatmap(
            lambda n: st.lists(st.lists(st.floats(-2.0, 3.0), min_size=n, max_size=n), min_size=p, max_size=p)
        )
    ),
    options=edge_options,
)
def test_profile_edges_lie_inside_the_profile(profiles, options):
    prof = np.array(profiles)
    _check_profile_edges(E.profile_edges(prof, options), *prof.shape, options)


@given(
    edge_px=st.floats(10.0, 30.0),
    falling=st.booleans(),
    dark=st.floats(0.0, 0.2),
    bright=st.floats(0.8, 1.2),
    w=st.integers(1, 6),
)
def test_area_operator_is_exact_on_a_box_filtered_step(edge_px, falling, dark, bright, w):
    # pixel i covers [i, i + 1): its value is the mean of the step over it
    i = np.arange(40.0)
    bright_part = np.clip(edge_px - i, 0.0, 1.0) if falling else np.clip(i + 1 - edge_px, 0.0, 1.0)
    profile = dark + (bright - dark) * bright_part
    found = E.profile_edges(profile[None], E.EdgeOptions("area", half_window_px=w))
    assert len(found.position_px) == 1 and found.polarity[0] == (-1 if falling else 1)
    assert found.position_px[0] == pytest.approx(edge_px, abs=1e-9)


@given(
    image=st.integers(2, 40).flatmap(
        lambda h: st.integers(2, 40).flatmap(
            lambda w: st.lists(st.lists(st.integers(0, 65535), min_size=w, max_size=w), min_size=h, max_size=h)
        )
    ),
    black=st.floats(0.0, 500.0),
    background=st.none() | st.floats(0.0, 70000.0),
)
def test_normalise_is_finite(image, black, background):
    img = np.array(image, np.uint16)
    out = E.normalise(img, black, background)
    assert out.shape == img.shape and np.all(np.isfinite(out))


@given(
    start=st.tuples(st.floats(0, 20), st.floats(0, 20)),
    end=st.tuples(st.floats(0, 20), st.floats(0, 20)),
    step=st.floats(0.1, 3.0),
    same=st.booleans(),
)
@example(start=(5.0, 5.0), end=(5.0, 5.0), step=1.0, same=True)  # a zero-length segment gave NaN points
def test_sample_line_is_finite_or_refused(start, end, step, same):
    img = np.linspace(0.0, 1.0, 20 * 20).reshape(20, 20)
    try:
        profile, points = E.sample_line(img, start, start if same else end, step)
    except ValueError as exc:
        _documented(exc)
        assert start == end or same
        return
    assert profile.ndim == 1 and len(profile) >= 2 and points.shape == (2, len(profile))
    assert np.all(np.isfinite(profile)) and np.all(np.isfinite(points))


# --------------------------------------------------------------------------- pose


@st.composite
def pose_problem(draw):
    """Tips, views, observations (projections with noise, some corrupted), a valid mask."""
    n_pins, n_views = draw(st.integers(1, 4)), draw(st.integers(2, 7))  # K < 2: the wrong-shape test
    tips = np.array(
        draw(
            st.lists(
                st.tuples(st.floats(-15, 15), st.floats(-10, 0), st.floats(-15, 15)), min_size=n_pins, max_size=n_pins
            )
        )
    )
    commanded = np.array(draw(st.lists(st.floats(0, 2 * np.pi), min_size=n_views, max_size=n_views)))
    error = np.array(draw(st.lists(st.floats(-0.02, 0.02), min_size=n_views, max_size=n_views)))
    truth_angles = commanded - commanded[0] + error
    obs = project(CAL, rotate_about_axis(tips[None], truth_angles[:, None]))
    noise = draw(st.floats(0, 3.0))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    obs = obs + rng.normal(0, noise, obs.shape)
    valid = rng.random((n_views, n_pins)) > draw(st.floats(0, 0.3))
    corrupt = draw(st.sampled_from([None, "nan", "huge", "zero"]))
    if corrupt:
        k, i = draw(st.integers(0, n_views - 1)), draw(st.integers(0, n_pins - 1))
        obs[k, i] = {"nan": np.nan, "huge": 1e12, "zero": 0.0}[corrupt]
    if draw(st.integers(0, 4)) == 4:  # hypothesis leans to small draws: corrupt on the largest
        commanded = commanded.copy()
        commanded[draw(st.integers(0, n_views - 1))] = draw(st.sampled_from([np.nan, np.inf, 1e9]))
    return obs, commanded, valid


def _fit(method, obs, commanded, valid, prior_sigma):
    if method == "noniterative":
        return P.fit_noniterative(CAL, obs, commanded, valid)
    if method == "iterative":
        return P.fit_iterative(CAL, obs, commanded, valid)
    if method == "joint":
        return P.fit_joint(CAL, obs, commanded, valid)
    k = len(commanded)
    prior = P.AnglePrior(np.zeros(k), np.full(k, prior_sigma), 0.5)
    return P.fit_map(CAL, obs, commanded, prior, valid)


@given(
    problem=pose_problem(),
    method=st.sampled_from(["noniterative", "iterative", "joint", "map"]),
    prior_sigma=st.floats(1e-4, 0.1),
)
@example(
    problem=(
        np.array([[[667.493865, 517.604215]], [[1e12, 1e12]], [[628.566413, 517.320868]]]),
        np.array([2.0, 1.0, 0.0]),
        np.ones((3, 1), bool),
    ),
    method="joint",
    prior_sigma=0.0625,
)  # an observation at 1e12 px: the joint fit returned NaN tips as a result
def test_pose_fits_return_finite_tips_or_refuse(problem, method, prior_sigma):
    obs, commanded, valid = problem
    try:
        fit = _fit(method, obs, commanded, valid, prior_sigma)
    except ValueError as exc:
        _documented(exc)
        event("refused")
        return
    event("fitted")
    k, n = valid.shape
    assert fit.tips_mm.shape == (n, 3) and np.all(np.isfinite(fit.tips_mm)), fit.tips_mm
    assert fit.view_angles_rad.shape == (k,) and np.all(np.isfinite(fit.view_angles_rad))
    assert fit.view_angles_rad[0] == 0.0
    assert fit.residuals_px.shape == (k, n, 2)
    assert np.all(np.isfinite(fit.residuals_px[valid])) and np.all(np.isnan(fit.residuals_px[~valid]))
    assert math.isfinite(fit.rms_px)


@given(shape=st.lists(st.integers(0, 4), min_size=1, max_size=4), method=st.sampled_from(["noniterative", "joint"]))
def test_pose_fits_refuse_arrays_of_the_wrong_shape(shape, method):
    obs = np.zeros(shape)
    k = shape[0]
    try:
        _fit(method, obs, np.linspace(0, 3, k), None, 0.01)
    except ValueError as exc:
        _documented(exc)


# --------------------------------------------------------------------------- envelope


@st.composite
def envelope_problem(draw):
    n_views = draw(st.integers(1, 5))
    edges = []
    for _ in range(n_views):
        n = draw(st.integers(0, 6))
        u = draw(st.lists(st.floats(0, 1280), min_size=n, max_size=n))
        v = draw(st.lists(st.floats(470, 490), min_size=n, max_size=n))
        pol = draw(st.lists(st.sampled_from([-1, 1]), min_size=n, max_size=n))
        edges.append(V.LineEdges(np.array([u, v], float).reshape(2, n), np.array(pol, int)))
    angles = np.array(draw(st.lists(st.floats(0, 2 * np.pi), min_size=n_views, max_size=n_views)))
    n_pins = draw(st.integers(1, 4))
    centres = np.array(draw(st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=n_pins, max_size=n_pins)))
    diameters = np.array(draw(st.lists(st.floats(0.3, 1.5), min_size=n_pins, max_size=n_pins)))
    return edges, angles, V.Layout(centres, diameters)


CAL0 = Calibration(16.0, 0.0048, (640.0, 480.0), 121.0)  # no tilt: line L is the row v = cy


def _circle_edges(centres_xz, radii, angle_rad):
    """Exact line-L edges of discs seen at one view (overlapping silhouettes merged): the tangents
    from the optical centre at image slopes tan(phi -+ asin(r / d)), without tilt."""
    q = rotate_xz(centres_xz, angle_rad)
    depth = q[:, 1] + CAL0.axis_distance_mm
    phi, half = np.arctan2(q[:, 0], depth), np.arcsin(radii / np.hypot(q[:, 0], depth))
    spans = sorted(zip(np.tan(phi - half), np.tan(phi + half)))
    merged = [list(spans[0])]
    for lo, hi in spans[1:]:
        if lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    u = CAL0.principal_point_px[0] + CAL0.focal_length_px * np.ravel(merged)
    return V.LineEdges(np.array([u, np.full(len(u), CAL0.principal_point_px[1])]), np.tile([-1, 1], len(merged)))


@st.composite
def envelope_of_discs(draw):
    """Edges of real discs (a gripped layout) at K views: mostly pins the envelope can find."""
    n_pins, n_views = draw(st.integers(1, 4)), draw(st.integers(3, 6))
    layout = np.array(
        draw(
            st.lists(
                st.tuples(st.floats(-6, 6), st.floats(-6, 6)),
                min_size=n_pins,
                max_size=n_pins,
                unique_by=lambda p: (round(p[0]), round(p[1])),
            )
        )
    )
    diameters = np.array(draw(st.lists(st.floats(0.4, 1.0), min_size=n_pins, max_size=n_pins)))
    shift = np.array(draw(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))))
    start = draw(st.floats(0, 2 * np.pi))
    angles = np.sort(
        np.mod(
            start
            + np.linspace(0, 2 * np.pi, n_views, endpoint=False)
            + np.array(draw(st.lists(st.floats(-0.2, 0.2), min_size=n_views, max_size=n_views))),
            2 * np.pi,
        )
    )
    angles = angles - angles[0]
    edges = [_circle_edges(layout + shift, diameters / 2, a) for a in angles]
    return edges, angles, V.Layout(layout, diameters)


def _check_correction(corr):
    if corr is not None:
        assert all(math.isfinite(v) for v in (corr.offset_x_mm, corr.offset_z_mm, corr.rotation_rad))


@given(
    problem=envelope_problem() | envelope_of_discs(),
    method=st.sampled_from(["exact", "raster"]),
    grip=st.floats(0.1, 2.0),
)
# a view without edges (a blank image) raised IndexError in ViewWedges.wedge_of
@example(
    problem=([V.LineEdges(np.zeros((2, 0)), np.zeros(0, int))], np.zeros(1), V.Layout(np.zeros((1, 2)), np.ones(1))),
    method="raster",
    grip=1.0,
)
def test_envelope_reports_finite_centres_for_every_ok_pin(problem, method, grip):
    edges, angles, layout = problem
    try:
        res = V.estimate_envelope(
            CAL0,
            edges,
            angles,
            layout,
            method=method,
            resolution_mm=0.02,
            coarse_resolution_mm=0.05,
            grip_bound_mm=grip,
        )
    except ValueError as exc:
        _documented(exc)
        event("refused")
        return
    event(f"{int(np.sum(res.status == V.PIN_OK))} pins ok")
    n = len(layout.centres_xz)
    assert res.centres_xz.shape == (n, 2) and res.radii.shape == (n,) and res.status.shape == (n,)
    assert set(res.status) <= {V.PIN_OK, V.PIN_MERGED, V.PIN_SPLIT, V.PIN_MISSING}
    ok = res.status == V.PIN_OK
    assert np.all((res.region_of_pin >= 0) == ok)
    assert np.all(np.isfinite(res.centres_xz[ok])) and np.all(np.isfinite(res.radii[ok]))
    assert np.all(res.radii[ok] >= 0)
    assert np.all(np.isnan(res.centres_xz[~ok]))
    fit_ok = np.isfinite(res.fit_centres_xz).all(axis=1)
    assert np.all(np.isfinite(res.fit_radii[fit_ok]))
    _check_correction(res.correction_eq18)
    _check_correction(res.correction_rigid)
    assert (res.correction_rigid is not None) == (ok.sum() >= 2)


# --------------------------------------------------------------------------- occlusion


@st.composite
def occlusion_problem(draw):
    n = draw(st.integers(1, 5))
    layout = np.array(draw(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20)), min_size=n, max_size=n)))
    diameters = np.array(draw(st.lists(st.floats(0.2, 2.0), min_size=n, max_size=n)))
    lz = draw(st.floats(10.0, 200.0))
    bounds = O.GripBounds(draw(st.floats(0.0, 2.0)), draw(st.floats(0.0, np.deg2rad(3.0))))
    return layout, diameters, lz, bounds


def _check_intervals(iv):
    assert iv.ndim == 2 and iv.shape[1] == 2 and np.all(np.isfinite(iv))
    assert np.all((iv[:, 0] >= 0) & (iv[:, 0] < 2 * np.pi + 1e-12)) and np.all(iv[:, 1] > iv[:, 0])
    assert np.sum(iv[:, 1] - iv[:, 0]) <= 2 * np.pi + 1e-9
    assert np.all(np.diff(iv[:, 0]) >= 0)


@given(problem=occlusion_problem(), grip=st.sampled_from(["box", "paper", "nominal"]))
@example(
    problem=(np.array([[0.0, 9.0], [0.0, 10.0]]), np.ones(2), 10.0, O.GripBounds(1.0, 0.0)), grip="box"
)  # the camera among the pins gave NaN arcs
@example(
    problem=(np.zeros((2, 2)), np.ones(2), 10.0, O.GripBounds(0.0, 0.0)), grip="paper"
)  # np.mod rounded an arc's start up to 2 pi
def test_occluded_arcs_and_their_complement_are_consistent(problem, grip):
    layout, diameters, lz, bounds = problem
    try:
        arcs = O.tangent_occluded_arcs(layout, diameters, lz, bounds, grip)
    except ValueError as exc:
        _documented(exc)
        event("refused")
        return
    event("arcs")
    assert arcs.ndim == 2 and arcs.shape[1] == 2 and np.all(np.isfinite(arcs)), arcs
    assert np.all((arcs[:, 0] >= 0) & (arcs[:, 0] < 2 * np.pi)) and np.all(arcs[:, 1] >= arcs[:, 0])
    free = O.free_complement(arcs)
    _check_intervals(free)
    if len(free):
        mids = free.mean(axis=1)
        assert not np.any(O.in_intervals(mids, arcs) & (np.diff(free, axis=1)[:, 0] > 1e-9))


@given(
    arcs=st.lists(st.tuples(st.floats(-10.0, 10.0), st.floats(0.0, 6.0)), max_size=6),
    points=st.lists(st.floats(0.0, 2 * np.pi), min_size=1, max_size=20),
)
@example(arcs=[(6.0, 3.0), (1.0, 1.0)], points=[2.5])  # an arc through 0 past the first start: 2.5 was "free"
def test_free_complement_is_the_complement(arcs, points):
    a = np.array([[s, s + w] for s, w in arcs]).reshape(-1, 2)
    free = O.free_complement(a)
    _check_intervals(free)
    x = np.array(points)
    covered, clear = O.in_intervals(x, a), O.in_intervals(x, free)
    # every angle is in exactly one of the two, except on a shared end (both closed there)
    on_end = (O.distance_to_boundary(x, free) < 1e-9) | (O.distance_to_boundary(x, a) < 1e-9)
    assert np.all((covered != clear) | on_end)


@given(problem=occlusion_problem(), margin=st.floats(0.0, 5.0))
@example(
    problem=(np.array([[0.0, 1.0], [0.0, -18.0], [3.0, 5.0], [9.0, 4.0]]), np.ones(4), 10.0, O.GripBounds(0.0, 0.0)),
    margin=0.0,
)  # a pin behind the camera gave a "free" interval
def test_exact_free_intervals_keep_the_silhouettes_apart(problem, margin):
    layout, diameters, lz, bounds = problem
    fx = CAL.focal_length_px
    try:
        free = O.exact_free_intervals(layout, diameters, lz, fx, bounds, margin, step_rad=np.deg2rad(0.5))
    except ValueError as exc:
        _documented(exc)
        return
    _check_intervals(free)
    wide = free[np.diff(free, axis=1)[:, 0] > 1e-6]
    if len(wide):
        gaps = O.silhouette_gap_px(layout, diameters, lz, fx, wide.mean(axis=1), O.grip_poses(bounds, "box"))
        assert np.all(gaps.min(axis=1) > margin)


@given(
    intervals=st.lists(st.tuples(st.floats(0, 2 * np.pi - 1e-3), st.floats(1e-3, 3.0)), max_size=5),
    k=st.integers(0, 10),
    separation_deg=st.floats(0.1, 90.0),
)
@example(intervals=[], k=9, separation_deg=1.0)  # np.mod rounded an angle up to 2 pi itself
@example(
    intervals=[(3.0, 3.0), (1.2870148770724754, 1.205096807950118)], k=6, separation_deg=1.0
)  # an angle a rounding error before its interval raised IndexError
def test_chosen_angles_lie_in_the_intervals_and_apart(intervals, k, separation_deg):
    arcs = np.array([[s, s + w] for s, w in intervals]).reshape(-1, 2)
    free = O.free_complement(arcs) if len(arcs) else np.array([[0.0, 2 * np.pi]])
    sep = np.deg2rad(separation_deg)
    try:
        angles = O.choose_angles(free, k, sep)
    except ValueError as exc:
        _documented(exc)
        event("refused")
        return
    event("chosen")
    assert angles.shape == (k,) and np.all(np.isfinite(angles))
    assert np.all((angles >= 0) & (angles < 2 * np.pi)) and np.all(np.diff(angles) >= 0)
    assert np.all(O.in_intervals(angles, free))
    if k > 1:
        gaps = np.diff(np.concatenate((angles, angles[:1] + 2 * np.pi)))
        assert gaps.min() >= sep - 1e-9
