"""Progress bars for the long data commands (tqdm on stderr)."""

from __future__ import annotations


def progress_bar(iterable=None, progress: bool | None = None, **kwargs):
    """A tqdm bar; ``progress`` None shows it only on a terminal, True/False force it on/off."""
    from tqdm import tqdm

    return tqdm(iterable, disable=None if progress is None else not progress, dynamic_ncols=True, **kwargs)
