"""Animal movement models: one module per model behind one protocol (``base.AnimalModel``), chosen by name.

``cfg.movement.behaviour`` names a registered model; the simulator and the fit (``wildsim.data.fit``) look it up
once and call its ``step``. Built in:

  crw     correlated random walk (``crw.py``)
  ee      explore-exploit on the resource map (``ee.py``)
  poi     travel between points of interest (``poi.py``)
  lpoi    POI with learned preferences (``lpoi.py``)
  replay  recorded GPS tracks (``replay.py``)

Adding a model: one module with a class that has the ``AnimalModel`` attributes and methods (the kernel models
subclass ``common.KernelModel``), and one ``register`` line below (or at runtime, e.g. in a test). Nothing else
knows a model's name: config validation, the training and evaluation CLIs and the fit ask the registry.
"""

from __future__ import annotations

from wildsim.animals import crw, ee, lpoi, poi, replay
from wildsim.animals.base import AnimalModel, Start, Surroundings

_MODELS: dict[str, AnimalModel] = {}


def register(name: str, model: AnimalModel, replace: bool = False) -> None:
    """Make ``model`` available as ``movement.behaviour = name``."""
    if not isinstance(model, AnimalModel):
        raise TypeError(f"animal model {name!r}: {type(model).__name__} lacks the AnimalModel attributes or methods")
    if name in _MODELS and not replace:
        raise ValueError(f"animal model {name!r} is already registered (replace=True to override)")
    _MODELS[name] = model


def unregister(name: str) -> None:
    _MODELS.pop(name, None)


def names() -> tuple[str, ...]:
    """Every registered model, in registration order."""
    return tuple(_MODELS)


def synthetic() -> tuple[str, ...]:
    """The registered models that move by fitted parameters (the paper's behaviours; what the fit scores)."""
    return tuple(k for k, m in _MODELS.items() if m.synthetic)


def get(name: str) -> AnimalModel:
    if name not in _MODELS:
        raise KeyError(f"unknown animal model {name!r}; registered: {names()}")
    return _MODELS[name]


register("crw", crw.MODEL)
register("ee", ee.MODEL)
register("poi", poi.MODEL)
register("lpoi", lpoi.MODEL)
register("replay", replay.MODEL)

__all__ = ["AnimalModel", "Start", "Surroundings", "get", "names", "register", "synthetic", "unregister"]
