"""What a tree stage is: a name a mission file can use, its parameter model, and a behaviour factory."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import py_trees
from pydantic import BaseModel, ConfigDict


class StageParams(BaseModel):
    """Base of every stage's parameter model: unknown parameters are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class StageSpec:
    """A stage: ``build(ctx, params)`` returns the behaviour (or subtree) the compiler places in the tree, given the
    flight's ``FlightContext`` (``mission.api.FlightContext``) and the stage's validated parameters.

    ``airborne`` stages fly (take-off to landing) and run under the failsafes; the others run after
    landing (post-flight inspection). ``plugin`` is set by the host to the plugin that offered the stage (a
    plugin leaves it out): the flight's events name it when the stage fails.
    """

    name: str
    params_model: type[StageParams]
    build: Callable[..., py_trees.behaviour.Behaviour]
    description: str
    airborne: bool = True
    plugin: str = ""
