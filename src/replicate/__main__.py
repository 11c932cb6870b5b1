"""``python -m replicate +exp=NAME [key=value ...]``: run one experiment."""

import importlib
import os
import signal
import sys


def _before_anything_ran(signum, frame):  # Ctrl-C or SIGTERM while the libraries import
    print("interrupted before anything started; nothing was written", file=sys.stderr)
    os._exit(128 + signum)


def launch(module: str, function: str) -> None:
    """Import ``module`` and call its ``function``: a command line whose imports (numpy, Hydra:
    a second or more) a Ctrl-C or SIGTERM ends with one line, as the command line does after."""
    signal.signal(signal.SIGINT, _before_anything_ran)
    signal.signal(signal.SIGTERM, _before_anything_ran)
    main = getattr(importlib.import_module(module), function)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # the command line handles them from here
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    main()


if __name__ == "__main__":
    launch("replicate.cli", "main")
