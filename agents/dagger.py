"""Oracle-guided imitation: DAgger with a privileged NMPC teacher (issue 23's first design).

A config with ``algo: dagger`` (``agents/configs/dagger.yml``) trains a NumPy
:class:`~ballbeam_gym.agents.policy.AgentPolicy` by DAgger (Ross, Gordon and Bagnell, "A
Reduction of Imitation Learning and Structured Prediction to No-Regret Online Learning", 2011)
instead of reinforcement learning:

* **The teacher** is the registered ``nmpc`` told what no deployed controller knows — the
  privileged information of the *teacher-student* designs (Chen et al., "Learning by Cheating",
  2019; Lee et al., "Learning quadrupedal locomotion over challenging terrain", 2020): the
  episode's true plant (every coefficient of :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS`,
  :meth:`NMPC.set_plant`; the power-consistent model on the rows that run it), the exact state
  (``info["true_observation"]`` of the rig: no ADC, encoder, noise or delay) and the reference
  over its horizon (the env's preview). It is the benchmark's oracle
  (:mod:`ballbeam_gym.lab.oracle`) with the horizon of the config's ``dagger.teacher_horizon``
  (default 15 steps of 20 ms: 0.3 s, four times cheaper per solve than the oracle's 0.5 s).
* **The student** sees what every policy of the benchmark sees — the rig's measurements of the
  ``BallBeam-v1`` observation through its :class:`~ballbeam_gym.agents.policy.AgentInterface`
  (window means, the history of past windows, the error integral, the output it holds) — and
  decides every 20 ms, when the teacher does (both start at t = 0 with the same period).
* **DAgger**: iteration 0 collects episodes of the training distribution
  (:mod:`ballbeam_gym.lab.distribution`, rig, noise, delay, mismatch and all) driven by the
  teacher; iteration i drives them with the mixture ``beta_i teacher + (1 - beta_i) student``
  (per decision, a seeded coin); at every decision of every iteration the teacher's voltage is the
  label of the student's input. After each iteration the student is fitted (mean squared error
  on the normalised voltage, Adam, minibatches) to the aggregate of every iteration's labels,
  from its previous weights, and exported and scored on the ``validation`` episodes by J (as
  :class:`~ballbeam_gym.agents.train.ValidationCallback` scores an RL run); the best is kept.

The seed fixes the network's initialisation, the episodes' draws (reset seeds
:data:`SEED_BASE` + ``1000 seed + n_envs batch + row``: at most :data:`MAX_EPISODES` episodes per
seed, disjoint from every suite's seeds, tested), the coins and the minibatches: a seed's outputs
are the same run alone or beside others.

**Budget.** ``n_timesteps`` counts the labelled decisions (20 ms each) over all iterations; each
iteration collects whole batches of ``n_envs`` episodes until it holds its share. The provenance
records them as env-seconds, with the teacher's solves and the CPU seconds they took.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ballbeam_gym.validation import integer, real

from .policy import AgentInterface, AgentPolicy, AgentSpec

__all__ = ["SEED_BASE", "DaggerSettings", "Teacher", "collect", "fit", "train_seed"]

#: The reset seeds of the collected episodes start here (row ``j`` of batch ``b`` of training
#: seed ``s``: ``SEED_BASE + 1000 s + n_envs b + j``); the suites' seeds lie elsewhere.
SEED_BASE = 70_000_000
#: The most decisions one seed may collect (bounds memory: 4 bytes x inputs per decision).
MAX_DECISIONS = 5_000_000
#: The most episodes one seed may collect: its reset seeds stay below the next seed's.
MAX_EPISODES = 1000


@dataclasses.dataclass(frozen=True)
class DaggerSettings:
    """The ``dagger`` block of a config.

    Attributes:
        iterations: DAgger iterations (the first one driven by the teacher alone), >= 1.
        beta: the teacher's share of the decisions per iteration (one value per iteration, or
            fewer: the last one repeats); the first must be 1.
        epochs: passes over the aggregate dataset after each iteration.
        batch_size: minibatch size (decisions).
        learning_rate: Adam's step.
        weight_decay: Adam's L2 weight decay.
        teacher_horizon: the teacher NMPC's horizon (steps of 20 ms).
        net_arch: the hidden layers' widths.
        activation: ``"relu"`` or ``"tanh"``.
    """

    iterations: int = 6
    beta: tuple[float, ...] = (1.0, 0.5, 0.25, 0.1, 0.0)
    epochs: int = 15
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 0.0
    teacher_horizon: int = 15
    net_arch: tuple[int, ...] = (256, 256)
    activation: str = "relu"

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("iterations", integer(self.iterations, "iterations", low=1, high=1000))
        beta = tuple(real(b, "beta", low=0.0, high=1.0) for b in self.beta)
        if not beta or beta[0] != 1.0:
            raise ValueError(f"beta must start with 1.0 (the teacher's own episodes), got {beta!r}")
        put("beta", beta)
        put("epochs", integer(self.epochs, "epochs", low=1, high=10_000))
        put("batch_size", integer(self.batch_size, "batch_size", low=1, high=1_000_000))
        put("learning_rate", real(self.learning_rate, "learning_rate", low=0.0, low_open=True))
        put("weight_decay", real(self.weight_decay, "weight_decay", low=0.0))
        put("teacher_horizon", integer(self.teacher_horizon, "teacher_horizon", low=1, high=200))
        arch = tuple(integer(w, "net_arch", low=1, high=4096) for w in self.net_arch)
        if not 1 <= len(arch) <= 8:
            raise ValueError(f"net_arch must hold 1 to 8 widths, got {list(self.net_arch)!r}")
        put("net_arch", arch)
        if self.activation not in ("relu", "tanh"):
            raise ValueError(f"unknown activation {self.activation!r}; valid are ['relu', 'tanh']")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> DaggerSettings:
        """From a config's ``dagger`` block (None: the defaults).

        Raises:
            ValueError: for unknown keys or bad values.
        """
        data = dict(data or {})
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"unknown dagger settings {unknown}; valid are {names}")
        for key in ("beta", "net_arch"):
            if key in data:
                value = data[key]
                data[key] = tuple(value) if isinstance(value, (list, tuple)) else (value,)
        return cls(**data)

    def beta_at(self, iteration: int) -> float:
        """The teacher's share at ``iteration`` (0-based)."""
        return self.beta[min(iteration, len(self.beta) - 1)]


