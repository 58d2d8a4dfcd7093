"""The oracle: the best-informed controller the benchmark runs, the top of the normalised score.

A normalised score (:func:`~ballbeam_gym.lab.cost.normalised_scores`) puts every episode's cost J
between a floor (the default ``lqr``) and this oracle: 0 is as good as the floor, 1 as good as the
oracle. The oracle is the registered ``nmpc`` with everything a controller could be told:

* **the plant's true parameters** of the episode: every field of
  :data:`~ballbeam_gym.params.COEFFICIENT_FIELDS` (ball, motor, beam) is a parameter of its NLP,
  set before each episode from ``env.unwrapped.scenario`` (:meth:`NMPC.set_plant`), and its
  prediction model is the episode's plant model (``"consistent"`` on the structural-mismatch
  episodes, else ``"nominal"``);
* **the reference over its whole horizon**: the env's preview (``preview_steps = horizon + 1``
  values of y_d, 20 ms apart; ``reference="preview"``);
* **a long horizon**: :data:`HORIZON` steps of 20 ms (0.5 s, against the default ``nmpc``'s 0.3 s;
  on test episode 0, 1 s changed J by 0.03 % at 2.5 times the compute);
* **exact measurements**: no rig (no ADC, encoder, noise, delay or PWM grid), the last sample
  (``measurement="last"``).

It does not know the disturbance: like any controller it estimates the pulse with the NMPC's
disturbance estimator. So it is an *upper reference*, not a bound: a policy can beat it on an
episode (a luckier response to the pulse, a better trade between the cost's terms than the NMPC's
quadratic stage cost), and then its score exceeds 1. The tests check that no built-in policy
beats it by more than numerical noise on a sample of episodes.

It runs once per suite version: :func:`run_oracle` over a suite's episodes, one episode at a time
on an executor, and :func:`write_oracle` stores each episode's metrics and J in
``ballbeam_gym/lab/oracle_results/<suite>.json`` (plain JSON, no pickle), keyed by the suite's name,
version and fingerprint, with the floor's J per episode (:func:`run_floor`: the default ``lqr``
run exactly as ``ballbeam-compare`` runs it, rig and all); :func:`stored_costs` reads both back
and refuses a stale file. The command::

    python -m ballbeam_gym.lab.oracle --suite test validation stress tracking

computes what is missing or stale (``--force``: everything; see ``docs/protocol.md`` for what it
costs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..params import COEFFICIENT_FIELDS
from .cost import episode_cost
from .metrics import BAND_M, metrics
from .suites import Episode, Suite, get_suite

__all__ = [
    "CONTROL_PERIOD_S",
    "FLOOR",
    "HORIZON",
    "ORACLE_DIR",
    "OracleResults",
    "oracle_episode",
    "oracle_options",
    "prediction_model",
    "read_oracle",
    "run_floor",
    "run_oracle",
    "stored_costs",
    "stored_suites",
    "write_oracle",
]

#: The oracle's horizon (steps of :data:`CONTROL_PERIOD_S`): 0.5 s.
HORIZON = 25
#: Its decision period (s), the preview's spacing.
CONTROL_PERIOD_S = 0.02
#: Where the stored results live (package data).
ORACLE_DIR = Path(__file__).parent / "oracle_results"
#: The floor of the normalised score: the default LQR.
FLOOR = "lqr"
#: The stored file's format.
FORMAT = 1


def oracle_options(model: str = "nominal") -> dict[str, Any]:
    """The ``nmpc`` options of the oracle for a plant of model ``model``."""
    return {
        "horizon": HORIZON,
        "control_period": CONTROL_PERIOD_S,
        "preview_dt": CONTROL_PERIOD_S,
        "reference": "preview",
        "measurement": "last",
        "model": model,
        "plant_parameters": COEFFICIENT_FIELDS,
    }


def _env_kwargs() -> dict[str, Any]:
    return {
        "observation": "v1",
        "preview_steps": HORIZON + 1,
        "preview_dt": CONTROL_PERIOD_S,
    }


_CONTROLLERS: dict[str, Any] = {}


def _controller(model: str) -> Any:
    """One NMPC per plant model and process (its NLP is built once)."""
    if model not in _CONTROLLERS:
        from . import registry

        _CONTROLLERS[model] = registry.make("nmpc", dt=0.001, **oracle_options(model))
    return _CONTROLLERS[model]


def prediction_model(scenario: Any) -> str:
    """The model the oracle's NMPC predicts an episode's plant with.

    The NMPC predicts with (7), (8) or the power-consistent model; the fuzzy model (26)/(27)
    approximates (7), which is the oracle's model for it.
    """
    return scenario.model if scenario.model in ("simplified", "consistent") else "nominal"


def oracle_episode(e: Episode, success_rule: str = "band") -> dict[str, Any]:
    """Run the oracle on one episode of a suite.

    Args:
        e: the episode (its rig, if any, is left out: the oracle measures exactly).
        success_rule: the suite's success rule.

    Returns:
        The episode's metrics (:func:`~ballbeam_gym.lab.metrics.metrics`).
    """
    import gymnasium as gym

    from .rollout import rollout

    env = gym.make(
        "BallBeam-v1", disable_env_checker=True, episode_seconds=e.seconds, **_env_kwargs()
    )
    env.reset(seed=e.seed, options=e.reset_options())
    scenario = env.unwrapped.scenario
    nmpc = _controller(prediction_model(scenario))
    nmpc.set_plant(scenario.params.with_ball(scenario.ball))
    traj = rollout(nmpc, env=env, seed=e.seed, options=e.reset_options(), mode="sim")
    env.close()
    return metrics(traj, band=BAND_M, success_rule=success_rule)


def _task(payload: tuple[str, int]) -> tuple[int, dict[str, Any]]:
    name, index = payload
    suite = get_suite(name)
    return index, oracle_episode(suite.episodes[index], suite.success)


@dataclass(frozen=True)
class OracleResults:
    """The oracle's results on one suite version.

    Attributes:
        suite: the suite's name.
        version: its version.
        fingerprint: its fingerprint (:meth:`Suite.fingerprint`).
        metrics: per episode, in index order, the metrics.
        J: per episode, the cost J (m).
        J_floor: per episode, the floor's cost J (m), or None before :func:`run_floor`.
    """

    suite: str
    version: str
    fingerprint: str
    metrics: tuple[dict[str, Any], ...]
    J: tuple[float, ...]
    J_floor: tuple[float, ...] | None = None


def run_oracle(suite: Suite, executor: Any = None, progress: Any = None) -> OracleResults:
    """Run the oracle on every episode of ``suite``.

    Args:
        suite: the suite (a registered one: the workers look it up by name).
        executor: an object with ``map(fn, items)`` (e.g. a :class:`concurrent.futures.Executor`),
            default serial.
        progress: called with ``(done, total)`` after each episode.

    Returns:
        The :class:`OracleResults`.
    """
    items = [(suite.name, e.index) for e in suite.episodes]
    mapper = map if executor is None else executor.map
    found: dict[int, dict[str, Any]] = {}
    for index, m in mapper(_task, items):
        found[index] = m
        if progress is not None:
            progress(len(found), len(items))
    ordered = tuple(found[i] for i in range(len(items)))
    J = tuple(
        float(episode_cost(m, e.seconds)) for m, e in zip(ordered, suite.episodes, strict=True)
    )
    return OracleResults(suite.name, suite.version, suite.fingerprint(), ordered, J)


def _path(name: str, folder: Path | None) -> Path:
    return (ORACLE_DIR if folder is None else Path(folder)) / f"{name}.json"


def _plain(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def write_oracle(results: OracleResults, folder: Path | None = None) -> Path:
    """Store :class:`OracleResults` as JSON (``<folder>/<suite>.json``, default the package's)."""
    path = _path(results.suite, folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {
        "format": FORMAT,
        "suite": results.suite,
        "version": results.version,
        "fingerprint": results.fingerprint,
        "oracle": {
            "policy": "nmpc",
            "options": {
                **oracle_options("nominal or consistent, the episode's"),
                "plant_parameters": list(COEFFICIENT_FIELDS),
            },
        },
        "J": list(results.J),
        "floor": {"policy": FLOOR},
        "J_floor": None if results.J_floor is None else list(results.J_floor),
        "metrics": [{k: _plain(v) for k, v in m.items()} for m in results.metrics],
    }
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return path


def stored_suites(folder: Path | None = None) -> list[str]:
    """The suites with stored oracle results."""
    root = ORACLE_DIR if folder is None else Path(folder)
    return sorted(p.stem for p in root.glob("*.json"))


def read_oracle(suite: Suite, folder: Path | None = None) -> OracleResults:
    """The stored :class:`OracleResults` of ``suite``.

    Raises:
        ValueError: when no results are stored for the suite, or they are of another version
            or fingerprint (the suite changed: rerun ``python -m ballbeam_gym.lab.oracle``).
    """
    path = _path(suite.name, folder)
    if not path.is_file():
        raise ValueError(
            f"no oracle results for suite {suite.name!r} ({path}); stored for "
            f"{stored_suites(folder)}; compute them with python -m ballbeam_gym.lab.oracle "
            f"--suite {suite.name}"
        )
    data = json.loads(path.read_text())
    if (data.get("version"), data.get("fingerprint")) != (suite.version, suite.fingerprint()):
        raise ValueError(
            f"the oracle results in {path} are for suite {suite.name!r} version "
            f"{data.get('version')!r} (fingerprint {str(data.get('fingerprint'))[:12]}), not "
            f"version {suite.version!r} ({suite.fingerprint()[:12]}); rerun python -m "
            f"ballbeam_gym.lab.oracle --suite {suite.name}"
        )
    n = len(suite.episodes)
    J = np.asarray(data["J"], dtype=np.float64)
    floor = data.get("J_floor")
    for name, x in (("J", J), ("J_floor", None if floor is None else np.asarray(floor, float))):
        if x is not None and (x.shape != (n,) or not np.isfinite(x).all()):
            raise ValueError(f"{path}: {name} is not one finite cost per episode ({n})")
    return OracleResults(
        data["suite"], data["version"], data["fingerprint"], tuple(data["metrics"]),
        tuple(J.tolist()), None if floor is None else tuple(float(v) for v in floor),
    )  # fmt: skip


def stored_costs(suite: Suite, folder: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The floor's and the oracle's stored cost J (m) per episode of ``suite``, in its order.

    Raises:
        ValueError: as :func:`read_oracle`, or when the floor was not stored.
    """
    results = read_oracle(suite, folder)
    if results.J_floor is None:
        raise ValueError(
            f"the oracle results of suite {suite.name!r} have no floor; run python -m "
            f"ballbeam_gym.lab.oracle --suite {suite.name}"
        )
    return np.asarray(results.J_floor), np.asarray(results.J)


def run_floor(suite: Suite) -> tuple[float, ...]:
    """The floor's (the default :data:`FLOOR`'s) cost J (m) per episode, as the comparison runs it."""
    from .resolve import resolve_policy
    from .runner import run_episodes

    policy = resolve_policy(FLOOR)
    results = run_episodes(
        policy, suite.episodes, success_rule=suite.success, label=FLOOR, suite=suite.name,
        env_kwargs=suite.env_kwargs,
    )  # fmt: skip
    return tuple(
        float(episode_cost(r.metrics, e.seconds))
        for r, e in zip(results, suite.episodes, strict=True)
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Compute and store the oracle's and the floor's results where missing or stale."""
    import dataclasses
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from .suites import suite_names

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--suite", nargs="+", required=True, choices=suite_names())
    parser.add_argument("--workers", type=int, default=2, help="processes for the oracle")
    parser.add_argument("--force", action="store_true", help="recompute what is stored")
    parser.add_argument("--out", type=Path, default=None, help="default: the package's folder")
    args = parser.parse_args(argv)
    for name in args.suite:
        suite = get_suite(name)
        start = time.perf_counter()
        try:
            results = None if args.force else read_oracle(suite, args.out)
        except ValueError:
            results = None
        if results is None:

            def progress(done: int, total: int, start: float = start, name: str = name) -> None:
                if done % 10 == 0 or done == total:
                    elapsed = time.perf_counter() - start
                    print(f"{name}: oracle {done}/{total} in {elapsed:.0f} s", file=sys.stderr,
                          flush=True)  # fmt: skip

            context = get_context("forkserver")
            with ProcessPoolExecutor(args.workers, mp_context=context) as pool:
                results = run_oracle(suite, pool, progress)
        if results.J_floor is None or args.force:
            results = dataclasses.replace(results, J_floor=run_floor(suite))
            print(f"{name}: floor in {time.perf_counter() - start:.0f} s", file=sys.stderr)
        print(f"wrote {write_oracle(results, args.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
