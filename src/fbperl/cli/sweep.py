"""`fbperl sweep`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "sweep", "run grids of experiments", 9)
