"""``python -m replicate +exp=NAME [key=value ...]``: run one experiment."""

from replicate.cli import main

if __name__ == "__main__":
    main()
