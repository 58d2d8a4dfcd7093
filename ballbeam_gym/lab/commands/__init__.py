"""The benchmark's command-line front ends, installed as console scripts with the package.

| Command | Module | What |
|---------|--------|------|
| ``ballbeam-compare`` | :mod:`.compare` | rank policies on suites: the leaderboard, paired tests, figures |
| ``ballbeam-leaderboard`` | :mod:`.leaderboard` | one leaderboard from several comparison runs |
| ``ballbeam-sweep`` | :mod:`.sweep` | a robustness sweep over balls, impulses, starts, setpoints |
| ``ballbeam-tune`` | :mod:`.tune` | tune a controller on Optuna with a budget of env-seconds |
| ``ballbeam-report`` | :mod:`.report` | the reproduction report of the paper's statements |
| ``ballbeam-benchmark`` | :mod:`.benchmark` | the speed benchmark |
| ``ballbeam-train`` | :mod:`ballbeam_gym.agents.train` | train an agent family |

``python -m ballbeam_gym.lab COMMAND ...`` runs the same. Like the rest of the evaluation layer,
these modules find policies through the registry only; ``scripts/*.py`` in the repository are
wrappers around them.
"""

#: The commands by name: their module's path.
COMMANDS = {
    "compare": "ballbeam_gym.lab.commands.compare",
    "leaderboard": "ballbeam_gym.lab.commands.leaderboard",
    "sweep": "ballbeam_gym.lab.commands.sweep",
    "tune": "ballbeam_gym.lab.commands.tune",
    "report": "ballbeam_gym.lab.commands.report",
    "benchmark": "ballbeam_gym.lab.commands.benchmark",
    "train": "ballbeam_gym.agents.train",
}
