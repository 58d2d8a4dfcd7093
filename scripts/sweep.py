"""``ballbeam-sweep`` from a checkout: see :mod:`ballbeam_gym.lab.commands.sweep`."""

from ballbeam_gym.lab.commands.sweep import main

if __name__ == "__main__":
    raise SystemExit(main())
