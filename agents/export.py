"""Export the deterministic actor of a Stable-Baselines3 model to a :class:`LearnedPolicy`.

Supported: SAC and TD3 (an MLP squashed by tanh) and PPO (an MLP whose Gaussian mean is clipped to
the action box), each with a plain ``MlpPolicy`` on the features of :mod:`ballbeam_gym.features`. The
tests compare the exported policy with the model's own ``predict(deterministic=True)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .policy import LearnedPolicy

__all__ = ["actor_layers", "export_sb3"]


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
        weights, acts, clip = actor_layers([policy.actor.latent_pi, policy.actor.mu])
        if clip is not None:
            raise ValueError(
                "cannot export SAC with gSDE (its clip) to format 1; see ballbeam_gym.agents.rig_train"
            )
        output = "tanh"
    elif name == "TD3":
        from torch import nn

        modules = list(policy.actor.mu)
        if not isinstance(modules[-1], nn.Tanh):
            raise ValueError("expected TD3's actor to end in a tanh squashing layer")
        weights, acts, _ = actor_layers(modules[:-1])
        output = "tanh"
    elif name == "PPO":
        weights, acts, _ = actor_layers([policy.mlp_extractor.policy_net, policy.action_net])
        output = "clip"
    else:
        raise ValueError(f"cannot export {name}; supported algorithms are SAC, TD3 and PPO")
    if len(acts) > 1:
        raise ValueError(f"mixed hidden activations {sorted(acts)} are not supported")
    activation = acts.pop() if acts else "identity"
    meta = {"algo": name.lower(), **(metadata or {})}
    return LearnedPolicy(weights, activation, output, agent_dt=agent_dt, u_max=u_max, metadata=meta)
