"""The real ExoRL sample the tests import and replay: shipped in ``tests/data/exorl-sample``.

``FBPERL_EXORL_SAMPLE=/path/to/exorl-sample`` points the tests at another copy of the same
layout (``DOMAIN/random/buffer/*.npz``). A missing sample fails the tests that need it instead of
skipping them, so a fresh clone either runs them or says why it cannot.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

SHIPPED = Path(__file__).resolve().parent / "exorl-sample"
CHECKSUMS = "SHA256SUMS"


def exorl_sample_root() -> Path:
    override = os.environ.get("FBPERL_EXORL_SAMPLE")
    return Path(override) if override else SHIPPED


def sample_checksums(root: Path) -> dict[str, str]:
    """{relative file: sha256} as listed in ``root/SHA256SUMS``."""
    pairs = (line.split(maxsplit=1) for line in (root / CHECKSUMS).read_text().splitlines() if line.strip())
    return {name.strip(): digest for digest, name in pairs}


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
