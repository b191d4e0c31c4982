"""Folder-to-folder tools' one safety rule: never write into the source tree.

``rainaug synth`` and ``kpn derain`` read every image under SRC and write under DST; both check
their folders here first, with symlinks resolved, so that no run can change a byte under SRC.
"""

from __future__ import annotations

from pathlib import Path


def check_folders(src: str | Path, dst: str | Path) -> tuple[Path, Path]:
    """The resolved ``(src, dst)`` of a folder tool, or a ``ValueError`` naming the problem.

    SRC must be a folder; DST must not be a file, SRC itself, inside SRC, or hold SRC (with
    SRC inside DST, an output path could name a source image).

    Example:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> check_folders(root, root / "out")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        ValueError: DST: must not be SRC or lie inside it (...)
    """
    source, target = Path(src).resolve(), Path(dst).resolve()
    if not source.is_dir():
        raise ValueError(f"SRC: expected a folder, got {str(src)!r}")
    if target.exists() and not target.is_dir():
        raise ValueError(f"DST: expected a folder (new or existing), got the file {str(dst)!r}")
    if target == source or source in target.parents:
        raise ValueError(f"DST: must not be SRC or lie inside it ({str(dst)!r} in {str(src)!r})")
    if target in source.parents:
        raise ValueError(f"DST: must not hold SRC ({str(src)!r} lies inside {str(dst)!r})")
    return source, target
