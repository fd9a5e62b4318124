"""The ``dem`` command line: a thin layer over functions a user can also call.

dem verify collision --speed V [--no-clip] [--tangential VT] [--json]
dem verify table [--json]      every verification scene against its reference
"""

import argparse
import json
import math
import sys

from . import __version__, verify
from .contact import ContactLaw
from .simulation import DEMError


class BadInput(ValueError):
    """A bad argument or input file: ``main`` prints ``dem: <message>`` and exits with 2."""


def _fail(message: str) -> int:
    """Print ``dem: <message>`` (one line) on stderr; the exit status of bad input, 2."""
    print(f"dem: {message}", file=sys.stderr)
    return 2


def finite_float(text: str) -> float:
    """argparse type: a finite real number (no nan, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite real number > 0."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    """Usage errors become :class:`BadInput` (one line, exit 2) instead of usage + exit."""

    def error(self, message: str):
        command = self.prog.removeprefix("dem").strip()  # "verify collision", or ""
        raise BadInput(f"{command}: {message}" if command else message)


def _collision(args) -> int:
    law = ContactLaw(clip_attractive=not args.no_clip)
    result = verify.collision(args.speed, law, tangential_speed=args.tangential)
    if args.json:
        print(
            json.dumps(
                {**result.as_dict(), "contact_law": law.as_dict(), "dt": verify.PAPER_TIME_STEP}
            )
        )
        return 0
    reference = verify.collision_ode(args.speed, law, tangential_speed=args.tangential)
    print(
        f"two-disk collision at impact speed {args.speed:g} (clip_attractive={law.clip_attractive})"
    )
    print(f"{'quantity':20s} {'engine':>14s} {'ODE (DOP853)':>14s} {'rel. diff':>10s}")
    for name in ("restitution", "contact_duration", "max_overlap", "tangential_impulse"):
        ours, theirs = getattr(result, name), getattr(reference, name)
        if ours is None or theirs is None:
            print(f"{name:20s} {ours!s:>14s} {theirs!s:>14s}")
            continue
        diff = abs(ours - theirs) / abs(theirs) if theirs else abs(ours)
        print(f"{name:20s} {ours:14.8g} {theirs:14.8g} {diff:10.1e}")
    if result.contact_duration is None:
        print(
            f"(never separated within {verify.SEPARATION_WINDOW:g} tau: restitution reported as 0)"
        )
    return 0


def _table(args) -> int:
    rows = verify.verification_table()
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{'scene':44s} {'engine':>13s} {'reference':>13s} {'rel. diff':>10s}")
    for row in rows:
        diff = row["relative_difference"]
        print(
            f"{row['scene']:44s} {row['engine']:13.7g} {row['reference']:13.7g} "
            f"{diff:10.1e}" + (f"  {row['note']}" if row.get("note") else "")
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dem", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"dem {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    verify_parser = commands.add_parser("verify", help="verification scenes")
    scenes = verify_parser.add_subparsers(dest="scene", required=True)
    collision = scenes.add_parser("collision", help="two-disk head-on collision vs an ODE")
    collision.add_argument(
        "--speed", type=positive_float, required=True, help="impact speed, sqrt(g d)"
    )
    collision.add_argument("--tangential", type=finite_float, default=0.0, help="tangential speed")
    collision.add_argument("--no-clip", action="store_true", help="keep attractive F_n")
    collision.add_argument("--json", action="store_true", help="one JSON object")
    collision.set_defaults(handler=_collision)
    table = scenes.add_parser("table", help="all verification scenes and their references")
    table.add_argument("--json", action="store_true")
    table.set_defaults(handler=_table)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Bad input (a usage error, :class:`BadInput`, a library ``ValueError`` naming its
    parameter) exits with 2, a run that left the trustworthy range (:class:`DEMError`) with
    1; each with one line ``dem: <message>`` on stderr, no traceback."""
    try:
        args = build_parser().parse_args(argv)
        return args.handler(args)
    except (BadInput, ValueError, TypeError) as error:
        return _fail(str(error))
    except DEMError as error:
        _fail(str(error))
        return 1


if __name__ == "__main__":
    sys.exit(main())
