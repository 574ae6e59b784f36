"""Saved policies: the networks every learner exports, and loading a run as a batched policy.

A checkpoint (``train.checkpoint``: plain data and tensors only, loaded with ``weights_only=True`` and checked
against the digest written with it) holds a ``"policy"`` section that needs no training code to run:

    kind        "gaussian" (PPO / MAPPO: the net outputs the mean), "tanh_gaussian" (SAC: action = tanh(mean),
                the net outputs means and log-stds) or "branching" (DQN: greedy bin of each branch, decoded)
    squash      "gaussian" only: "tanh" (action = tanh(mean), a tanh-squashed Gaussian, ``wildsim.train.squashed``) or
                "clip" (action = clip(mean, -1, 1)); absent in runs saved before the option existed: "clip"
    obs_dim     size of one drone's observation (``wildsim.sim.simulator.ObsLayout``)
    n_drones    drones the policy was trained with (1, or the fleet size for MAPPO)
    hidden      hidden layer sizes; activation is LeakyReLU (the paper's)
    obs_norm    None, or (shift, scale): the actor sees (obs - shift) / scale
    state_dict  the actor's weights

``load(path, cfg)`` turns a run folder (its ``best.pt``) or a checkpoint file into
``policy(obs (E, D, obs)) -> action (E, D, 5)`` for ``wildsim.sim.evaluation.run_episodes``, after
checking that the section is well formed (kinds, sizes, finite weights of the expected shapes) and that it fits
the config (observation size, drone count).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import torch
from torch import nn

from wildsim.config import EnvConfig
from wildsim.interfaces.contract import ACTION_SIZE
from wildsim.sim.simulator import ObsLayout
from wildsim.train.checkpoint import CheckpointError, load_checkpoint

KINDS = ("gaussian", "tanh_gaussian", "branching")
SQUASHES = ("clip", "tanh")  # how a "gaussian" section turns its mean into an action

# DQN's discretisation (the paper's appendix): 26 camera-frame directions ({-1, 0, 1}^3 without 0,
# normalised), 13 speed bins, 7 camera-yaw bins.
DIRECTIONS = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
DIRECTIONS = DIRECTIONS / np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)
SPEED_BINS = np.array([-1.0, -0.98, -0.96, -0.92, -0.88, -0.84, -0.76, -0.68, -0.56, -0.30, 0.10, 0.50, 1.00])
YAW_BINS = np.array([-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0])
BRANCHES = (len(DIRECTIONS), len(SPEED_BINS), len(YAW_BINS))


def mlp(in_dim: int, out_dim: int, hidden: tuple[int, ...] = (256, 256)) -> nn.Sequential:
    """Linear layers with LeakyReLU between them (the paper's 2 x 256 backbone)."""
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(in_dim, h), nn.LeakyReLU()]
        in_dim = h
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class BranchingQNet(nn.Module):
    """Branching dueling Q-network: shared trunk, scalar value V, one advantage head per branch;
    Q_b = V + A_b - mean(A_b)."""

    def __init__(self, obs_dim: int, hidden: tuple[int, ...] = (256, 256), branches: tuple[int, ...] = BRANCHES):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[-1], hidden[:-1])
        self.act = nn.LeakyReLU()
        self.value = nn.Linear(hidden[-1], 1)
        self.advantages = nn.ModuleList(nn.Linear(hidden[-1], n) for n in branches)

    def forward(self, obs: torch.Tensor) -> list[torch.Tensor]:
        z = self.act(self.trunk(obs))
        v = self.value(z)
        return [v + a - a.mean(-1, keepdim=True) for a in (head(z) for head in self.advantages)]


def decode_bins(idx: np.ndarray) -> np.ndarray:
    """(N, 3) branch indices (direction, speed, yaw) -> (N, 5) continuous actions."""
    return np.concatenate([DIRECTIONS[idx[:, 0]], SPEED_BINS[idx[:, 1], None], YAW_BINS[idx[:, 2], None]], axis=1)


def policy_section(kind: str, net: nn.Module, obs_dim: int, n_drones: int, hidden: tuple[int, ...],
                   obs_norm: tuple[np.ndarray, np.ndarray] | None = None, squash: str | None = None) -> dict:
    """The self-contained ``"policy"`` section of a checkpoint (``squash``: "gaussian" sections only)."""
    section = {"kind": kind, "obs_dim": int(obs_dim), "n_drones": int(n_drones), "hidden": list(hidden),
               "obs_norm": None if obs_norm is None else (np.asarray(obs_norm[0]), np.asarray(obs_norm[1])),
               "state_dict": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}}
    if squash is not None:
        section["squash"] = squash
    return section


def read_checkpoint(path: str | Path) -> dict:
    """A checkpoint file (or a run folder's ``best.pt``), with a clear error naming the file when it is missing,
    unsafe, corrupt or foreign, or when its policy section is malformed."""
    path = Path(path)
    if path.is_dir():
        path = path / "best.pt"
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint (a run folder holds best.pt and last.pt)")
    ckpt = load_checkpoint(path)
    if "policy" not in ckpt or not isinstance(ckpt["policy"], dict) or ckpt["policy"].get("kind") not in KINDS:
        raise CheckpointError(f"{path}: not a wildsim checkpoint (no 'policy' section of kind {KINDS})")
    check_section(ckpt["policy"], path)
    ckpt["path"] = str(path)
    return ckpt


def _positive_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x > 0


