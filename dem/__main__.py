"""The ``dem`` command (console script) and ``python -m dem``: :func:`dem.cli.main`, imported
inside a Ctrl-C guard. Loading scipy and numba takes seconds on a busy machine; a Ctrl-C then
is one line and exit status 130, as everywhere else in the command, not an import traceback."""

import sys


def main(argv: list[str] | None = None) -> int:
    try:
        from .cli import main as command
    except KeyboardInterrupt:
        print("dem: interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    return command(argv)


if __name__ == "__main__":
    sys.exit(main())
