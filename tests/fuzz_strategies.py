"""Hypothesis strategies the fuzz modules share."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st


def env_actions(n: int) -> st.SearchStrategy:
    """Actions for an env whose action space is a box of ``n`` values in [-1, 1]: valid ones (float64 and
    float32), values just outside or not finite, and the wrong shape, type or nothing at all."""
    values = st.one_of(
        st.floats(-1.0, 1.0), st.sampled_from([-1.0, 1.0, 0.0, 1.0 + 1e-6, -1.5, 2.0, math.nan, math.inf])
    )
    return st.one_of(
        st.lists(values, min_size=n, max_size=n).map(np.array),
        st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n).map(lambda a: np.array(a, np.float32)),
        st.sampled_from([np.zeros(n - 1), np.zeros((2, n)), ["0"] * n, None, "zeros", [True] * n]),
    )
