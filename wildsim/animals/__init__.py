"""Animal movement models: one module per model behind one protocol (``base.AnimalModel``), chosen by name.

``cfg.movement.behaviour`` names a registered model; the simulator and the fit (``wildsim.data.fit``) look it up
once and call its ``step``. Built in:

  crw     correlated random walk (``crw.py``)
  ee      explore-exploit on the resource map (``ee.py``)
  poi     travel between points of interest (``poi.py``)
  lpoi    POI with learned preferences (``lpoi.py``)
  replay  recorded GPS tracks (``wildsim/data/replay.py``, registered by entry point: it reads processed track
          folders, so it lives with the data code, and the simulator imports nothing from ``wildsim.data``)

Adding a model: one module with a class that has the ``AnimalModel`` attributes and methods (the kernel models
subclass ``common.KernelModel``), and one ``register`` line below (or at runtime, e.g. in a test). A model may be
registered as an entry point ``"module:ATTRIBUTE"``, imported on first ``get``. Nothing else knows a model's name:
config validation, the training and evaluation CLIs and the fit ask the registry.
"""

from __future__ import annotations

import importlib

from wildsim.animals import crw, ee, lpoi, poi
from wildsim.animals.base import AnimalModel, Start, Surroundings

_MODELS: dict[str, AnimalModel | str] = {}  # a model, or its entry point "module:ATTRIBUTE" until first used
_SYNTHETIC: dict[str, bool] = {}


def register(name: str, model: AnimalModel | str, replace: bool = False, synthetic: bool | None = None) -> None:
    """Make ``model`` available as ``movement.behaviour = name``. An entry point ``"module:ATTRIBUTE"`` is imported
    when the model is first used; give its ``synthetic`` flag then, so that listing models imports nothing."""
    if isinstance(model, str):
        if ":" not in model or synthetic is None:
            raise ValueError(f"animal model {name!r}: an entry point is 'module:ATTRIBUTE' and needs synthetic=")
    elif not isinstance(model, AnimalModel):
        raise TypeError(f"animal model {name!r}: {type(model).__name__} lacks the AnimalModel attributes or methods")
    if name in _MODELS and not replace:
        raise ValueError(f"animal model {name!r} is already registered (replace=True to override)")
    _MODELS[name] = model
    _SYNTHETIC[name] = bool(model.synthetic if synthetic is None else synthetic)


def unregister(name: str) -> None:
    _MODELS.pop(name, None)
    _SYNTHETIC.pop(name, None)


def names() -> tuple[str, ...]:
    """Every registered model, in registration order."""
    return tuple(_MODELS)


def synthetic() -> tuple[str, ...]:
    """The registered models that move by fitted parameters (the paper's behaviours; what the fit scores)."""
    return tuple(k for k in _MODELS if _SYNTHETIC[k])


def get(name: str) -> AnimalModel:
    if name not in _MODELS:
        raise KeyError(f"unknown animal model {name!r}; registered: {names()}")
    model = _MODELS[name]
    if isinstance(model, str):
        module, attribute = model.split(":", 1)
        model = getattr(importlib.import_module(module), attribute)
        if not isinstance(model, AnimalModel):
            raise TypeError(f"animal model {name!r}: {_MODELS[name]} is not an AnimalModel")
        _MODELS[name] = model
    return model


register("crw", crw.MODEL)
register("ee", ee.MODEL)
register("poi", poi.MODEL)
register("lpoi", lpoi.MODEL)
register("replay", "wildsim.data.replay:MODEL", synthetic=False)

__all__ = ["AnimalModel", "Start", "Surroundings", "get", "names", "register", "synthetic", "unregister"]
