"""`fbperl serve`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "serve", "interactive playground", 12)
