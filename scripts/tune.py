"""``ballbeam-tune`` from a checkout: see :mod:`ballbeam_gym.lab.commands.tune`."""

from ballbeam_gym.lab.commands.tune import main

if __name__ == "__main__":
    raise SystemExit(main())
