"""Output paths checked before anything runs: a flight of minutes must not end in a traceback
because its ``--trajectory`` folder does not exist.

``check_output(path, option, suffixes)`` raises ``InvalidInputError`` naming the option, the
path, what is wrong and what to do; it creates nothing.
"""

from __future__ import annotations

import os
from pathlib import Path

from uautopilot.errors import InvalidInputError


def check_output(path: str | Path, option: str, suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` as a file this process can create or overwrite, with one of ``suffixes``
    (any suffix if empty); returns it as a Path."""
    p = Path(path)
    if suffixes and p.suffix not in suffixes:  # as the writers test it: case matters
        raise InvalidInputError(f"{option} {path}: give a file ending in {' or '.join(suffixes)}")
    if p.is_dir():
        raise InvalidInputError(f"{option} {path}: is a folder; give a file name in it")
    folder = p.parent
    if not folder.is_dir():
        raise InvalidInputError(
            f"{option} {path}: the folder {folder} does not exist; create it or give another path"
        )
    if p.exists() and not os.access(p, os.W_OK):
        raise InvalidInputError(f"{option} {path}: the file exists and cannot be overwritten")
    if not p.exists() and not os.access(folder, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{option} {path}: cannot write in the folder {folder}")
    return p
