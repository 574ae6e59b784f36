"""Animal movement models: one module per model behind one protocol (``base.AnimalModel``), chosen by name.

``cfg.movement.behaviour`` names a registered model; the simulator and the fit (``wildsim.data.fit``) look it up
once and call its ``step``. Built in:

  crw     correlated random walk (``crw.py``)
  ee      explore-exploit on the resource map (``ee.py``)
  poi     travel between points of interest (``poi.py``)
  lpoi    POI with learned preferences (``lpoi.py``)
  replay  recorded GPS tracks (``wildsim/data/replay.py``: it reads processed track folders, so it lives with the
          data code and is registered from above, by ``import wildsim``; the simulator imports nothing of
          ``wildsim.data``)

Adding a model: one module with a class that has the ``AnimalModel`` attributes and methods (the kernel models
subclass ``common.KernelModel``), and one ``register`` call (a line below, at runtime, e.g. in a test, or from
another package through the entry-point group ``wildsim.animal_models``: docs/extending.md). A model may be
registered as an entry point ``"module:ATTRIBUTE"``, imported on first ``get``. The registry itself lives on the
ground floor (``wildsim.core.registry.ANIMAL_MODELS``), so that config validation asks it without importing the
models; nothing else knows a model's name: the training and evaluation CLIs and the fit ask it too.
"""

from __future__ import annotations

from wildsim.core.registry import ANIMAL_MODELS
from wildsim.task.animals import crw, ee, lpoi, poi
from wildsim.task.animals.base import AnimalModel, Start, Surroundings


def register(name: str, model: AnimalModel | str, replace: bool = False, synthetic: bool | None = None) -> None:
    """Make ``model`` available as ``movement.behaviour = name``. An entry point ``"module:ATTRIBUTE"`` is imported
    when the model is first used; give its ``synthetic`` flag then, so that listing models imports nothing."""
    if not isinstance(model, str) and not isinstance(model, AnimalModel):
        raise TypeError(f"animal model {name!r}: {type(model).__name__} lacks the AnimalModel attributes or methods")
    flags = {} if synthetic is None else {"synthetic": bool(synthetic)}
    ANIMAL_MODELS.register(name, model, replace=replace, **flags)


def unregister(name: str) -> None:
    ANIMAL_MODELS.unregister(name)


def names() -> tuple[str, ...]:
    """Every registered model, in registration order."""
    return ANIMAL_MODELS.names()


def synthetic() -> tuple[str, ...]:
    """The registered models that move by fitted parameters (the paper's behaviours; what the fit scores)."""
    return ANIMAL_MODELS.names(synthetic=True)


def get(name: str) -> AnimalModel:
    model = ANIMAL_MODELS.get(name)
    if not isinstance(model, AnimalModel):
        raise TypeError(f"animal model {name!r}: {type(model).__name__} is not an AnimalModel")
    return model


register("crw", crw.MODEL)
register("ee", ee.MODEL)
register("poi", poi.MODEL)
register("lpoi", lpoi.MODEL)

__all__ = ["AnimalModel", "Start", "Surroundings", "get", "names", "register", "synthetic", "unregister"]
