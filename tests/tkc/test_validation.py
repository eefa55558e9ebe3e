"""tkc.validation: one pydantic model per node and per plugin, tkc's value rules, one formatter."""
from __future__ import annotations

import dataclasses
from typing import Annotated, Literal, Optional, Union

import pydantic
import pytest

from tkc.errors import ConfigError
from tkc.validation import (Node, Range, check_options, check_value, config_error, node_model, opt, plugin_model,
                            validate_node)


@dataclasses.dataclass(frozen=True)
class Inner:
    gain: float = opt(1.0, "a gain", gt=0)


@dataclasses.dataclass(frozen=True)
class Outer:
    count: int = opt(3, "a count", ge=1, le=9)
    mode: Literal["a", "b"] = opt("a")
    inner: Inner = opt(default_factory=Inner)
    size: Optional[Annotated[int, Range(ge=8)]] = opt(None)
    either: Union[int, str] = opt(0)


def test_a_node_validates_into_its_dataclass_with_nested_nodes():
    out = validate_node(Outer, {"count": 4.0, "inner": {"gain": 2}}, "o")
    assert out == Outer(count=4, inner=Inner(gain=2.0)) and isinstance(out.inner, Inner)
    assert isinstance(out.count, int) and isinstance(out.inner.gain, float)
    assert node_model(Outer) is node_model(Outer)  # one model per node, made once


@pytest.mark.parametrize("data, message", [
    ({"count": "3"}, "o.count must be an integer in [1, 9], got '3'"),        # a string is no number
    ({"count": True}, "o.count must be an integer in [1, 9], got true"),      # a bool is no number
    ({"count": 10}, "o.count must be in [1, 9], got 10"),
    ({"mode": "c"}, "o.mode must be one of a, b, got 'c'"),
    ({"inner": {"gain": 0}}, "o.inner.gain must be > 0, got 0"),
    ({"inner": {"gian": 1}}, "o.inner has no option 'gian'; its options are: gain"),
    ({"inner": 5}, "o.inner must be a mapping {gain}, got 5"),
    ({"size": 4}, "o.size must be >= 8, got 4"),
    ({"size": "x"}, "o.size must be an integer >= 8 or null, got 'x'"),
    ({"either": 1.5}, "o.either must be an integer or a string, got 1.5"),
    ({"cnt": 1, "count": 0}, "o has no option 'cnt'; its options are: count, mode, inner, size, either"),
])
def test_each_error_is_one_sentence_with_the_key_the_value_and_what_is_allowed(data, message):
    with pytest.raises(ConfigError) as e:
        validate_node(Outer, data, "o")
    assert str(e.value) == message


def test_a_literal_takes_the_value_itself_not_one_equal_to_it():
    assert check_value("p", True, Literal["auto", True, False]) is True
    with pytest.raises(ConfigError, match=r"^p must be one of auto, true, false, got 1$"):
        check_value("p", 1, Literal["auto", True, False])


class Plugin:
    def __init__(self, name: str = "n", source: str = "???", rate: Annotated[float, Range(gt=0)] = 1.0) -> None:
        pass


def test_a_plugins_model_comes_from_its_signature_with_its_own_name_as_name_():
    assert plugin_model(Plugin).model is plugin_model(Plugin).model
    assert check_options(Plugin, {"name_": "x", "source": "s", "rate": 2}, "sensor") == \
        {"name": "x", "source": "s", "rate": 2.0}
    with pytest.raises(ConfigError, match=r"^sensor.source is required by sensor 'p'; set sensor.source=...$"):
        check_options(Plugin, {"source": "???"}, "sensor", label="sensor 'p'")
    with pytest.raises(ConfigError, match=r"^sensor 'p' has no option 'name'; its options are: name_, source, rate$"):
        check_options(Plugin, {"name": "x", "source": "s"}, "sensor", label="sensor 'p'")


def test_the_formatter_names_the_source_of_the_value():
    model = node_model(Outer)
    with pytest.raises(pydantic.ValidationError) as e:
        model.model_validate({"count": 0})
    err = config_error(e.value, Node("o", "o", model), source=lambda key: f"the override {key}=0")
    assert str(err) == "o.count must be in [1, 9], got 0 (from the override o.count=0)"
    broken = config_error(e.value, Node("o", "o", model), source=lambda key: 1 / 0)
    assert str(broken) == "o.count must be in [1, 9], got 0"  # provenance never becomes a second failure
