"""Sweep files: a base component and rig, a grid (or list) of overrides, trials per cell.

A sweep file is TOML (docs/commands/sweep.md)::

    name = "angle-vs-pins"
    component = "table1-4pin"      # base component: a name in scenes/components or a path
    rig = "default"                # base rig
    seed = 0
    trials = 100                   # per cell
    mode = "analytic"              # or "rendered"
    methods = ["iterative", "map"] # default: every method of the mode

    [grid]                         # Cartesian product, first axis slowest ...
    angle_error_deg = [0.1, 0.5]
    pins = [2, 4, 8]

    # ... or a list of cells, each a table of overrides:
    # [[cells]]
    # angle_error_deg = 0.1
    # rig = "my-rig.toml"          # a cell's own base rig (a name or a path)

:func:`load_sweep` validates the file and resolves every cell into its own component and rig
spec (the overrides applied, re-validated, and the part checked to fit the image) before anything
runs; every problem is a :class:`rig.core.SpecError` naming the sweep file and the field.  A cell's
draws come from :func:`cell_seed`, a hash of the sweep seed and the cell's key without its method,
so a cell keeps its numbers when the grid around it grows, and cells that differ only in the
method see the same trials; with ``draws = "sweep"`` every cell draws from the sweep's seed itself
(``rig budget`` runs its sources so, on the same trials).
"""

from __future__ import annotations

import hashlib
import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rig.core import (
    ComponentSpec,
    NonNegFloat,
    RigSpec,
    SpecError,
    UsageError,
    check_fits,
    load_component,
    load_rig,
    validation_reason,
)
from rig.evaluate import ESTIMATORS, HEADLINE_ENVELOPE
from rig.render import RenderSettings
from rig.sim import commanded_angles

__all__ = [
    "RENDERED_METHODS",
    "RENDERED_ONLY",
    "ANALYTIC_ONLY",
    "Method",
    "PositiveInt",
    "Overrides",
    "Grid",
    "SweepSpec",
    "Cell",
    "Sweep",
    "cell_key",
    "cell_seed",
    "load_sweep",
    "definition",
]

RENDERED_METHODS = (*ESTIMATORS, "envelope")


# axes that mean something in one mode only
RENDERED_ONLY = ("bit_depth", "spp")


ANALYTIC_ONLY = ("noise_um",)


Method = Literal["noniterative", "iterative", "joint", "map", "envelope"]


