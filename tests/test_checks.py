"""vestim.checks: the shared boundary checks (numbers, unknown keys, single-table files)."""

import math

import pytest

from vestim.checks import first_unknown, is_number, single_table
from vestim.errors import InputError, ParameterError


@pytest.mark.parametrize("value", [0, 1, -2.5, 1e300, 3.0])
def test_finite_reals_are_numbers(value):
    assert is_number(value)


@pytest.mark.parametrize("value", [True, False, math.nan, math.inf, -math.inf, "1", None, [1.0], 1j])
def test_bools_non_finite_and_other_types_are_not(value):
    assert not is_number(value)


def test_first_unknown_is_the_first_in_sorted_order():
    assert first_unknown({"b": 1, "z": 2, "a": 3}, ("b",)) == "a"
    assert first_unknown(["x", "y"], {"x", "y", "w"}) is None


def test_single_table_names_the_file_and_the_stray_key():
    assert single_table({"spread": {"mass": {}}}, "f.toml", "spread", "tables") == {"mass": {}}
    assert single_table({}, "f.toml", "spread", "tables") == {}
    with pytest.raises(InputError, match=r"^f.toml: unknown table or key 'other' \(expected \[spread.<q>\] tables\)$"):
        single_table({"spread": {}, "other": 1}, "f.toml", "spread", "[spread.<q>] tables")
    with pytest.raises(ParameterError, match="'spread' must be a table"):
        single_table({"spread": 3}, "f.toml", "spread", "tables", ParameterError)
