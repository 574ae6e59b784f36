"""Every preset as a Gymnasium env id, registered when ``wildsim`` is imported.

    import gymnasium as gym
    import wildsim  # noqa: F401  (registers the ids; or name the module in the id: "wildsim:wildsim/PaperSingle-v0")

    env = gym.make("wildsim/PaperSingle-v0", behaviour="ee", **{"world.max_steps": 512})
    vec = gym.make_vec("wildsim/PaperSingle-v0", num_envs=8)   # the batched core (vector_entry_point)
    fleet = gym.make("wildsim/PaperMulti-v0")                  # one controller: observation (D, O), action (D, 5)

| preset | id | observation, action |
|---|---|---|
| ``paper-single`` | ``wildsim/PaperSingle-v0`` | ``(O,)``, ``(5,)`` |
| ``paper-multi`` | ``wildsim/PaperMulti-v0`` | ``(D, O)``, ``(D, 5)``: the fleet's drones stacked, the team reward |

Keyword arguments are config overrides, as for ``wildsim.resolve`` (``drones="D1,D2"``, ``species=...``,
``**{"reward.alpha": 0.5}``), besides ``render_mode`` (``"rgb_array"``), ``width``, ``height`` and ``camera_name``
(the rendered image, as Gymnasium's MuJoCo envs take them) and ``obs_type`` (``"state"``, ``"pixels"``,
``"pixels_state"``: ``wildsim.interfaces.pixels``). ``gymnasium.make_vec`` builds
``wildsim.interfaces.envs.MonitoringVectorEnv`` (one batched simulator; ``autoreset_mode=`` NEXT_STEP, the default,
or SAME_STEP, as ``SyncVectorEnv`` gives them) unless another ``vectorization_mode`` is asked for
(``"sync"``/``"async"``: copies of the single env). ``wildsim.make`` and the other factories take these ids too.

The specs set no ``max_episode_steps``: the env truncates its episodes itself at ``world.max_steps`` (an
override like any other), so ``gymnasium.make`` adds no ``TimeLimit``. Gymnasium 1.x has no plugin entry points
(they were removed in 1.0): without ``import wildsim``, the ``"wildsim:<id>"`` form imports it. For several
agents with their own observations use PettingZoo (``wildsim.make_parallel``).
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec
from gymnasium.vector import AutoresetMode

from wildsim.config import PRESETS, ConfigError, resolve
from wildsim.interfaces.envs import MonitoringEnv, MonitoringVectorEnv

NAMESPACE = "wildsim"
VERSION = 0
ENTRY_POINT = f"{__name__}:make_env"
VECTOR_ENTRY_POINT = f"{__name__}:make_vector_env"


def env_id(preset: str) -> str:
    """The Gymnasium id of a preset: ``paper-single`` -> ``wildsim/PaperSingle-v0``."""
    return f"{NAMESPACE}/{''.join(w.capitalize() for w in preset.split('-'))}-v{VERSION}"


def preset_of(name):
    """The preset of a preset name or of its Gymnasium id (``"wildsim/PaperMulti-v0"``, or with the module prefix
    ``"wildsim:wildsim/PaperMulti-v0"``) -> ``"paper-multi"``; anything else (a config, a JSON file) unchanged."""
    if isinstance(name, str):
        bare = name.split(":", 1)[1] if name.startswith(f"{NAMESPACE}:") else name
        ids = {env_id(p): p for p in PRESETS}
        if bare in ids:
            return ids[bare]
        if bare.startswith(f"{NAMESPACE}/"):
            raise ConfigError(f"preset: no wildsim Gymnasium id {bare!r}; the ids are {sorted(ids)}")
    return name


def make_env(preset: str = "paper-single", render_mode: str | None = None, *, obs_type: str = "state",
             width: int | None = None, height: int | None = None, camera_name: str | None = None,
             **overrides) -> MonitoringEnv:
    """``gymnasium.make``'s entry point: one env of a preset, any number of drones (``wildsim.interfaces.envs``);
    ``obs_type``, ``width``, ``height``, ``camera_name``: pixel observations and rendering
    (``wildsim.interfaces.pixels``)."""
    return MonitoringEnv(resolve(preset, **overrides), render_mode=render_mode, obs_type=obs_type, width=width,
                         height=height, camera_name=camera_name)


make_env.metadata = MonitoringEnv.metadata  # gymnasium.make reads the creator's render modes


def make_vector_env(num_envs: int = 1, preset: str = "paper-single", render_mode: str | None = None,
                    autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, vector_kwargs: dict | None = None,
                    *, obs_type: str = "state", width: int | None = None, height: int | None = None,
                    camera_name: str | None = None, **overrides) -> MonitoringVectorEnv:
    """``gymnasium.make_vec``'s vector entry point: ``num_envs`` envs of one batched simulator, ``autoreset_mode``
    NEXT_STEP (Gymnasium's default) or SAME_STEP, given directly or in ``vector_kwargs`` (as for ``SyncVectorEnv``;
    ``gymnasium.make_vec`` itself passes a vector entry point only keyword arguments, so there give
    ``autoreset_mode=``); pixel observations as ``make_env``."""
    if render_mode is not None:
        raise ValueError(f"render_mode: the batched vector env does not render, got {render_mode!r}")
    vk = dict(vector_kwargs or {})
    if "autoreset_mode" in vk:
        autoreset_mode = vk.pop("autoreset_mode")
    if vk:
        raise ValueError(f"vector_kwargs: the batched vector env takes only 'autoreset_mode', got {sorted(vk)}")
    return MonitoringVectorEnv(resolve(preset, **overrides), num_envs, autoreset_mode=autoreset_mode,
                               obs_type=obs_type, width=width, height=height, camera_name=camera_name)


def spec(preset: str, **kwargs) -> EnvSpec:
    """The spec that ``gymnasium.make(env_id(preset), **kwargs)`` would give its env (``wildsim.make`` sets it, so
    ``env.spec.make()`` builds the same env again)."""
    base = gym.spec(env_id(preset))
    return EnvSpec(id=base.id, entry_point=base.entry_point, vector_entry_point=base.vector_entry_point,
                   kwargs={**base.kwargs, **kwargs}, disable_env_checker=True, order_enforce=False)


def register_presets() -> tuple[str, ...]:
    """Register every preset of ``wildsim.config.PRESETS`` not registered yet; returns all their ids."""
    ids = []
    for preset in PRESETS:
        name = env_id(preset)
        if name not in gym.registry:
            gym.register(id=name, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                         kwargs={"preset": preset}, nondeterministic=False)
        ids.append(name)
    return tuple(ids)


IDS = register_presets()
"""The registered ids, in ``PRESETS`` order."""