class Teacher:
    """The privileged NMPC: the true plant, the exact state, the reference over its horizon.

    One NMPC per plant model (its NLP is built once); before a row's solve its plant is set to
    that row's episode. Its rows carry the NMPC's state (warm start, disturbance estimate).

    Args:
        n: rows.
        horizon: steps of 20 ms.
    """

    def __init__(self, n: int, horizon: int) -> None:
        from ballbeam_gym.lab.oracle import CONTROL_PERIOD_S

        self.period = CONTROL_PERIOD_S
        self.horizon = horizon
        self._nmpc: dict[str, Any] = {}
        self.models = ["nominal"] * n
        self.plants: list[Any] = [None] * n
        self.solves = 0
        self.cpu_seconds = 0.0
        #: The NMPC's state per row (every model's NMPC has the same fields).
        self.rows: np.ndarray = self._controller("nominal").initial_state(n)

    def _controller(self, model: str) -> Any:
        """The NMPC predicting with ``model`` (built on first use: its NLP is built once)."""
        if model not in self._nmpc:
            from ballbeam_gym.lab import registry
            from ballbeam_gym.lab.oracle import oracle_options

            options = {**oracle_options(model), "horizon": self.horizon}
            self._nmpc[model] = registry.make("nmpc", dt=self.period, **options)
        return self._nmpc[model]

    @property
    def preview_steps(self) -> int:
        """The preview the teacher reads (its horizon's nodes)."""
        return self.horizon + 1

    def start(self, i: int, scenario: Any) -> None:
        """Row ``i`` starts the episode of ``scenario`` (the oracle's choice of prediction model)."""
        from ballbeam_gym.lab.oracle import prediction_model

        self.models[i] = prediction_model(scenario)
        self.plants[i] = scenario.params.with_ball(scenario.ball)
        self.rows[i] = 0.0

    def act(self, true_obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        """The teacher's voltages (V) at a decision for the rows ``live`` (indices)."""
        out = np.zeros(len(live))
        start = time.process_time()
        for k, i in enumerate(live):
            nmpc = self._controller(self.models[i])
            if nmpc.plant is not self.plants[i]:  # rows of one batch share an NMPC per model
                nmpc.set_plant(self.plants[i])
            fresh = np.array([self.rows[i, 0] < 0.5])
            u, state = nmpc.predict(
                true_obs[i : i + 1], state=self.rows[i : i + 1], episode_start=fresh
            )
            self.rows[i] = state[0]
            out[k] = float(np.asarray(u).reshape(-1)[0])
        self.cpu_seconds += time.process_time() - start
        self.solves += len(live)
        return out


class _Network:
    """The student's MLP in torch (trained) and as NumPy layers (run)."""

    def __init__(self, n_in: int, settings: DaggerSettings, seed: int) -> None:
        import torch
        from torch import nn

        torch.manual_seed(seed)
        layers: list[Any] = []
        width = n_in
        act = nn.ReLU if settings.activation == "relu" else nn.Tanh
        for w in settings.net_arch:
            layers += [nn.Linear(width, w), act()]
            width = w
        layers.append(nn.Linear(width, 1))
        self.module = nn.Sequential(*layers)
        self.settings = settings
        self.optimizer = torch.optim.Adam(
            self.module.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
        )

    def weights(self) -> list[tuple[np.ndarray, np.ndarray]]:
        from torch import nn

        return [
            (m.weight.detach().numpy().copy(), m.bias.detach().numpy().copy())
            for m in self.module
            if isinstance(m, nn.Linear)
        ]

    def policy(self, spec: AgentSpec, metadata: Mapping[str, Any] | None = None) -> AgentPolicy:
        return AgentPolicy(
            self.weights(), self.settings.activation, spec, squash="clip", metadata=metadata
        )


def collect(
    interface: AgentInterface,
    teacher: Teacher,
    env_kwargs: Mapping[str, Any],
    rig: Mapping[str, Any] | None,
    seeds: list[int],
    beta: float,
    rng: np.random.Generator,
    student: AgentPolicy | None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """One batch of episodes (one per seed), driven by the mixture, labelled by the teacher.

    Args:
        interface: the student's bookkeeping (its spec's inputs are the labelled inputs).
        teacher: the teacher, with one row per seed.
        env_kwargs: the 1 ms vector env's arguments (the training distribution).
        rig: the rig's arguments (None: the plant as it is).
        seeds: the episodes' reset seeds.
        beta: the teacher's share of the decisions that drive the episodes.
        rng: the coins.
        student: the student as it runs (None with ``beta = 1``): its network acts on the inputs.

    Returns:
        ``(inputs (m, input_size) float32, labels (m,) float32 in [-1, 1], decisions m)``.
    """
    from ballbeam_gym.vector_env import BallBeamVectorEnv
    from ballbeam_gym.wrappers import RigVectorWrapper

    n = len(seeds)
    kwargs = {
        **env_kwargs,
        "observation": "v1",
        "preview_steps": teacher.preview_steps,
        "preview_dt": teacher.period,
        "frame_skip": 1,
    }
    base = BallBeamVectorEnv(n, **kwargs)
    venv: Any = base if rig is None else RigVectorWrapper(base, **rig)
    obs, infos = venv.reset(seed=list(seeds))
    true_obs = np.asarray(infos.get("true_observation", obs), dtype=np.float64)
    for i, scenario in enumerate(base.scenarios):
        teacher.start(i, scenario)
    width = interface.spec.observation_width  # the causal track: the student reads no preview
    rows = interface.observe(obs[:, :width], interface.initial_state(n))
    hold = interface.hold
    active = np.ones(n, dtype=bool)
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    u_max = interface.spec.u_max
    while active.any():
        live = np.flatnonzero(active)
        x = interface.decision_input(obs[:, :width], rows)
        label = np.clip(teacher.act(true_obs, live) / u_max, -1.0, 1.0)
        xs.append(x[live])
        ys.append(label.astype(np.float32))
        action = np.zeros(n)
        action[live] = label
        if student is not None and beta < 1.0:
            mine = rng.random(len(live)) >= beta
            if mine.any():
                action[live[mine]] = student.network(x[live[mine]])
        rows = interface.commit(action, x, rows)
        for _ in range(hold):
            u = interface.voltage(rows).astype(np.float32).reshape(n, 1)
            obs, _, term, trunc, step_infos = venv.step(u)
            true_obs = np.asarray(step_infos.get("true_observation", obs), dtype=np.float64)
            active &= ~(term | trunc)
            if not active.any():
                break
            rows = interface.observe(obs[:, :width], rows)
    venv.close()
    X = np.concatenate(xs).astype(np.float32)
    Y = np.concatenate(ys).astype(np.float32)
    return X, Y, len(Y)


def fit(
    net: _Network, X: np.ndarray, Y: np.ndarray, epochs: int, rng: np.random.Generator
) -> float:
    """Minibatch Adam on the mean squared error of the normalised voltage; the last epoch's loss."""
    import torch

    module, opt, size = net.module, net.optimizer, net.settings.batch_size
    Xt, Yt = torch.from_numpy(X), torch.from_numpy(Y).reshape(-1, 1)
    loss_sum = 0.0
    for _ in range(epochs):
        order = torch.from_numpy(rng.permutation(len(X)))
        loss_sum = 0.0
        for k in range(0, len(X), size):
            idx = order[k : k + size]
            opt.zero_grad()
            loss = torch.mean((module(Xt[idx]) - Yt[idx]) ** 2)
            loss.backward()
            opt.step()
            loss_sum += float(loss.detach()) * len(idx)
    return loss_sum / len(X)


def _too_many(total: int, n: int) -> str:
    return (
        f"{total} decisions need more than {MAX_EPISODES} episodes ({n} at a time) for one seed, "
        f"the most a seed collects (its reset seeds stay below the next seed's); lower n_timesteps"
    )


def train_seed(
    config: dict[str, Any],
    seed: int,
    out: Path,
    *,
    timesteps: int | None,
    n_envs: int | None,
    episodes: list[Any],
    validation: Any,
    command: str,
    note: str,
    torch_threads: int,
) -> Path:
    """One seed of a ``dagger`` config into ``out`` (see the module docstring); the export's stem.

    Called by :func:`ballbeam_gym.agents.train.train_seed`, which checks the arguments and makes
    ``validation`` (its :class:`~ballbeam_gym.agents.train.ValidationCallback` on ``episodes``).
    """
    import torch

    from .train import environment, provenance

    torch.set_num_threads(int(torch_threads))
    settings = DaggerSettings.from_dict(config.get("dagger"))
    spec = AgentSpec.from_dict(config["agent"])
    if spec.preview or spec.residual_base is not None:
        raise ValueError("a dagger student reads no preview and corrects no base policy")
    interface = AgentInterface(spec, dt=0.001)
    total = int(timesteps if timesteps is not None else config["n_timesteps"])
    total = integer(total, "timesteps", low=1, high=MAX_DECISIONS, unit="decisions")
    n = integer(n_envs if n_envs is not None else config["n_envs"], "n_envs", low=1, high=1000)
    env_kwargs, rig = environment(config)
    env_kwargs = {k: v for k, v in env_kwargs.items() if k not in ("preview_steps", "observation")}
    per_episode = round(float(env_kwargs.get("episode_seconds", 20.0)) / spec.agent_dt)
    if -(-total // per_episode) > MAX_EPISODES:
        raise ValueError(_too_many(total, n))
    rng = np.random.default_rng([SEED_BASE, seed])
    net = _Network(interface.input_size, settings, seed)
    teacher = Teacher(n, settings.teacher_horizon)
    share = -(-total // settings.iterations)
    X_all: list[np.ndarray] = []
    Y_all: list[np.ndarray] = []
    decisions = batch = 0
    best_weights = net.weights()
    load_before = os.getloadavg()[0]
    start, cpu_start = time.perf_counter(), time.process_time()
    history: list[dict[str, Any]] = []
    for iteration in range(settings.iterations):
        beta = settings.beta_at(iteration)
        student = None if iteration == 0 else net.policy(spec)
        got = 0
        while got < share and decisions < total:
            if n * (batch + 1) > MAX_EPISODES:  # episodes ended early: more were needed
                raise ValueError(_too_many(total, n))
            seeds = [SEED_BASE + MAX_EPISODES * seed + n * batch + j for j in range(n)]
            X, Y, m = collect(interface, teacher, env_kwargs, rig, seeds, beta, rng, student)
            X_all.append(X)
            Y_all.append(Y)
            got += m
            decisions += m
            batch += 1
        loss = fit(net, np.concatenate(X_all), np.concatenate(Y_all), settings.epochs, rng)
        policy = net.policy(spec)
        before = validation.best
        mean = validation.evaluate_policy(policy, decisions)
        if mean < before:
            best_weights = net.weights()
        history.append({
            "iteration": iteration, "beta": beta, "decisions": decisions,
            "loss": round(loss, 8), "validation_mean_J": mean,
        })  # fmt: skip
        if decisions >= total:
            break
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    meta = {
        "algo": "dagger",
        **provenance(
            config, seed, decisions, spec.agent_dt, n, validation, episodes, command=command,
            note=note, wall=wall, cpu=cpu, load_before=load_before, torch_threads=torch_threads,
            teacher={"horizon": settings.teacher_horizon, "solves": teacher.solves},
            dagger=[dict(h) for h in history],
            teacher_cpu_seconds=round(teacher.cpu_seconds, 1),
        ),
    }  # fmt: skip
    best = AgentPolicy(best_weights, settings.activation, spec, squash="clip", metadata=meta)
    stem = out / "policy"
    best.save(stem)
    return stem
