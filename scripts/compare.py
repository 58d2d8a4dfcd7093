"""``ballbeam-compare`` from a checkout: see :mod:`ballbeam_gym.lab.commands.compare`."""

from ballbeam_gym.lab.commands.compare import main

if __name__ == "__main__":
    raise SystemExit(main())
