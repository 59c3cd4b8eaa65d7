"""Placeholder for command groups whose issue has not landed: a clear message, exit 2."""

from __future__ import annotations

import argparse

from fbperl.errors import NotImplementedYetError


def add_pending(subparsers, name: str, help: str, issue: int) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(name, help=f"{help} (not implemented yet)")
    parser.add_argument("rest", nargs=argparse.REMAINDER)

    def run(_args):
        raise NotImplementedYetError(f"'fbperl {name}' is not implemented yet (tracked in issue {issue})")

    parser.set_defaults(func=run)
    return parser
