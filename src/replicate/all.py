"""``python -m replicate.all [key=value ...]``: regenerate every figure and table."""

from replicate.cli import main_all

if __name__ == "__main__":
    main_all()
