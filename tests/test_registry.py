"""The one registry: one way to build a member of any family, unions derived from
what is registered now, and the module each member came from."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict, ValidationError

from coevo.registry import Registry, UnknownNameError


class AConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["a"] = "a"
    size: int = 1


class BConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["b"] = "b"


class A:
    Config = AConfig

    def __init__(self, config, scale=1):
        self.config, self.scale = config, scale


def test_build_takes_a_config_a_mapping_or_a_name():
    reg = Registry("thing")
    reg.register("a", A, "the first")
    assert reg.build("a").config == AConfig()
    assert reg.build({"kind": "a", "size": 3}, scale=2).config.size == 3
    built = reg.build(AConfig(size=5), 7)
    assert (built.config.size, built.scale) == (5, 7)
    with pytest.raises(ValidationError):
        reg.build({"kind": "a", "size": "many"})
    with pytest.raises(UnknownNameError, match="unknown thing 'c'; known: a"):
        reg.build({"kind": "c"})


def test_the_union_follows_later_registrations_and_listeners_hear_them():
    reg = Registry("thing")
    heard = []
    reg.register("a", A, "the first")
    reg.on_register(lambda: heard.append(reg.names()))
    with pytest.raises(UnknownNameError):
        reg.config({"kind": "b"})
    reg.register("b", object(), "data with a config", BConfig)
    assert reg.config({"kind": "b"}) == BConfig()
    assert heard == [["a", "b"]]
    assert reg.entry("b").module == __name__ and reg.entry("a").config_model is AConfig


def test_a_member_without_a_config_is_built_by_its_name():
    reg = Registry("schedule")
    reg.register("zero", lambda generation, n_envs, **_: 0, "always the first")
    assert reg.build("zero")(4, 3) == 0


def test_every_family_builds_the_same_way():
    from coevo.constraints import CONSTRAINTS, RepairHandler
    from coevo.encoders import ENCODERS, DirectEncoder
    from coevo.run.schedules import SCHEDULES, incremental
    from coevo.strategies import OPTIMIZERS, SNES
    from coevo.terrains import TERRAINS, TerrainData

    assert isinstance(TERRAINS.build({"kind": "hills", "scale": 20}), TerrainData)
    assert isinstance(ENCODERS.build("direct", None, None), DirectEncoder)
    assert isinstance(CONSTRAINTS.build({"kind": "repair", "method": "reflect"}), RepairHandler)
    assert isinstance(OPTIMIZERS.build({"kind": "snes"}, np.zeros(3), seed=0), SNES)
    assert SCHEDULES.build("incremental") is incremental
