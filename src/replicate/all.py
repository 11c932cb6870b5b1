"""``python -m replicate.all [key=value ...]``: regenerate every figure and table."""

import os
import signal
import sys


def _before_anything_ran(signum, frame):  # Ctrl-C or SIGTERM while the libraries import
    print("interrupted before any experiment started; nothing was written", file=sys.stderr)
    os._exit(128 + signum)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, _before_anything_ran)
    signal.signal(signal.SIGTERM, _before_anything_ran)

from replicate.main_job import main_all  # noqa: E402  (after the handlers: its imports take a while)

if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.default_int_handler)  # main_all handles them from here
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    main_all()
