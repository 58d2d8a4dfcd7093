"""``ballbeam-benchmark`` from a checkout: see :mod:`ballbeam_gym.lab.commands.benchmark`."""

from ballbeam_gym.lab.commands.benchmark import main

if __name__ == "__main__":
    raise SystemExit(main())
