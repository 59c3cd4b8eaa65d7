"""What fbperl's single environments share: ``with env:`` closes it, and a repr naming what it is."""

from __future__ import annotations


class SingleEnv:
    """Mixin for an environment with ``domain``, ``task``, ``seed`` and ``close()``."""

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.domain!r}, {self.task!r}, seed={self.seed})"
