"""Why TSFADSC's defaults depart from the paper's literal law: the numbers behind the README.

    python scripts/departures.py          # about 1 minute

Runs TSFADSC variants on cases 1-4 (simulation, 1 ms, batched) and prints, per variant and case,
whether the ball balances, the 2 % settling time, the steady-state error, when the ball left the
beam, the time on a stop, and the largest beam-angle command |x_3d| with the first time it passed
the stops.
"""

from __future__ import annotations

import sys

import numpy as np
from ballbeam_gym.controllers import TSFADSC
from tqdm import tqdm

from ballbeam_gym.lab.metrics import BAND_M, metrics
from ballbeam_gym.lab.rollout import rollout_batch

VARIANTS = {
    "default (saturation, limit at the stops)": {},
    "literal law (sign, no limit)": {"switching": "sign", "x3_command_limit": None},
    "sign, limit at the stops": {"switching": "sign"},
    "saturation, no limit": {"x3_command_limit": None},
    "phi = (0.01, 0.01, 0.01, 0.1)": {"boundary_layer": (0.01, 0.01, 0.01, 0.1)},
    "phi = (0.02, 0.05, 0.05, 0.5)": {"boundary_layer": (0.02, 0.05, 0.05, 0.5)},
    "phi = (0.1, 0.1, 0.1, 1.0)": {"boundary_layer": (0.1, 0.1, 0.1, 1.0)},
}


def main() -> int:
    print(
        "| variant | case | balances | settling | ss error | ball left at | on stop | max abs(x3d) | first beyond stop |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for label, kwargs in tqdm(VARIANTS.items(), desc="variants", leave=False, file=sys.stderr):
        ctrl = TSFADSC(**kwargs)
        for case, tr in zip(
            (1, 2, 3, 4), rollout_batch(ctrl, 4, options={"case": [1, 2, 3, 4]}), strict=True
        ):
            m = metrics(tr, band=BAND_M)
            x3d = np.abs(tr.diagnostics["x3d"])
            beyond = np.flatnonzero(x3d > ctrl.params.x3_stop)
            settle = (
                "never" if m["settling_time_s"] == float("inf") else f"{m['settling_time_s']:.2f} s"
            )
            print(
                f"| {label} | {case} | {'yes' if m['success'] else 'no'} | {settle} | "
                f"{m['steady_state_error_m'] * 1e3:.2f} mm | {f'{tr.time[-1]:.2f} s' if tr.terminated else '-'} | "
                f"{m['time_on_stop_s']:.2f} s | {x3d.max():.3f} rad | "
                f"{f'{tr.time[beyond[0]]:.2f} s' if len(beyond) else '-'} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
