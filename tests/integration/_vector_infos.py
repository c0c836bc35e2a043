"""Comparison of vector-env infos (dicts of arrays with ``_key`` masks, nested dicts allowed)."""

import numpy as np


def assert_infos_equal(a: dict, b: dict, where: str) -> None:
    """Assert the same keys, dtypes and values, bit for bit, recursively."""
    assert set(a) == set(b), (where, set(a) ^ set(b))
    for key in a:
        if isinstance(a[key], dict):
            assert_infos_equal(a[key], b[key], f"{where}/{key}")
        elif a[key].dtype == object:
            assert list(a[key]) == list(b[key]), (where, key)
        else:
            assert a[key].dtype == b[key].dtype, (where, key, a[key].dtype, b[key].dtype)
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{where}/{key}")
