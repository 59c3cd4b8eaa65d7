"""`fbperl demo`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "demo", "run the embedded demo", 5)
