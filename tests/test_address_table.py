"""Arrays handed to compiled code through a table of their addresses."""

from __future__ import annotations

import copy

import numba as nb
import numpy as np
import pytest

from vendemmia.address_table import (
    AddressTable,
    HoldsAddresses,
    matrix_f64,
    matrix_i8,
    vector_f64,
    vector_i8,
    vector_i32,
    vector_i64,
)
from vendemmia.errors import ConfigurationError

LAYOUT = (
    ("a", np.float64, 1),
    ("b", np.float64, 2),
    ("c", np.int64, 1),
    ("d", np.int32, 1),
    ("e", np.int8, 1),
    ("f", np.int8, 2),
)


@nb.njit(cache=False)
def _sums(table: np.ndarray) -> np.ndarray:
    """Sum of each buffer as the compiled side sees it, and a write through the table."""
    out = np.zeros(7)
    out[0] = vector_f64(table, 0).sum()
    out[1] = matrix_f64(table, 1).sum()
    out[2] = vector_i64(table, 2).sum()
    out[3] = vector_i32(table, 3).sum()
    out[4] = vector_i8(table, 4).sum()
    out[5] = matrix_i8(table, 5).sum()
    out[6] = table[3 * 6]  # the first scalar slot
    matrix_f64(table, 1)[1, 2] = -1.0
    return out


def _buffers() -> dict[str, np.ndarray]:
    return {
        "a": np.arange(4.0), "b": np.arange(6.0).reshape(2, 3),
        "c": np.array([5, 6], dtype=np.int64), "d": np.array([7, 8, 9], dtype=np.int32),
        "e": np.array([1, 2], dtype=np.int8), "f": np.ones((2, 2), dtype=np.int8),
    }


def test_compiled_code_reads_and_writes_the_buffers_in_place() -> None:
    buffers = _buffers()
    table = AddressTable("test", LAYOUT, buffers, ("answer",))
    table.set_scalar("answer", 42)
    sums = _sums(table.table)
    np.testing.assert_array_equal(sums, [6.0, 15.0, 11.0, 24.0, 3.0, 4.0, 42.0])
    assert buffers["b"][1, 2] == -1.0  # written through the table
    assert table.buffer("c") is buffers["c"]


def test_lengths_and_alternatives_change_what_the_compiled_side_sees() -> None:
    buffers = _buffers()
    other = np.full(4, 10.0)
    buffers["a"] = (buffers["a"], other)
    table = AddressTable("test", LAYOUT, buffers, ("answer",))
    table.set_length("a", 2)
    assert _sums(table.table)[0] == 1.0  # 0 + 1
    table.use("a", 1)
    assert _sums(table.table)[0] == 20.0  # the other array's first two entries
    table.set_length("a", 0)
    assert _sums(table.table)[0] == 0.0
    with pytest.raises(ConfigurationError, match="'a' cannot have length 5"):
        table.set_length("a", 5)
    with pytest.raises(ConfigurationError, match="'b' cannot have length"):
        table.set_length("b", 1)  # a matrix


@pytest.mark.parametrize("name, bad", [
    ("a", np.arange(8.0)[::2]),  # not contiguous
    ("a", np.arange(4, dtype=np.float32)),  # another dtype
    ("b", np.arange(6.0)),  # another number of dimensions
    ("c", None),  # missing
    ("a", (np.arange(4.0), np.arange(3.0))),  # alternatives of two shapes
])
def test_buffers_it_would_misread_are_refused(name, bad) -> None:
    buffers = _buffers()
    buffers[name] = bad
    with pytest.raises(ConfigurationError, match=f"test: buffer '{name}'"):
        AddressTable("test", LAYOUT, buffers)


def test_read_only_buffers_are_refused() -> None:
    buffers = _buffers()
    buffers["a"].flags.writeable = False
    with pytest.raises(ConfigurationError, match="'a' must be a writeable"):
        AddressTable("test", LAYOUT, buffers)


def test_owners_of_addresses_refuse_copies() -> None:
    class Owner(HoldsAddresses):
        pass

    import pickle

    for owner in (Owner(), AddressTable("test", LAYOUT, _buffers())):
        for action in (copy.copy, copy.deepcopy):
            with pytest.raises(TypeError, match="cannot be copied"):
                action(owner)
        with pytest.raises(TypeError, match="cannot be pickled"):
            pickle.dumps(owner)
