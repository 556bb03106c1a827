"""Pin cross-sections the pipeline can be told of: round (its default model) or rectangular.

A section lies in a plane perpendicular to the pin's axis, in the part frame (x, z) about the
axis (lengths mm).  Both kinds are centrally symmetric, so a silhouette seen along any line of
sight is bounded by two rays at the same support distance from the axis (the line of sight
through the axis is the silhouette's centre line without perspective; with it, the two tangent
rays from the optical centre touch at different depths and the centre line is slightly off).

Two of its functions serve the stages:

* the *support* h(d) = max over the section of d . p (unit d): a ray that bounds a silhouette,
  with unit normal n into it, passes at distance h(-n) from the axis.  A circle's is its radius
  in every direction; a rectangle of half sides (a/2, b/2) along its unit axes (e1, e2) has
  h(d) = (a/2) |d . e1| + (b/2) |d . e2|, between the inscribed radius min(a, b)/2 and the
  half-diagonal.  The envelope's known-radius fit (:func:`pipeline.envelope.circle_fit_to_rays`)
  asks it per ray.
* the *radial distance* rho(d), how far the boundary is from the axis along unit d: a circle's
  radius; a rectangle's 1 / max(|d . e1| / (a/2), |d . e2| / (b/2)).  The tip features' height
  correction (:meth:`pipeline.features.PartModel.rim_distances_mm`) asks it toward the camera:
  the lowest silhouette point of a flat end face is its boundary's point nearest the camera.

A chamfered tip's end face is the section shrunk by the chamfer's leg on every side
(:meth:`PinSection.inset`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SECTION_SHAPES", "PinSection"]

SECTION_SHAPES = ("round", "rect")


@dataclass(frozen=True)
class PinSection:
    """One pin's cross-section in the part frame: a circle or a rectangle about the pin's axis.

    Build it with :meth:`round` or :meth:`rect`.

    Parameters
    ----------
    shape : {"round", "rect"}
        A circle or a rectangle.
    sides_mm : tuple of float (2,)
        The extent (a, b) along the section's own axes, mm: a circle's diameter twice; a
        rectangle's sides, a along e1 = (cos t, sin t), b along e2 = (-sin t, cos t).
    rotation_rad : float, optional
        t, the rectangle's turn about the pin's axis from the part frame's +X toward +Z, rad
        (the component spec's ``section_rotation_deg``; the opposite sense to the shaft
        rotation's).  0 for a circle.  Default 0.

    Raises
    ------
    ValueError
        An unknown shape, a side not positive and finite, or a circle with two different
        diameters or a turn.

    Examples
    --------
    >>> import numpy as np
    >>> from pipeline.sections import PinSection
    >>> square = PinSection.rect(0.64, 0.64)
    >>> square.support_mm(np.array([[1.0, 0.0], [np.sqrt(0.5), np.sqrt(0.5)]]))  # face on, corner on
    array([0.32      , 0.45254834])
    >>> PinSection.round(0.64).support_mm(np.array([[1.0, 0.0], [0.0, 1.0]]))
    array([0.32, 0.32])
    >>> PinSection("round", (0.6, 0.5))
    Traceback (most recent call last):
        ...
    ValueError: a round section has one diameter and no turn (got sides (0.6, 0.5) mm, turn 0 rad)
    """

    shape: str
    sides_mm: tuple[float, float]
    rotation_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in SECTION_SHAPES:
            raise ValueError(f"unknown section shape '{self.shape}' (choose from {', '.join(SECTION_SHAPES)})")
        if len(self.sides_mm) != 2 or not all(np.isfinite(s) and s > 0 for s in self.sides_mm):
            raise ValueError(f"a section's sides must be two positive lengths, mm (got {self.sides_mm!r})")
        if self.shape == "round" and (self.sides_mm[0] != self.sides_mm[1] or self.rotation_rad != 0):
            raise ValueError(
                f"a round section has one diameter and no turn (got sides {tuple(self.sides_mm)} mm, "
                f"turn {self.rotation_rad:g} rad)"
            )

    @classmethod
    def round(cls, diameter_mm: float) -> PinSection:
        """A circle of diameter ``diameter_mm``, mm.

        Examples
        --------
        >>> from pipeline.sections import PinSection
        >>> PinSection.round(0.6)
        PinSection(shape='round', sides_mm=(0.6, 0.6), rotation_rad=0.0)
        """
        return cls("round", (float(diameter_mm), float(diameter_mm)))

    @classmethod
    def rect(cls, side_a_mm: float, side_b_mm: float, rotation_rad: float = 0.0) -> PinSection:
        """A rectangle of sides a, b, mm, a turned by ``rotation_rad`` from +X toward +Z, rad.

        Examples
        --------
        >>> from pipeline.sections import PinSection
        >>> PinSection.rect(0.64, 0.4, 0.3).sides_mm
        (0.64, 0.4)
        """
        return cls("rect", (float(side_a_mm), float(side_b_mm)), float(rotation_rad))

    def _along_axes(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """|d . e1| and |d . e2| of directions (..., 2)."""
        c, s = np.cos(self.rotation_rad), np.sin(self.rotation_rad)
        return np.abs(d[..., 0] * c + d[..., 1] * s), np.abs(-d[..., 0] * s + d[..., 1] * c)

    def support_mm(self, directions_xz) -> np.ndarray:
        """The support h(d), mm: how far the section reaches along each unit direction.

        A ray bounding the pin's silhouette, its unit normal n pointing into the silhouette,
        passes at h(-n) from the axis (= h(n): the section is centrally symmetric); the
        silhouette's half-width seen along a line of sight is h of the direction across it.

        Parameters
        ----------
        directions_xz : array_like (..., 2)
            Unit directions (x, z) in the part frame.

        Returns
        -------
        ndarray (...)
            h, mm: a circle's radius; a rectangle's (a/2) |d . e1| + (b/2) |d . e2|.

        Examples
        --------
        A 2 x 1 mm rectangle turned a quarter turn (side a along +Z): along +X it reaches 0.5 mm,
        along +Z 1 mm:

        >>> import numpy as np
        >>> from pipeline.sections import PinSection
        >>> np.round(PinSection.rect(2.0, 1.0, np.pi / 2).support_mm(np.array([[1.0, 0.0], [0.0, 1.0]])), 12)
        array([0.5, 1. ])
        """
        d = np.asarray(directions_xz, float)
        if self.shape == "round":
            return np.full(d.shape[:-1], self.sides_mm[0] / 2)
        along_a, along_b = self._along_axes(d)
        return self.sides_mm[0] / 2 * along_a + self.sides_mm[1] / 2 * along_b

    def radial_mm(self, directions_xz) -> np.ndarray:
        """rho(d), mm: how far the boundary is from the axis along each unit direction.

        Parameters
        ----------
        directions_xz : array_like (..., 2)
            Unit directions (x, z) in the part frame.

        Returns
        -------
        ndarray (...)
            rho, mm: a circle's radius; a rectangle's 1 / max(|d . e1| / (a/2), |d . e2| / (b/2)),
            from the inscribed radius (face on) to the half-diagonal (corner on).

        Examples
        --------
        >>> import numpy as np
        >>> from pipeline.sections import PinSection
        >>> np.round(PinSection.rect(0.64, 0.64).radial_mm(np.array([[0.0, -1.0], [-np.sqrt(0.5), -np.sqrt(0.5)]])), 6)
        array([0.32    , 0.452548])
        """
        d = np.asarray(directions_xz, float)
        if self.shape == "round":
            return np.full(d.shape[:-1], self.sides_mm[0] / 2)
        along_a, along_b = self._along_axes(d)
        return 1.0 / np.maximum(along_a / (self.sides_mm[0] / 2), along_b / (self.sides_mm[1] / 2))

    def inset(self, leg_mm: float) -> PinSection:
        """The section shrunk by ``leg_mm`` on every side (a chamfered tip's end face), mm.

        Raises
        ------
        ValueError
            If nothing is left (``leg_mm`` at least half the smaller side).

        Examples
        --------
        >>> from pipeline.sections import PinSection
        >>> square = PinSection.rect(0.64, 0.64, 0.2).inset(0.1)
        >>> square.shape, [round(s, 9) for s in square.sides_mm], square.rotation_rad
        ('rect', [0.44, 0.44], 0.2)
        """
        a, b = (s - 2 * leg_mm for s in self.sides_mm)
        if min(a, b) <= 0:
            raise ValueError(f"an inset of {leg_mm:g} mm leaves nothing of sides {tuple(self.sides_mm)} mm")
        return PinSection(self.shape, (a, b), self.rotation_rad)
