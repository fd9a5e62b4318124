"""The ``dem`` command line: a thin layer over functions a user can also call."""

import argparse

from . import __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dem", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dem {__version__}")
    return parser


def main(argv: list[str] | None = None) -> int:
    build_parser().parse_args(argv)
    return 0
