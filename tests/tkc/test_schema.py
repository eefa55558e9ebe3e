"""tkc.schema: the input-file checks and their one-sentence errors."""
from __future__ import annotations

import pytest

from tkc.errors import InputError
from tkc.schema import check_format, check_object, field_error
from tkc.testing import assert_says


def test_field_error_names_file_field_value_and_expectation():
    e = field_error("D/demo.json", '"task"', 3, "a string")
    assert isinstance(e, InputError)
    assert str(e) == "'D/demo.json': \"task\" holds 3 (a number); expected a string (fix or re-record it)"


@pytest.mark.parametrize("value, holds", [
    (None, "null"), (True, "true (a boolean)"), ("ab", "'ab' (a string)"), (1.5, "1.5 (a number)"),
    ([1, 2], "a list of 2 item(s)"), ({"a": 1}, "an object"),
])
def test_field_error_says_what_the_field_holds(value, holds):
    assert f"holds {holds};" in str(field_error("f", "k", value, "x"))


def test_field_error_shortens_a_long_string():
    msg = str(field_error("f", "k", "x" * 100, "y"))
    assert "'" + "x" * 40 + "...'" in msg and "x" * 41 not in msg


def test_check_object_returns_a_dict_and_refuses_anything_else():
    d = {"a": 1}
    assert check_object(d, "f.json", "demonstration", "re-record it") is d
    with pytest.raises(InputError) as e:
        check_object([], "f.json", "demonstration", "re-record it")
    assert_says(e, source="'f.json'", value="a list of 0 item(s)", says=["not a JSON object", "expected a demonstration",
                                                                          "re-record it"])


def test_check_format_accepts_versions_up_to_the_current():
    assert check_format({"format": "tkc-demo", "version": 1}, "d", "tkc-demo", 2, "fix", "demonstration") == 1
    assert check_format({"format": "tkc-demo", "version": 2}, "d", "tkc-demo", 2, "fix", "demonstration") == 2


def test_check_format_refuses_another_format():
    with pytest.raises(InputError) as e:
        check_format({"format": "tkc-eval", "version": 1}, "d", "tkc-demo", 1, "fix", "demonstration")
    assert_says(e, source="'d'", key='"format"', value="tkc-eval", allowed='expected "tkc-demo": this is not a demonstration',
                says="fix")


@pytest.mark.parametrize("v, shown", [(None, "null"), ("1", "'1' (a string)"), (True, "true (a boolean)"),
                                      (1.0, "1.0 (a number)")])
def test_check_format_refuses_a_version_that_is_no_integer(v, shown):
    with pytest.raises(InputError) as e:
        check_format({"format": "tkc-demo", "version": v}, "d", "tkc-demo", 1, "fix", "demonstration")
    assert_says(e, source="'d'", key='"version"', allowed="expected an integer format version such as 1",
                says=[f"holds {shown}", "(fix)"])


def test_check_format_refuses_version_0_and_a_newer_version():
    with pytest.raises(InputError) as e:
        check_format({"format": "tkc-demo", "version": 0}, "d", "tkc-demo", 1, "fix", "demonstration")
    assert_says(e, source="'d'", key='"version"', value=0, allowed="a format version from 1 to 1")
    with pytest.raises(InputError) as e:
        check_format({"format": "tkc-demo", "version": 3}, "d", "tkc-demo", 1, "fix", "demonstration")
    assert_says(e, source="'d'", value=3, says=["newer than this tkc understands (1)", "upgrade tkc"])
