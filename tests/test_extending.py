"""docs/extending.md's examples run as they stand: a movement model, a reward term and a sensor stage, each
registered by name (the page's Python blocks, in order, in one namespace), and the registries behind them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from wildsim.core.registry import ANIMAL_MODELS, REWARD_TERMS, Registry

PAGE = Path(__file__).resolve().parent.parent / "docs" / "extending.md"


def test_the_pages_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", PAGE.read_text(), re.S)
    assert len(blocks) == 3
    scope: dict = {}
    try:
        for code in blocks:
            exec(compile(code, str(PAGE), "exec"), scope)  # noqa: S102 - our own documentation
        assert "restless" in ANIMAL_MODELS.names() and "altitude" in REWARD_TERMS.names()
        assert scope["info"]["visible"].shape == (4, 1, 1)
    finally:
        ANIMAL_MODELS.unregister("restless")
        REWARD_TERMS.unregister("altitude")


def test_a_registry_names_its_parts_and_imports_an_entry_point_on_first_use():
    r = Registry("widget", "wildsim.widgets", flags=("synthetic",))
    r.register("a", object(), synthetic=True)
    r.register("b", "json:dumps", synthetic=False)
    assert r.names() == ("a", "b") and r.names(synthetic=True) == ("a",)
    import json

    assert r.get("b") is json.dumps
    with pytest.raises(ValueError, match="already registered"):
        r.register("a", object(), synthetic=True)
    with pytest.raises(ValueError, match="needs synthetic="):
        r.register("c", "json:loads")
    with pytest.raises(KeyError, match="unknown widget 'z'; registered: \\('a', 'b'\\)"):
        r.get("z")


def test_an_unknown_reward_term_is_refused_naming_the_registered_ones():
    from wildsim.config import ConfigError, resolve

    with pytest.raises(ConfigError, match="reward.weights: unknown term 'nope'; terms are .*'trade'"):
        resolve("paper-single", **{"reward.weights": [["nope", 1.0]]})


def test_a_registered_model_that_is_not_synthetic_reaches_the_command_line():
    import argparse

    from wildsim.task import animals
    from wildsim.tools import cli

    animals.register("still", animals.get("crw"), synthetic=False)  # not one of the paper's fitted four
    try:
        one, many = argparse.ArgumentParser(), argparse.ArgumentParser()
        cli.add_behaviour(one)
        cli.add_behaviour(many, many=True, default="all")
        assert one.parse_args(["--behaviour", "still"]).behaviour == "still"
        assert many.parse_args(["--behaviour", "still,crw"]).behaviour == ["still", "crw"]
        assert many.parse_args([]).behaviour == ["crw", "ee", "poi", "lpoi"]  # all: the synthetic ones
        with pytest.raises(ValueError, match="unknown 'zigzag'; choose from crw, ee, poi, lpoi, replay, still"):
            cli.behaviours("zigzag")
    finally:
        animals.unregister("still")