PositiveInt = Annotated[int, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Overrides(_Model):
    """One cell's overrides of the base specs (each axis optional)."""

    angle_error_deg: NonNegFloat | None = None  # rig shaft.amplitude_deg
    runout_um: NonNegFloat | None = None  # rig runout.amplitude_um
    noise_um: NonNegFloat | None = None  # rig image.noise_um (analytic)
    bit_depth: Literal[8, 12, 16] | None = None  # rig sensor.bit_depth (rendered)
    spp: PositiveInt | None = None  # rig render.spp (rendered)
    component: str | None = None  # a component name or path
    rig: str | None = None  # a rig name or path: the cell's base rig instead of the sweep's
    pins: PositiveInt | None = None  # shorthand for component = "table1-<pins>pin"
    views: Annotated[int, Field(ge=2)] | None = None  # K views at 360 k / K deg
    method: Method | None = None  # this cell runs this method only


class Grid(_Model):
    """Axis -> values; the cells are their Cartesian product."""

    angle_error_deg: list[NonNegFloat] | None = Field(None, min_length=1)
    runout_um: list[NonNegFloat] | None = Field(None, min_length=1)
    noise_um: list[NonNegFloat] | None = Field(None, min_length=1)
    bit_depth: list[Literal[8, 12, 16]] | None = Field(None, min_length=1)
    spp: list[PositiveInt] | None = Field(None, min_length=1)
    component: list[str] | None = Field(None, min_length=1)
    rig: list[str] | None = Field(None, min_length=1)
    pins: list[PositiveInt] | None = Field(None, min_length=1)
    views: list[Annotated[int, Field(ge=2)]] | None = Field(None, min_length=1)
    method: list[Method] | None = Field(None, min_length=1)


class SweepSpec(_Model):
    name: str
    description: str = ""
    component: str
    rig: str = "default"
    seed: Annotated[int, Field(ge=0)] = 0
    trials: PositiveInt
    mode: Literal["analytic", "rendered"] = "analytic"
    methods: list[Method] | None = Field(None, min_length=1)
    images: str | None = None  # rendered mode: write the views' PNGs here (relative to --out)
    crop: bool = True  # rendered mode: render only the window around the tips and line L
    # commanded angles: the rig's (K evenly spread with a views axis), or an occlusion-free plan of
    # K angles per cell (rig.sim.commanded_angles, as rig render's auto / auto-crb)
    angles: Literal["rig", "auto", "auto-crb"] = "rig"
    # cell: each cell draws from its own seed (cell_seed); sweep: every cell from the sweep's seed
    # itself, so all cells see the same trials (those of rig render --seed SEED with the cell's specs)
    draws: Literal["cell", "sweep"] = "cell"
    grid: Grid | None = None
    cells: list[Overrides] | None = Field(None, min_length=1)

    @model_validator(mode="after")
    def _consistent(self) -> SweepSpec:
        if (self.grid is None) == (self.cells is None):
            raise ValueError("grid: give either [grid] or [[cells]] (one of them)")
        allowed = RENDERED_METHODS if self.mode == "rendered" else ESTIMATORS
        for m in self.methods or ():
            if m not in allowed:
                raise ValueError(
                    f"methods: '{m}' is not a method of {self.mode} mode (choose from {', '.join(allowed)})"
                )
        if self.images is not None and self.mode != "rendered":
            raise ValueError("images: only rendered mode writes images")
        if self.methods is not None and len(set(self.methods)) != len(self.methods):
            raise ValueError("methods: a method is listed twice")
        if self.grid is not None:
            grid = self.grid.model_dump(exclude_none=True)
            for axis, values in grid.items():
                if len(set(map(str, values))) != len(values):
                    raise ValueError(f"grid.{axis}: a value is listed twice")
            if "component" in grid and "pins" in grid:
                raise ValueError("grid.pins: give component or pins, not both")
        return self


@dataclass(frozen=True)
class Cell:
    """One resolved cell of a sweep."""

    index: int
    key: str  # "axis=value,..." over its overrides, sorted by axis; "base" without any
    overrides: dict
    component: ComponentSpec
    rig: RigSpec
    methods: tuple[str, ...]
    seed: int  # the seed of its draws (:func:`cell_seed`)

    @property
    def commanded_deg(self) -> list[float]:
        return list(self.rig.shooting.angles_deg)

    def axis_values(self) -> dict:
        """The value of every override axis in this cell, the base's where it does not override it."""
        return {
            "angle_error_deg": self.rig.shaft.amplitude_deg,
            "runout_um": self.rig.runout.amplitude_um,
            "noise_um": self.rig.image.noise_um,
            "bit_depth": self.rig.sensor.bit_depth,
            "spp": self.rig.render.spp,
            "component": self.component.name,
            "rig": self.rig.name,
            "pins": len(self.component.pins),
            "views": len(self.rig.shooting.angles_deg),
        }


@dataclass(frozen=True)
class Sweep:
    spec: SweepSpec
    path: Path
    cells: tuple[Cell, ...]

    @property
    def axes(self) -> list[str]:
        """The override axes the sweep uses, in the file's order."""
        if self.spec.grid is not None:
            return list(self.spec.grid.model_dump(exclude_none=True))
        seen = {}
        for c in self.spec.cells:
            seen.update(dict.fromkeys(c.model_dump(exclude_none=True)))
        return list(seen)

    @property
    def tasks(self) -> int:
        return len(self.cells) * self.spec.trials


def _format(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def cell_key(overrides: dict) -> str:
    """``axis=value,...`` over a cell's overrides, sorted by axis (``base`` when it has none).

    Parameters
    ----------
    overrides : dict
        Axis -> value (floats written with ``:g``).

    Returns
    -------
    str

    Examples
    --------
    >>> from rig.sweep._spec import cell_key
    >>> cell_key({"pins": 8, "angle_error_deg": 0.5})
    'angle_error_deg=0.5,pins=8'
    >>> cell_key({})
    'base'
    """
    return ",".join(f"{a}={_format(v)}" for a, v in sorted(overrides.items())) or "base"


def cell_seed(seed: int, overrides: dict) -> int:
    """The seed of a cell's draws: a stable hash of the sweep seed and the cell's key without its method
    (the same on every machine and Python process), 63 bits.

    Parameters
    ----------
    seed : int
        The sweep's seed.
    overrides : dict
        The cell's overrides (:func:`cell_key`).

    Returns
    -------
    int
        In [0, 2**63).

    Examples
    --------
    Cells that differ only in the method see the same trials:

    >>> from rig.sweep._spec import cell_seed
    >>> cell_seed(7, {"pins": 8}) == cell_seed(7, {"pins": 8, "method": "map"}) != cell_seed(8, {"pins": 8})
    True
    """
    key = cell_key({a: v for a, v in overrides.items() if a != "method"})
    digest = hashlib.sha256(f"rig-sweep:{seed}:{key}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _fail(path: Path, exc: ValidationError | ValueError) -> SpecError:
    if isinstance(exc, ValidationError):
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        field, reason = validation_reason(errors[0], SweepSpec)
        return SpecError(path, field, reason)
    return SpecError(path, "", str(exc))


def _spec_path(base: Path, text: str) -> str:
    """A component/rig given as a path is taken relative to the sweep file's folder."""
    if "/" in text or text.endswith(".toml"):
        candidate = base / text
        return str(candidate) if candidate.is_file() else text
    return text


def _load_spec(loader, name: str, path: Path, field: str):
    try:
        return loader(_spec_path(path.parent, name))
    except SpecError as exc:
        if exc.field:  # a problem inside that spec file: its own message names it
            raise
        raise SpecError(path, field, exc.reason) from None


def _apply(
    component: ComponentSpec, rig: RigSpec, overrides: dict, path: Path, where: str, label: str, angles: str = "rig"
):
    """The cell's specs: the base ones with the overrides applied and validated again.

    ``where`` names the table of the overrides (``grid``, ``cells[i]``), ``label`` the cell in messages;
    ``angles`` other than ``rig`` replaces the commanded angles by the cell's occlusion-free plan."""
    if "pins" in overrides:
        component = _load_spec(load_component, f"table1-{overrides['pins']}pin", path, f"{where}.pins")
    elif "component" in overrides:
        component = _load_spec(load_component, overrides["component"], path, f"{where}.component")
    if "rig" in overrides:
        rig = _load_spec(load_rig, overrides["rig"], path, f"{where}.rig")
    data = rig.model_dump()
    targets = {
        "angle_error_deg": ("shaft", "amplitude_deg"),
        "runout_um": ("runout", "amplitude_um"),
        "noise_um": ("image", "noise_um"),
        "bit_depth": ("sensor", "bit_depth"),
        "spp": ("render", "spp"),
    }
    for axis, (table, field) in targets.items():
        if axis in overrides:
            data[table][field] = overrides[axis]
    if "views" in overrides:
        k = overrides["views"]
        data["shooting"]["angles_deg"] = [360.0 * i / k for i in range(k)]
    try:
        rig = RigSpec.model_validate(data)
    except ValidationError as exc:
        field, reason = validation_reason(exc.errors()[0], RigSpec)
        raise SpecError(path, label, f"the rig with these overrides is invalid: {field}: {reason}") from None
    try:
        check_fits(component, rig)
    except SpecError as exc:
        raise SpecError(path, label, str(exc)) from None
    if angles != "rig":
        try:
            plan = commanded_angles(angles, component, rig)
        except UsageError as exc:
            raise SpecError(path, f"{label}.angles" if where == "grid" else f"{where}.angles", str(exc)) from None
        rig = rig.model_copy(update={"shooting": rig.shooting.model_copy(update={"angles_deg": plan})})
    return component, rig


def load_sweep(path: str | Path) -> Sweep:
    r"""Read, validate and resolve a sweep file.

    Parameters
    ----------
    path : str or os.PathLike
        The sweep file (TOML; docs/commands/sweep.md); a component or rig given as a path in it is
        taken relative to the file's folder.

    Returns
    -------
    Sweep
        ``spec`` (the validated :class:`SweepSpec`), ``path`` and ``cells``: each :class:`Cell` with
        its ``index``, ``key`` (:func:`cell_key`), ``overrides``, resolved ``component`` and ``rig``,
        ``methods`` and ``seed`` (:func:`cell_seed`); ``axes`` and ``tasks`` (cells x trials).

    Raises
    ------
    rig.core.SpecError
        One line naming the file, the field and the reason: no such file, invalid TOML, an
        unknown or invalid field, an axis of the other mode, a cell listed twice, a base spec that
        cannot be loaded, or a cell whose specs are invalid or whose part does not fit the image.

    Examples
    --------
    ``rig sweep SWEEP.toml --out DIR`` reads its file this way; a 2 x 2 grid:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from rig.sweep import load_sweep
    >>> text = 'component = "table1-2pin"\ntrials = 10\n[grid]\nangle_error_deg = [0.1, 0.5]\npins = [2, 4]\n'
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "small.toml"
    ...     _ = path.write_text(text)
    ...     sweep = load_sweep(path)
    >>> sweep.spec.name, sweep.spec.mode, sweep.axes, sweep.tasks
    ('small', 'analytic', ['angle_error_deg', 'pins'], 40)
    >>> for cell in sweep.cells:
    ...     print(cell.index, cell.key)
    0 angle_error_deg=0.1,pins=2
    1 angle_error_deg=0.1,pins=4
    2 angle_error_deg=0.5,pins=2
    3 angle_error_deg=0.5,pins=4
    >>> sweep.cells[3].methods, len(sweep.cells[3].component.pins), sweep.cells[3].rig.shaft.amplitude_deg
    (('noniterative', 'iterative', 'joint', 'map'), 4, 0.5)
    >>> load_sweep("no-such-sweep.toml")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    rig.core.SpecError: no-such-sweep.toml: no such file
    """
    path = Path(path)
    try:
        if not path.is_file():
            raise SpecError(path, "", "no such file")
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(path, "", f"invalid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise SpecError(path, "", f"not UTF-8 text (byte {exc.start}): a binary file or another encoding") from None
    except OSError as exc:  # a name the OS refuses, no permission
        raise SpecError(path, "", f"cannot be read ({(exc.strerror or str(exc)).lower()})") from None
    data.setdefault("name", path.stem)
    try:
        spec = SweepSpec.model_validate(data)
    except (ValidationError, ValueError) as exc:
        raise _fail(path, exc) from None
    base_component = _load_spec(load_component, spec.component, path, "component")
    base_rig = _load_spec(load_rig, spec.rig, path, "rig")
    if spec.grid is not None:
        grid = spec.grid.model_dump(exclude_none=True)
        combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
        wheres = ["grid"] * len(combos)
    else:
        combos = [c.model_dump(exclude_none=True) for c in spec.cells]
        wheres = [f"cells[{i}]" for i in range(len(combos))]
    default_methods = RENDERED_METHODS if spec.mode == "rendered" else ESTIMATORS
    cells, keys = [], set()
    for i, (overrides, where) in enumerate(zip(combos, wheres)):
        for axis in overrides:
            wrong = RENDERED_ONLY if spec.mode == "analytic" else ANALYTIC_ONLY
            if axis in wrong:
                raise SpecError(
                    path,
                    f"{where}.{axis}",
                    f"applies to {'rendered' if spec.mode == 'analytic' else 'analytic'} mode only"
                    + (" (rendered noise comes from the rig's [sensor])" if axis == "noise_um" else ""),
                )
        if "component" in overrides and "pins" in overrides:
            raise SpecError(path, f"{where}.pins", "give component or pins, not both")
        if "method" in overrides:
            if overrides["method"] not in default_methods:
                raise SpecError(
                    path,
                    f"{where}.method",
                    f"'{overrides['method']}' is not a method of {spec.mode} "
                    f"mode (choose from {', '.join(default_methods)})",
                )
            methods = (overrides["method"],)
        else:
            methods = tuple(spec.methods or default_methods)
        key = cell_key(overrides)
        if key in keys:
            raise SpecError(path, where, f"cell {key} is listed twice")
        keys.add(key)
        label = f"{where} (cell {key})" if where == "grid" else where
        component, rig = _apply(base_component, base_rig, overrides, path, where, label, spec.angles)
        if spec.mode == "rendered":
            try:
                RenderSettings(spp=rig.render.spp, sampler=rig.render.sampler).check()
            except UsageError as exc:
                raise SpecError(path, f"{label}.spp" if "spp" in overrides else label, str(exc)) from None
        seed = spec.seed if spec.draws == "sweep" else cell_seed(spec.seed, overrides)
        cells.append(Cell(i, key, overrides, component, rig, methods, seed))
    return Sweep(spec, path, tuple(cells))


def definition(sweep: Sweep) -> dict:
    """What makes two runs the same sweep: the resolved definition (compared on resume)."""
    spec = sweep.spec
    return {
        "name": spec.name,
        "component": spec.component,
        "rig": spec.rig,
        "seed": spec.seed,
        "trials": spec.trials,
        "mode": spec.mode,
        "methods": list(spec.methods or []),
        "images": spec.images,
        "crop": spec.crop,
        "angles": spec.angles,
        **({"draws": spec.draws} if spec.draws != "cell" else {}),  # a sweep from before draws existed resumes
        "envelope": HEADLINE_ENVELOPE if spec.mode == "rendered" else None,
        "grid": spec.grid.model_dump(exclude_none=True) if spec.grid is not None else None,
        "cell_list": [c.model_dump(exclude_none=True) for c in spec.cells] if spec.cells is not None else None,
        "cells": [
            {
                "cell": c.index,
                "cell_key": c.key,
                "overrides": c.overrides,
                "methods": list(c.methods),
                "seed": c.seed,
                "component": c.component.model_dump(mode="json"),
                "rig": c.rig.model_dump(mode="json"),
            }
            for c in sweep.cells
        ],
    }
