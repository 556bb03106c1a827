"""The commanded shooting angles of a run: the rig's, the paper's, ``auto`` / ``auto-crb`` plans or a list."""

from __future__ import annotations

import numpy as np

from rig.core import ComponentSpec, RigSpec, UsageError

from ._occlusion import plan_angles

__all__ = ["commanded_angles"]


def commanded_angles(spec: str | None, component: ComponentSpec, rig: RigSpec) -> list[float]:
    """Commanded shaft angles, deg, of a run: the one place an angle plan is resolved.

    Parameters
    ----------
    spec : str or None
        None (the rig's ``[shooting] angles_deg``), ``paper`` (k*45 deg), ``auto`` (occlusion-free,
        evenly spread, :func:`plan_angles`), ``auto-crb`` (occlusion-free, placed to lower the
        Cramer-Rao bound) or degrees separated by commas (``0,45,90``).
    component : ComponentSpec
        The part (its occlusion, for the ``auto`` plans).
    rig : RigSpec
        The rig (its angles, and the number of views K of the ``auto`` plans).

    Returns
    -------
    list of float
        The commanded angles, deg, in the order the views are shot.

    Raises
    ------
    UsageError
        A list that is not numbers, fewer than 2 angles, an angle outside -360 to 720 deg
        (NaN and inf too), two views at the same shaft angle, or a plan that the part's occlusion
        does not allow.

    Examples
    --------
    >>> from rig.core import UsageError, load_component, load_rig
    >>> from rig.sim import commanded_angles
    >>> part, rig = load_component("table1-2pin"), load_rig("default")
    >>> commanded_angles(None, part, rig)
    [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]
    >>> commanded_angles("0, 90,180", part, rig)
    [0.0, 90.0, 180.0]
    >>> try:
    ...     commanded_angles("0,360", part, rig)
    ... except UsageError as exc:
    ...     print(str(exc).split(";")[0])
    commanded angles: views 0 and 1 (0 and 360 deg) are at the same shaft angle
    """

    if spec is None:
        return list(rig.shooting.angles_deg)
    if spec == "paper":
        return [45.0 * k for k in range(8)]
    if spec in ("auto", "auto-crb"):
        try:
            return [
                float(a)
                for a in plan_angles(
                    component, rig, len(rig.shooting.angles_deg), selection="crb" if spec == "auto-crb" else "even"
                )
            ]
        except ValueError as exc:  # the plan's geometry: no such angles for this part on this rig
            raise UsageError(f"{spec} angles: {exc}") from None
    try:
        angles = [float(a) for a in spec.split(",") if a.strip()]
    except ValueError:
        raise UsageError(
            f"commanded angles must be paper, auto, auto-crb or degrees separated by commas, got '{spec}'"
        ) from None
    if len(angles) < 2:
        raise UsageError(f"commanded angles: at least 2 are needed, got '{spec}'")
    bad = next((a for a in angles if not -360.0 <= a <= 720.0), None)  # also NaN and inf
    if bad is not None:
        raise UsageError(f"commanded angles: {bad:g} is not a shaft angle in degrees (-360 to 720), in '{spec}'")
    turns = np.mod(angles, 360.0)
    for i in range(len(angles)):
        for j in range(i):
            if min(abs(turns[i] - turns[j]), 360.0 - abs(turns[i] - turns[j])) < 1e-6:
                raise UsageError(
                    f"commanded angles: views {j} and {i} ({angles[j]:g} and {angles[i]:g} deg) are at the "
                    f"same shaft angle; each view is a distinct shaft position (repeat the trial "
                    f"to repeat a view)"
                )
    return angles
