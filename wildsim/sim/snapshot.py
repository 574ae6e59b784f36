"""Simulator snapshots: plain data and numpy arrays that a simulator of the same config and size continues from
exactly (``wildsim.sim.simulator.Simulator.get_state`` / ``set_state``; resumable training stores them in checkpoints).

A snapshot holds the per-env arrays by key (``Simulator``'s buffers), ``gens`` (each env's generator state),
``drones`` and ``animals`` (their state dataclasses' fields), ``flight`` (the flight's own state) and
``animal_model`` (the animal model's per-env arrays).
"""

from __future__ import annotations

import numpy as np


def capture(arrays: dict[str, np.ndarray], gens: list[np.random.Generator], drones, animals, flight_state: dict,
            model_arrays: dict[str, np.ndarray]) -> dict:
    """A snapshot: copies of every array and generator state."""
    state = {k: v.copy() for k, v in arrays.items()}
    state["gens"] = [g.bit_generator.state for g in gens]
    state["drones"] = {f: v.copy() for f, v in vars(drones).items()}
    state["animals"] = {f: v.copy() for f, v in vars(animals).items()}
    state["flight"] = flight_state
    state["animal_model"] = {k: v.copy() for k, v in model_arrays.items()}
    return state


def check(state: dict, n_envs: int, arrays: dict[str, np.ndarray], model_arrays: dict[str, np.ndarray]) -> dict:
    """``state`` if it fits a simulator of ``n_envs`` envs with these arrays (snapshots from before the dynamic
    fidelity gain their ``_cmd_axes``, from before random teams their ``team``, from before the fleet metrics zero
    sums of them, from before drawn alphas the simulator's fixed alpha); a clear ValueError naming the first mismatch
    otherwise."""
    if len(state.get("gens", ())) != n_envs:
        raise ValueError(f"state: snapshot of {len(state.get('gens', ()))} envs, simulator has {n_envs}")
    if "_cmd_axes" not in state and "_axes" in state:  # snapshots from before the dynamic fidelity
        state = dict(state, _cmd_axes=state["_axes"])
    if "team" not in state and "team" in arrays:  # snapshots from before random teams: drone k is type k
        state = dict(state, team=np.broadcast_to(np.arange(arrays["team"].shape[1]), arrays["team"].shape))
    if "_fleet_stats" not in state and "_fleet_stats" in arrays:  # from before the fleet metrics: they restart at 0
        state = dict(state, _fleet_stats=np.zeros_like(arrays["_fleet_stats"]))
    if "_visible_stats" not in state and "_visible_stats" in arrays:  # from before partial visibility: restart at 0
        state = dict(state, _visible_stats=np.zeros_like(arrays["_visible_stats"]))
    if "_detection_stats" not in state and "_detection_stats" in arrays:  # from before the perception model: at 0
        state = dict(state, _detection_stats=np.zeros_like(arrays["_detection_stats"]))
    if "alpha" not in state and "alpha" in arrays:  # from before drawn alphas: the config's fixed one, as now
        state = dict(state, alpha=arrays["alpha"].copy(), s_r=arrays["s_r"].copy())
    for k, v in arrays.items():
        if k not in state:
            raise ValueError(f"state: the snapshot has no {k!r} (not a Simulator.get_state snapshot?)")
        if np.shape(state[k]) != v.shape:
            raise ValueError(f"state: {k} has shape {np.shape(state[k])}, expected {v.shape}")
    saved = state.get("animal_model", {})
    for k, v in model_arrays.items():
        if np.shape(saved.get(k)) != v.shape:
            raise ValueError(f"state: animal model array {k} has shape {np.shape(saved.get(k))}, expected {v.shape}")
    return state


def restore(state: dict, arrays: dict[str, np.ndarray], gens: list[np.random.Generator], drones, animals,
            model_arrays: dict[str, np.ndarray]) -> None:
    """Write a ``check``-ed snapshot into the live arrays (in place), generators and state dataclasses; the
    flight's part (``state["flight"]``) is the caller's."""
    for k, v in arrays.items():
        v[...] = state[k]
    saved = state.get("animal_model", {})
    for k, v in model_arrays.items():
        v[...] = saved[k]
    for g, s in zip(gens, state["gens"], strict=True):
        g.bit_generator.state = s
    for obj, part in ((drones, state["drones"]), (animals, state["animals"])):
        for f, v in part.items():
            setattr(obj, f, np.array(v, copy=True))