def check_section(section: dict, path: str | Path = "policy") -> None:
    """``CheckpointError`` naming ``path`` unless ``section`` is a well-formed policy section: sizes are positive
    integers, ``obs_norm`` is two finite arrays of ``obs_dim`` (scale > 0), and ``state_dict`` holds finite tensors
    with exactly the names and shapes of the network its kind and sizes describe."""
    for key in ("obs_dim", "n_drones"):
        if not _positive_int(section.get(key)):
            raise CheckpointError(f"{path}: policy {key} must be a positive integer, got {section.get(key)!r}")
    if "squash" in section and (section["kind"] != "gaussian" or section["squash"] not in SQUASHES):
        raise CheckpointError(f"{path}: policy squash must be one of {SQUASHES} for a gaussian policy, got "
                              f"{section['squash']!r} for a {section['kind']} one")
    hidden = section.get("hidden")
    if not isinstance(hidden, list | tuple) or not hidden or not all(_positive_int(h) for h in hidden):
        raise CheckpointError(f"{path}: policy hidden must be a non-empty list of positive integers, got {hidden!r}")
    norm = section.get("obs_norm")
    if norm is not None:
        ok = isinstance(norm, list | tuple) and len(norm) == 2 and all(
            isinstance(a, np.ndarray) and a.shape == (section["obs_dim"],) and np.isfinite(a).all() for a in norm)
        if not ok or not (norm[1] > 0).all():
            raise CheckpointError(f"{path}: policy obs_norm must be (shift, scale), finite arrays of size "
                                  f"{section['obs_dim']} with scale > 0")
    weights = section.get("state_dict")
    if not isinstance(weights, dict) or not all(isinstance(v, torch.Tensor) for v in weights.values()):
        raise CheckpointError(f"{path}: policy state_dict must map parameter names to tensors")
    with torch.device("meta"):  # shapes only: a forged size allocates nothing before it is compared
        want = {k: tuple(v.shape) for k, v in _network(section).state_dict().items()}
    got = {k: tuple(v.shape) for k, v in weights.items()}
    if got != want:
        diff = sorted(set(want.items()) ^ set(got.items()))[:3]
        raise CheckpointError(f"{path}: policy weights do not fit a {section['kind']} network of obs_dim "
                              f"{section['obs_dim']} and hidden {list(hidden)} (first differences: {diff})")
    bad = [k for k, v in weights.items() if not torch.isfinite(v).all()]
    if bad:
        raise CheckpointError(f"{path}: policy weight {bad[0]} holds NaN or infinite values")


def _network(section: dict) -> nn.Module:
    """The network a policy section describes, with throw-away initial weights drawn from a forked generator, so
    that building a policy (periodic evaluation during training) leaves torch's global generator, and so the
    training run, untouched."""
    kind, obs_dim, hidden = section["kind"], section["obs_dim"], tuple(section["hidden"])
    with torch.random.fork_rng(devices=[]):
        return BranchingQNet(obs_dim, hidden) if kind == "branching" else mlp(
            obs_dim, 2 * ACTION_SIZE if kind == "tanh_gaussian" else ACTION_SIZE, hidden)


def build(section: dict) -> tuple[nn.Module, callable]:
    """Network and its deterministic action function ``(N, obs) float32 tensor -> (N, 5) numpy``."""
    kind, squash = section["kind"], section.get("squash", "clip")
    net = _network(section)
    net.load_state_dict(section["state_dict"])
    net.eval()
    norm = section.get("obs_norm")
    shift, scale = (None, None) if norm is None else (torch.as_tensor(np.asarray(norm[0]), dtype=torch.float32),
                                                      torch.as_tensor(np.asarray(norm[1]), dtype=torch.float32))

    @torch.no_grad()
    def act(x: torch.Tensor) -> np.ndarray:
        if shift is not None:
            x = (x - shift) / scale
        if kind == "branching":
            return decode_bins(np.stack([q.argmax(-1).numpy() for q in net(x)], axis=1))
        out = net(x)
        if kind == "tanh_gaussian":
            return torch.tanh(out[:, :ACTION_SIZE]).numpy()  # the means (SAC's net outputs means, log-stds)
        if squash == "tanh":
            return torch.tanh(out).numpy()
        return out.clamp(-1.0, 1.0).numpy()

    return net, act


def load(path: str | Path, cfg: EnvConfig):
    """A run folder or checkpoint as ``policy(obs (E, D, obs)) -> action (E, D, 5)`` for config ``cfg``.

    Every drone runs the same (shared) actor on its own observation. Raises ``CheckpointError`` naming the
    file when the checkpoint's observation size or drone count does not match ``cfg``.
    """
    ckpt = read_checkpoint(path)
    sec = ckpt["policy"]
    want = ObsLayout(cfg.n_drones, cfg.n_animals).size
    if sec["obs_dim"] != want:
        raise CheckpointError(
            f"{ckpt['path']}: trained on observations of size {sec['obs_dim']} ({sec['n_drones']} drone(s), preset "
            f"{ckpt.get('run', {}).get('preset', '?')!r}); this config has {cfg.n_drones} drone(s) and "
            f"{cfg.n_animals} animal(s), observation size {want}")
    if sec["n_drones"] != cfg.n_drones and sec["kind"] != "gaussian":
        raise CheckpointError(f"{ckpt['path']}: trained for {sec['n_drones']} drone(s), config has {cfg.n_drones}")
    policy = batched(sec)
    policy.checkpoint = ckpt  # type: ignore[attr-defined]
    return policy


def batched(section: dict):
    """A ``"policy"`` section as ``policy(obs (E, D, obs)) -> action (E, D, 5)``: every drone runs the
    shared actor on its own observation (used for periodic evaluation in training and by ``load``)."""
    _, act = build(section)

    def policy(obs: np.ndarray) -> np.ndarray:
        e, d, n = obs.shape
        return act(torch.as_tensor(obs.reshape(e * d, n), dtype=torch.float32)).reshape(e, d, ACTION_SIZE)

    return policy
