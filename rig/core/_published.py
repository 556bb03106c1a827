"""The papers' published figures that the rig compares with (never used to tune anything).

Paper 000 is the iterative pose fit, paper 001 the occlusion intervals and the envelope method.
"""

from __future__ import annotations

__all__ = ["PAPER_TABLE2_MM", "PAPER_TABLE3_MS", "TABLE2_PINS", "TABLE2_VIEWS", "PAPER_TABLE2_MS", "PAPER_MAX_ERROR_MM"]

# paper 001, Table 2: DP15 on its hardware, 30 repeated grips (docs/reproduce.md, "Paper 001")
PAPER_TABLE2_MM = {"mean": 0.0091, "std": 0.0053, "max": 0.0152, "min": 0.0015}


PAPER_TABLE3_MS = {"edges_ms_per_image": 6.834, "envelope_ms": 83.235, "centres_ms": 5.284, "total_ms": 143.191}


TABLE2_PINS = (2, 4, 6, 8)


TABLE2_VIEWS = (3, 4, 6, 8, 12)


# paper 000, Table 2: mean time of the iterative fit, ms (MATLAB 2020a, i7-8550U)
PAPER_TABLE2_MS = {
    2: (5.19, 7.25, 11.86, 17.89, 37.16),
    4: (9.71, 12.93, 22.47, 34.34, 53.16),
    6: (12.92, 18.72, 31.82, 52.17, 104.62),
    8: (17.22, 23.81, 41.59, 64.63, 135.80),
}


PAPER_MAX_ERROR_MM = 0.018
