"""RL fine-tuning from an imitation's weights: PPO started from a shipped family's actor.

Issue 23's second step after the imitation (:mod:`ballbeam_gym.agents.dagger`): a config with an
``init`` block trains PPO whose actor starts as member ``seed`` of a shipped family (the
``dagger`` students), and whose critic learns first with that actor frozen::

    algo: ppo
    init:
      family: dagger            # seed s starts from agents/shipped/dagger/<s>
      critic_decisions: 96000   # decisions (20 ms) with the actor frozen: the critic alone

The design follows the usual recipe for RL fine-tuning of a behaviour-cloned or DAgger policy
(e.g. Rajeswaran et al., "Learning Complex Dexterous Manipulation with Deep Reinforcement
Learning and Demonstrations", 2018; Nair et al., "AWAC", 2020): an untrained critic's advantages
are noise and the first policy-gradient steps would unlearn what the imitation knows, so the
critic is fitted to the imitation's own returns first. The mapping is exact: SB3's PPO actor is
an MLP whose Gaussian mean, clipped to the action box, is the deterministic action — what the
student's :class:`~ballbeam_gym.agents.policy.AgentPolicy` with ``squash="clip"`` computes — so
the exported PPO actor at decision 0 *is* the student (tested). The actor's hidden widths and
activation come from the student; the config's ``policy_kwargs.net_arch`` gives the critic's.
Its ``agent`` block must describe the student's interface exactly (checked).

The training run scores the student at decision 0 on the validation episodes, so if no PPO
iterate beats it, the export is the student unchanged (its provenance's ``init.improved`` is
false). The budget (``budget_env_s``) adds the student's own budget to this run's: the design cost
counts every env-second that chose it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from ballbeam_gym.validation import integer

from .policy import AgentPolicy, AgentSpec

__all__ = ["InitSettings", "freeze_actor", "initial_policy", "load_actor", "policy_kwargs"]

#: The algorithms an ``init`` block applies to: those whose exported actor is a clipped mean.
ALGORITHMS = ("ppo",)


@dataclasses.dataclass(frozen=True)
class InitSettings:
    """The ``init`` block of a config.

    Attributes:
        family: the shipped family whose member ``seed`` is the starting actor of seed ``seed``.
        critic_decisions: decisions (counted over all envs, 20 ms each) trained with the actor
            frozen, the first of the config's ``n_timesteps``; 0: none.
    """

    family: str
    critic_decisions: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.family, str) or not self.family:
            raise ValueError(f"init family must be a shipped family's name, got {self.family!r}")
        object.__setattr__(
            self,
            "critic_decisions",
            integer(self.critic_decisions, "init critic_decisions", low=0, high=10**9),
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> InitSettings:
        """From a config's ``init`` block.

        Raises:
            ValueError: for a missing family, unknown keys or bad values.
        """
        data = dict(data or {})
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown or "family" not in data:
            raise ValueError(f"init needs a family and takes only {names}; got keys {sorted(data)}")
        return cls(**data)


def initial_policy(settings: InitSettings, seed: int, spec: AgentSpec) -> AgentPolicy:
    """Member ``seed`` of the settings' shipped family, checked against the config's ``spec``.

    Raises:
        ValueError: for an unknown family or seed (naming the valid ones), or a member whose
            interface differs from ``spec`` or whose output is not a clipped mean.
    """
    from .families import load

    policy = load(settings.family, seed=seed)
    if policy.spec != spec:
        mine, theirs = spec.as_dict(), policy.spec.as_dict()
        differ = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise ValueError(
            f"init: {settings.family}@{seed} reads another interface than the config's agent "
            f"block (differing: {differ}); copy its agent block: {theirs}"
        )
    if policy.squash != "clip":
        raise ValueError(
            f"init: {settings.family}@{seed} squashes by {policy.squash!r}; PPO's actor is a "
            "clipped mean, so only a 'clip' actor maps onto it"
        )
    return policy


def policy_kwargs(policy: AgentPolicy, kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """PPO's ``policy_kwargs`` for an actor shaped as ``policy``; ``kwargs``' net_arch: the critic."""
    from torch import nn

    out = dict(kwargs or {})
    if "activation_fn" in out:
        raise ValueError("init: the activation is the initial actor's; drop activation_fn")
    hidden = [int(w.shape[0]) for w, _ in policy.weights[:-1]]
    critic = out.pop("net_arch", hidden)
    if isinstance(critic, Mapping):
        raise ValueError(
            f"init: net_arch is the critic's widths (a list), the actor's are {hidden}; got {critic!r}"
        )
    activation = {"relu": nn.ReLU, "tanh": nn.Tanh}.get(policy.activation)
    if activation is None:
        raise ValueError(f"init: cannot map the activation {policy.activation!r} onto PPO")
    return {**out, "net_arch": {"pi": hidden, "vf": list(critic)}, "activation_fn": activation}


def _actor_linears(model: Any) -> list[Any]:
    from torch import nn

    layers = [
        m for m in model.policy.mlp_extractor.policy_net.modules() if isinstance(m, nn.Linear)
    ]
    return [*layers, model.policy.action_net]


def load_actor(model: Any, policy: AgentPolicy) -> None:
    """Copy ``policy``'s layers into the PPO ``model``'s actor (its policy net and action net).

    Raises:
        ValueError: when the shapes differ.
    """
    import torch

    linears = _actor_linears(model)
    if len(linears) != len(policy.weights):
        raise ValueError(
            f"init: the actor has {len(linears)} layers, the initial policy {len(policy.weights)}"
        )
    with torch.no_grad():
        for layer, (w, b) in zip(linears, policy.weights, strict=True):
            if tuple(layer.weight.shape) != w.shape:
                raise ValueError(
                    f"init: layer {tuple(layer.weight.shape)} cannot take weights {w.shape}"
                )
            layer.weight.copy_(torch.as_tensor(np.asarray(w), dtype=layer.weight.dtype))
            layer.bias.copy_(torch.as_tensor(np.asarray(b), dtype=layer.bias.dtype))


def freeze_actor(model: Any, frozen: bool) -> None:
    """Exclude (``frozen``) or include the actor and its log-std in PPO's gradient steps.

    A parameter without gradient is skipped by Adam, so the frozen actor does not move while the
    value loss trains the critic (the two share no layer: SB3's ``MlpPolicy`` extracts the
    features of each separately through a flatten).
    """
    params = [p for m in _actor_linears(model) for p in m.parameters()]
    params.append(model.policy.log_std)
    for p in params:
        p.requires_grad_(not frozen)
        if frozen:
            p.grad = None
