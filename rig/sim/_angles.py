"""The commanded shooting angles of a run: a list of degrees, or ``auto`` / ``auto-crb`` plans."""

from __future__ import annotations

import numpy as np

from rig.core import UsageError

from ._occlusion import plan_angles


def commanded_angles(spec: str, component, rig) -> list[float]:
    """Commanded shaft angles, deg, from ``--angles``: paper (k*45 deg), auto (occlusion-free, evenly
    spread), auto-crb (occlusion-free, placed to lower the Cramer-Rao bound) or a comma list."""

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
        except ValueError as exc:
            raise UsageError(f"--angles {spec}: {exc}") from None
    try:
        angles = [float(a) for a in spec.split(",") if a.strip()]
    except ValueError:
        raise UsageError(f"--angles must be paper, auto or degrees separated by commas, got '{spec}'") from None
    if len(angles) < 2:
        raise UsageError(f"--angles needs at least 2 angles, got '{spec}'")
    bad = next((a for a in angles if not -360.0 <= a <= 720.0), None)  # also NaN and inf
    if bad is not None:
        raise UsageError(f"--angles: {bad:g} is not a shaft angle in degrees (-360 to 720), in '{spec}'")
    turns = np.mod(angles, 360.0)
    for i in range(len(angles)):
        for j in range(i):
            if min(abs(turns[i] - turns[j]), 360.0 - abs(turns[i] - turns[j])) < 1e-6:
                raise UsageError(
                    f"--angles: views {j} and {i} ({angles[j]:g} and {angles[i]:g} deg) are at the "
                    f"same shaft angle; each view is a distinct shaft position (repeat the trial "
                    f"to repeat a view)"
                )
    return angles
