"""Feature-extraction behaviours that mutation testing found unpinned (docs/mutation.md, sample of 80)."""

import numpy as np
import pytest

from pipeline.features import FeatureOptions, _nanmean_rows


def test_line_band_rows_zero_is_allowed_and_negative_refused():
    assert FeatureOptions(line_band_rows=0).line_band_rows == 0
    with pytest.raises(ValueError, match="line_band_rows"):
        FeatureOptions(line_band_rows=-1)


def test_nanmean_rows_ignores_the_nans():
    values = np.array([[1.0, np.nan, 3.0, np.nan], [np.nan, 2.0, np.nan, np.nan], [4.0, 5.0, 6.0, 9.0]])
    assert _nanmean_rows(values) == pytest.approx([2.0, 2.0, 6.0])
