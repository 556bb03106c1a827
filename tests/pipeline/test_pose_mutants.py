"""Pose-fit behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.pose import fit_shared_centre_circles


def test_shared_centre_circles_without_weight_is_a_value_error():
    # every observation weighted 0: no circle, and the error is a ValueError naming why
    points = np.tile([[1.0, 2.0], [3.0, -1.0]], (5, 1, 1))
    with pytest.raises(ValueError, match="degenerate"):
        fit_shared_centre_circles(points, np.zeros((5, 2)))
