"""`fbperl train`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "train", "train an agent", 5)
