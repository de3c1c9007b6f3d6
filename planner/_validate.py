"""Small input-validation helpers shared by the public functions."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError


def finite_array(
    value: ArrayLike, name: str, *, ndim: int | tuple[int, ...]
) -> NDArray[np.float64]:
    """Return `value` as a float64 array, checking its rank and that it is finite."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a numeric array: {exc}") from None
    allowed = (ndim,) if isinstance(ndim, int) else ndim
    if arr.ndim not in allowed:
        shapes = " or ".join(f"{d}-D" for d in allowed)
        raise InvalidInputError(f"{name} must be {shapes}, got shape {arr.shape}")
    if arr.size and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise InvalidInputError(f"{name} has {bad} NaN or infinite entries")
    return arr
