"""``python -m replicate.all [key=value ...]``: regenerate every figure and table."""

from replicate.__main__ import launch

if __name__ == "__main__":
    launch("replicate.main_job", "main_all")
