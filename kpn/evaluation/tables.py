"""Markdown tables of restoration results (the paper's Table 1/3 columns)."""

from __future__ import annotations

TABLE_HEADER = "| method | SSIM | PSNR (dB) | ms / 1238×374 image |\n|---|---:|---:|---:|"


def format_table(rows: list[dict[str, object]]) -> str:
    """A markdown table: method | SSIM | PSNR | [streaks | rest] | [clean PSNR] | ms.

    ``–`` where a row has no value. The clean column appears when any row has ``clean_psnr``:
    what the restorer does to clean input, which a restorer in front of a depth network must
    leave alone; the streak columns when any row has ``psnr_streaks`` (see `quality`).
    """
    columns = [("SSIM", "ssim", 3), ("PSNR (dB)", "psnr", 2)]
    if any("psnr_streaks" in row for row in rows):
        columns += [("on streaks (dB)", "psnr_streaks", 2), ("elsewhere (dB)", "psnr_rest", 2)]
    if any("clean_psnr" in row for row in rows):
        columns.append(("clean → restored PSNR (dB)", "clean_psnr", 2))
    columns.append(("ms / 1238×374 image", "ms", 1))
    lines = [
        "| method | " + " | ".join(title for title, _, _ in columns) + " |",
        "|---|" + "---:|" * len(columns),
    ]
    for row in rows:
        cells = [str(row["method"])] + [_number(row.get(key), n) for _, key, n in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _number(value: object, digits: int) -> str:
    return f"{value:.{digits}f}" if isinstance(value, float) else "–"
