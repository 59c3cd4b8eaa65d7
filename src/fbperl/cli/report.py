"""`fbperl report`."""

from fbperl.cli._pending import add_pending


def register(subparsers) -> None:
    add_pending(subparsers, "report", "tables and plots from runs", 6)
