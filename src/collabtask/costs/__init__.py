"""Cost functions over named constraint axes (paper Section 3, Figures 4-6)."""

from ._encoding import (
    ENCODINGS,
    GRID8_STEPS,
    PWL16_ABS_ERROR,
    PWL16_REL_ERROR,
    CostEncodingError,
    decode_cost,
    encode_cost,
    encoded_size,
)
from ._function import Axis, CostFunction, FloatArray

__all__ = [
    "ENCODINGS",
    "GRID8_STEPS",
    "PWL16_ABS_ERROR",
    "PWL16_REL_ERROR",
    "Axis",
    "CostEncodingError",
    "CostFunction",
    "FloatArray",
    "decode_cost",
    "encode_cost",
    "encoded_size",
]
