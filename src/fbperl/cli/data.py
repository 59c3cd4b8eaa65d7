"""`fbperl data`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "data", "collect, import, relabel and inspect datasets", 4)
