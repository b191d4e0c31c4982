"""Rank-0 logging: a JSON-lines log and an optional progress bar."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


class JsonlLogger:
    """Append one JSON object per line (rank 0 only); flushed so a crash loses nothing logged."""

    def __init__(self, path: str | Path, enabled: bool = True) -> None:
        self.path = Path(path)
        self.enabled = enabled
        if enabled:
            self.path.parent.mkdir(parents=True, exist_ok=True)

    def log(self, **record: Any) -> None:
        """Write ``record`` (numbers and strings)."""
        if not self.enabled:
            return
        with self.path.open("a") as f:
            f.write(json.dumps(record, sort_keys=True) + "\n")

    def read(self) -> list[dict[str, Any]]:
        """Every record logged so far."""
        if not self.path.exists():
            return []
        return [json.loads(line) for line in self.path.read_text().splitlines() if line.strip()]


def progress_bar(total: int, initial: int, enabled: bool, desc: str):
    """A tqdm bar on rank 0 when tqdm is installed (the [examples] extra), else None."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, desc=desc, unit="step")


def progress_over(items, enabled: bool, desc: str, unit: str = "image"):
    """``items`` under a tqdm bar when wanted and tqdm is installed (the [examples] extra)."""
    if not enabled:
        return items
    try:
        from tqdm import tqdm
    except ImportError:
        return items
    return tqdm(items, desc=desc, unit=unit)
