"""Export the deterministic actor of a Stable-Baselines3 model to a NumPy :class:`AgentPolicy`.

Supported: SAC and TQC (an MLP squashed by tanh, with gSDE's clip of the mean before it), TD3 (an
MLP ending in tanh) and PPO (an MLP whose Gaussian mean is clipped to the action box), each with a
plain ``MlpPolicy``. The tests compare the exported policy with the model's own
``predict(deterministic=True)`` through the training env.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .policy import AgentPolicy, AgentSpec

__all__ = ["actor_layers", "export"]


def actor_layers(
    modules: list[Any],
) -> tuple[list[tuple[np.ndarray, np.ndarray]], set[str], float | None]:
    """The linear layers of an SB3 actor's modules, their hidden activations and an output clip.

    Args:
        modules: ``nn.Sequential`` or single layers, in order.

    Returns:
        ``[(W, b), ...]`` (NumPy), the names of the activations met (``"relu"``, ``"tanh"``) and
        the bound of a symmetric ``nn.Hardtanh`` ending the last module (SAC with gSDE clips its
        mean so before the tanh), or ``None``.

    Raises:
        ValueError: for any other layer, or an asymmetric clip.
    """
    from torch import nn

    weights, activations, clip = [], set(), None
    for module in modules:
        layers = list(module.modules()) if isinstance(module, nn.Sequential) else [module]
        for layer in layers:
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
            elif isinstance(layer, nn.Hardtanh) and module is modules[-1] and layer is layers[-1]:
                if layer.min_val != -layer.max_val:
                    raise ValueError(f"cannot export an asymmetric {layer!r}")
                clip = float(layer.max_val)
            elif not isinstance(layer, (nn.Flatten, nn.Identity)):
                raise ValueError(f"cannot export layer {layer!r}")
    return weights, activations, clip


def export(model: Any, spec: AgentSpec, metadata: dict[str, Any] | None = None) -> AgentPolicy:
    """The deterministic actor of a SAC, TQC, TD3 or PPO model as a NumPy :class:`AgentPolicy`.

    Args:
        model: the trained model (actions in [-1, 1], inputs the spec's).
        spec: what the agent sees and how its action becomes volts (the training env's).
        metadata: provenance to store with it.

    Raises:
        ValueError: for another algorithm or network.
    """
    from torch import nn

    name = type(model).__name__
    policy = model.policy
    squash = "tanh"
    if name in ("SAC", "TQC"):
        weights, acts, clip = actor_layers([policy.actor.latent_pi, policy.actor.mu])
    elif name == "TD3":
        modules = list(policy.actor.mu)
        if not isinstance(modules[-1], nn.Tanh):
            raise ValueError("expected TD3's actor to end in a tanh squashing layer")
        weights, acts, clip = actor_layers(modules[:-1])
    elif name == "PPO":
        weights, acts, clip = actor_layers([policy.mlp_extractor.policy_net, policy.action_net])
        squash = "clip"
    else:
        raise ValueError(f"cannot export {name}; supported algorithms are SAC, TQC, TD3 and PPO")
    if len(acts) > 1:
        raise ValueError(f"mixed hidden activations {sorted(acts)} are not supported")
    meta = {"algo": name.lower(), **(metadata or {})}
    return AgentPolicy(
        weights, acts.pop() if acts else "identity", spec, pre_squash_clip=clip, metadata=meta,
        squash=squash,
    )  # fmt: skip
