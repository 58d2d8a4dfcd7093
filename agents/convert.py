"""Convert agent files of the earlier formats 1 (plain agents) and 2 (rig agents) to format 3.

    python -m ballbeam_gym.agents.convert runs/sac/policy              # writes runs/sac/policy.json in format 3
    python -m ballbeam_gym.agents.convert runs/sac/policy --out new/sac

Format 1 described an agent that maps the features of one observation to a voltage every
``agent_dt`` (an MLP squashed by tanh, or clipped for PPO); format 2 the rig agents' richer
interface. Both are one :class:`~ballbeam_gym.agents.policy.AgentSpec` now: a format-1 agent is
``observation="last"`` without history, integral or previous output, with a ``"direct"`` action.
The weights (``.npz``) are not touched; the converted policy gives the same actions as before
(the shipped agents' test checks it bit for bit on recorded observations).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from .policy import (
    FORMAT_VERSION,
    AgentPolicy,
    AgentSpec,
    PolicyFileError,
    load_weights,
    policy_files,
)

__all__ = ["convert", "converted_info", "main"]

_FORMAT1_KEYS = ("format", "layers", "activation", "output", "agent_dt", "u_max")
_FORMAT2_KEYS = (
    "format",
    "kind",
    "layers",
    "activation",
    "squash",
    "pre_squash_clip",
    "rig",
    "inputs",
)


def converted_info(info: dict[str, Any]) -> dict[str, Any]:
    """A format-3 JSON document for a format-1 or format-2 one (its provenance kept).

    Raises:
        ValueError: for another format or missing fields.
    """
    fmt = info.get("format")
    provenance = {k: v for k, v in info.items() if k not in (*_FORMAT1_KEYS, *_FORMAT2_KEYS)}
    if fmt == 1:
        spec = AgentSpec(
            agent_dt=float(info["agent_dt"]), u_max=float(info["u_max"]), observation="last",
            history=0, error_integral=False, previous_output=False, action="direct",
        )  # fmt: skip
        squash, clip = str(info["output"]), None
    elif fmt == 2 and info.get("kind") == "rig":
        spec = AgentSpec.from_dict(info["rig"])
        squash, clip = str(info["squash"]), info.get("pre_squash_clip")
    else:
        raise ValueError(f"format {fmt!r} is neither 1 nor 2 (kind 'rig')")
    return {
        "format": FORMAT_VERSION,
        "layers": int(info["layers"]),
        "activation": info["activation"],
        "squash": squash,
        "pre_squash_clip": clip,
        "agent_dt": spec.agent_dt,
        "u_max": spec.u_max,
        "spec": spec.as_dict(),
        "inputs": spec.input_names,
        **provenance,
        "converted_from_format": fmt,
    }


def convert(stem: str | Path, out: str | Path | None = None) -> Path:
    """Convert ``<stem>.json`` (format 1 or 2) to format 3, as ``<out>.json`` (default: in place).

    The ``.npz`` is copied beside a new ``out``. The result is loaded once to check it.

    Returns:
        The stem of the converted files.

    Raises:
        PolicyFileError: for missing files or files of another format, naming them.
    """
    npz, meta = policy_files(stem)
    try:
        info = json.loads(meta.read_text())
        new = converted_info(info)
        load_weights(npz, new["layers"])
    except Exception as err:
        raise PolicyFileError(f"{meta} cannot be converted ({type(err).__name__}: {err})") from err
    target = Path(out) if out is not None else Path(stem)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:  # checked before anything changes
        trial = Path(tmp) / "policy"
        shutil.copyfile(npz, trial.with_suffix(".npz"))
        trial.with_suffix(".json").write_text(json.dumps(new, indent=2) + "\n")
        AgentPolicy.from_files(trial)
        if target.with_suffix(".npz").resolve() != npz.resolve():
            shutil.copyfile(npz, target.with_suffix(".npz"))
        os.replace(trial.with_suffix(".json"), target.with_suffix(".json"))
    return target


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(
        prog="python -m ballbeam_gym.agents.convert", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("stem", help="the files' stem (path without .npz / .json)")
    parser.add_argument("--out", default=None, help="the new stem (default: in place)")
    args = parser.parse_args(argv)
    try:
        print(f"wrote {convert(args.stem, args.out)}.json (format {FORMAT_VERSION})")
    except PolicyFileError as err:
        parser.error(str(err))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
