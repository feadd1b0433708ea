"""Generalised advantage estimation (Schulman et al. 2016), as in CleanRL's PPO.

``dones[t]`` marks that the episode ended *after* step t (the next value is not
bootstrapped). Episodes cut by a time limit pass ``dones[t] = 1`` with their final value
folded into ``rewards[t]`` (``r + gamma * V(s_T)``), as Stable-Baselines3 does; the collector
(``memnav.lit.rollout.Collector``) does that fold, so a truncation is not a termination.
"""

from __future__ import annotations

import torch


def gae(rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor,
        last_value: torch.Tensor, gamma: float = 0.99, lam: float = 0.95
        ) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns for a rollout of ``T`` steps of ``N`` envs.

    Args:
        rewards, values, dones: ``(T, N)``; dones are 0/1 floats.
        last_value: ``(N,)`` value of the observation after the last step.
        gamma: discount. lam: GAE lambda.
    Returns: (advantages, returns), each ``(T, N)``; returns = advantages + values.
    """
    adv = torch.zeros_like(rewards)
    running = torch.zeros_like(last_value)
    next_value = last_value
    for t in reversed(range(rewards.shape[0])):
        alive = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_value * alive - values[t]
        running = delta + gamma * lam * alive * running
        adv[t] = running
        next_value = values[t]
    return adv, adv + values
