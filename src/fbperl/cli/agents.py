"""`fbperl agents`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "agents", "list agents", 7)
