"""Shared command-line handling of the examples: where the figure goes."""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")


def output_directory(description: str) -> Path:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for the PNG")
    directory = parser.parse_args().out
    directory.mkdir(parents=True, exist_ok=True)
    return directory
