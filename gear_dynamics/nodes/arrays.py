"""numpy arrays into the sequence fields of ROS messages, without a Python list in between.

A generated message's setter stores an ``array.array`` of the field's type code as it is; a list
is checked element by element in Python (type, then range) and converted. Filling the seven
sample fields of a 736-sample MeshStateBlock took 0.021 against 0.194 ms (400 samples: 0.019
against 0.110 ms) in one run of bench/bench_messages.py; serialising costs the same either way,
and the values are the same bits.
"""
from __future__ import annotations

import array

import numpy as np


def float64_field(values) -> array.array:
    """A ``float64[]`` field's value: the array's bits, as array('d')."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def int8_field(values) -> array.array:
    """An ``int8[]`` field's value, as array('b') (values outside int8 are refused)."""
    v = np.asarray(values)
    if v.size and (v.min() < -128 or v.max() > 127):
        raise ValueError(f"int8 field: values {v.min()}..{v.max()} outside -128..127")
    out = array.array("b")
    out.frombytes(np.ascontiguousarray(v, dtype=np.int8).tobytes())
    return out
