"""Export the deterministic actor of a Stable-Baselines3 model to a :class:`LearnedPolicy`.

Supported: SAC and TD3 (an MLP squashed by tanh) and PPO (an MLP whose Gaussian mean is clipped to
the action box), each with a plain ``MlpPolicy`` on the features of :mod:`agents.features`. The
tests compare the exported policy with the model's own ``predict(deterministic=True)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .policy import LearnedPolicy

__all__ = ["export_sb3"]


def _layers(modules: list[Any]) -> tuple[list[tuple[np.ndarray, np.ndarray]], set[str]]:
    from torch import nn

    weights, activations = [], set()
    for module in modules:
        for layer in module.modules() if isinstance(module, nn.Sequential) else [module]:
            if isinstance(layer, nn.Sequential):
                continue
            if isinstance(layer, nn.Linear):
                weights.append(
                    (layer.weight.detach().cpu().numpy(), layer.bias.detach().cpu().numpy())
                )
            elif isinstance(layer, nn.ReLU):
                activations.add("relu")
            elif isinstance(layer, nn.Tanh):
                activations.add("tanh")
            elif not isinstance(layer, (nn.Flatten, nn.Identity)):
                raise ValueError(f"cannot export layer {layer!r}")
    return weights, activations


def export_sb3(
    model: Any, agent_dt: float, u_max: float, metadata: dict[str, Any] | None = None
) -> LearnedPolicy:
    """The deterministic actor of ``model`` as a NumPy policy.

    Args:
        model: a trained SB3 ``SAC``, ``TD3`` or ``PPO`` with an ``MlpPolicy`` and a [-1, 1]
            action box.
        agent_dt: the control period it was trained at (s).
        u_max: the supply it was trained with (V).
        metadata: provenance to store with it.

    Returns:
        The policy.

    Raises:
        ValueError: for another algorithm or network.
    """
    name = type(model).__name__
    policy = model.policy
    if name == "SAC":
        weights, acts = _layers([policy.actor.latent_pi, policy.actor.mu])
        output = "tanh"
    elif name == "TD3":
        from torch import nn

        modules = list(policy.actor.mu)
        if not isinstance(modules[-1], nn.Tanh):
            raise ValueError("expected TD3's actor to end in a tanh squashing layer")
        weights, acts = _layers(modules[:-1])
        output = "tanh"
    elif name == "PPO":
        weights, acts = _layers([policy.mlp_extractor.policy_net, policy.action_net])
        output = "clip"
    else:
        raise ValueError(f"cannot export {name}; supported algorithms are SAC, TD3 and PPO")
    if len(acts) > 1:
        raise ValueError(f"mixed hidden activations {sorted(acts)} are not supported")
    activation = acts.pop() if acts else "identity"
    meta = {"algo": name.lower(), **(metadata or {})}
    return LearnedPolicy(weights, activation, output, agent_dt=agent_dt, u_max=u_max, metadata=meta)
