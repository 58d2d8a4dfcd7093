"""``ballbeam-report`` from a checkout: see :mod:`ballbeam_gym.lab.commands.report`."""

from ballbeam_gym.lab.commands.report import main

if __name__ == "__main__":
    raise SystemExit(main())
