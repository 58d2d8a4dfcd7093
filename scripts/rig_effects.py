"""The effect of each non-ideality of the rig model on the controllers, one at a time.

    python scripts/rig_effects.py                     # TSFADSC and DSC on case 1, about 30 s
    python scripts/rig_effects.py --controllers tsfadsc smc --case 3

"Ideal" is the wrapper with every element made negligible (24-bit ADC and PWM, a 2^30-count encoder,
the true velocities); each row then switches one element to its default (or to the stated value).
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
from tqdm import tqdm

from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.resolve import resolve_policy
from ballbeam_gym.lab.rollout import rollout
from ballbeam_gym.wrappers import RigWrapper

IDEAL = {"adc_bits": 24, "pwm_bits": 24, "encoder_cpr": 2**30, "velocity_estimation": False}
EFFECTS = [
    ("plant alone (no wrapper)", None),
    ("ideal wrapper", {}),
    ("12-bit ADC", {"adc_bits": 12}),
    ("position noise 0.5 mm rms", {"noise": True}),
    ("2000-count motor encoder", {"encoder_cpr": 2000}),
    (
        "velocity estimates (25 / 50 Hz)",
        {"velocity_estimation": True, "adc_bits": 12, "encoder_cpr": 2000},
    ),
    ("10-bit PWM", {"pwm_bits": 10}),
    ("dead zone 0.5 V", {"dead_zone": 0.5}),
    ("delay 1 sample", {"delay_steps": 1}),
    ("delay 5 samples", {"delay_steps": 5}),
    ("default rig", "default"),
]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controllers", nargs="+", default=["tsfadsc", "dsc"])
    parser.add_argument("--case", type=int, default=1, choices=[1, 2, 3, 4])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"Case {args.case}; settling time (2 % band, 3.6 mm) / steady-state error / peak |u|\n")
    print("| rig element | " + " | ".join(args.controllers) + " |")
    print("|---|" + "---|" * len(args.controllers))
    for label, change in tqdm(EFFECTS, desc="rig elements", leave=False, file=sys.stderr):
        cells = []
        for name in args.controllers:
            env = gym.make("BallBeam-v0", case=args.case, disable_env_checker=True)
            if change == "default":
                env = RigWrapper(env)
            elif change is not None:
                env = RigWrapper(env, **{**IDEAL, **change})
            m = metrics(rollout(resolve_policy(name), env=env, seed=args.seed), band=BAND_M)
            settle = (
                "never" if m["settling_time_s"] == float("inf") else f"{m['settling_time_s']:.2f} s"
            )
            cells.append(
                f"{settle} / {m['steady_state_error_m'] * 1e3:.2f} mm / {m['max_abs_voltage_v']:.1f} V"
            )
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
