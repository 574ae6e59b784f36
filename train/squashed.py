"""A tanh-squashed Gaussian: the paper's bounded actions for PPO (an rsl-rl distribution) and MAPPO.

An action is ``a = tanh(u)`` with ``u ~ N(mean, std)`` per dimension, so it lies in (-1, 1) without clipping.
Its log-density is the Gaussian's with the change-of-variables correction, summed over action dimensions:

    log pi(a) = sum_i [ log N(u_i; mean_i, std_i) - log(1 - tanh(u_i)^2) ],   u = atanh(a)
    log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u))                        (stable for any u)

The deterministic action is ``tanh(mean)``. The entropy reported (and used for the entropy bonus) is the base
Gaussian's, ``sum_i log(std_i sqrt(2 pi e))``: the squashed one has no closed form. The KL divergence between two
squashed Gaussians equals the base Gaussians' (KL does not change under the bijection tanh), so that is exact.

What is stored: rsl-rl's ``PPO.act`` keeps the sampled action ``a`` itself (the tensor it sends to the env) and
computes the old log-probability from that stored tensor with ``log_prob``; its update recomputes the new one from
the same stored tensor. Both go through ``u = atanh(a)``, so old and new log-probabilities are the same function of
the same float32 number and the ratio is exactly 1 before any update (tested). ``atanh(tanh(u))`` gives ``u``
back closely while ``|u|`` is moderate (to 3e-6 at ``|u| = 3``, 1e-4 at 5, 2e-3 at 7); a sample that rounds to
exactly +-1 (``|u| > 9`` in float32) is read as ``|u| = atanh(1 - 2^-24) = 8.66``. Either way the log-probability
is the density of the action actually stored and sent to the env.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from rsl_rl.modules.distribution import GaussianDistribution
from torch import nn

LOG2 = math.log(2.0)
A_MAX = 1.0 - 2.0**-24  # the largest float32 below 1: atanh stays finite


def tanh_log_det(u: torch.Tensor) -> torch.Tensor:
    """``log(1 - tanh(u)^2)`` elementwise, in the form that neither overflows nor loses precision for large |u|."""
    return 2.0 * (LOG2 - u - F.softplus(-2.0 * u))


def unsquash(a: torch.Tensor) -> torch.Tensor:
    """``atanh(a)``, with ``a`` clamped inside (-1, 1) so that a saturated action gives a finite ``u``."""
    return torch.atanh(a.clamp(-A_MAX, A_MAX))


def log_prob(base: torch.distributions.Normal, a: torch.Tensor) -> torch.Tensor:
    """Log-density (..., ) of squashed actions ``a`` (..., A) under ``tanh`` of the Gaussian ``base``, summed over A."""
    u = unsquash(a)
    return (base.log_prob(u) - tanh_log_det(u)).sum(-1)


class TanhGaussianDistribution(GaussianDistribution):
    """rsl-rl's state-independent Gaussian (same parameters and options), squashed by tanh.

    Name it in a model's ``distribution_cfg`` as
    ``{"class_name": "wildsim.train.squashed:TanhGaussianDistribution", ...}`` (rsl-rl resolves ``module:Class``
    strings with ``rsl_rl.utils.resolve_callable``). ``mean``, ``std`` and ``params`` are the base Gaussian's;
    ``entropy`` is the base Gaussian's (see the module docstring).
    """

    def sample(self) -> torch.Tensor:
        """``tanh(u)``, ``u`` drawn from the base Gaussian: (N, A) in [-1, 1]."""
        return torch.tanh(self._distribution.sample())  # type: ignore[union-attr]

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        """``tanh(mean)``."""
        return torch.tanh(mlp_output)

    def as_deterministic_output_module(self) -> nn.Module:
        return nn.Tanh()

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """Log-density of squashed actions (N, A), with the tanh correction, summed over A: (N,)."""
        return log_prob(self._distribution, outputs)  # type: ignore[arg-type]
