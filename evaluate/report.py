"""``report.html``: the comparison table with its intervals, the verdicts and every figure.

Self-contained and offline: plain HTML and CSS, no script, and every image a file of the same
run folder referenced by a relative path.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

_STYLE = """
body { font-family: sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
th:nth-child(-n+2), td:nth-child(-n+2) { text-align: left; }
figure { display: inline-block; margin: 0.5em; }
img { max-width: 480px; }
"""


def write_report(
    head: list[str],
    rows: list[list[str]],
    verdicts: list[str],
    figures: list[Path],
    folder: Path,
    config: dict[str, Any],
    legend: dict[str, str] | None = None,
) -> Path:
    """Write ``folder/report.html`` from the printed table, the run's figure files and the
    columns' ``legend`` (header → meaning)."""
    e = html.escape
    table = "<tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>\n"
    table += "".join(
        "<tr>" + "".join(f"<td>{e(cell)}</td>" for cell in row) + "</tr>\n" for row in rows
    )
    images = "".join(
        f'<figure><img src="{e(p.name)}" alt="{e(p.stem)}"><figcaption>{e(p.stem)}'
        "</figcaption></figure>\n"
        for p in figures
    )
    status = "" if config.get("complete", True) else "<p><b>Incomplete run</b> (interrupted).</p>"
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>quad-evaluate report</title>
<style>{_STYLE}</style></head><body>
<h1>Controllers × scenarios</h1>
<p><code>{e(str(config.get("command", "")))}</code> — plant {e(str(config.get("plant", "")))}</p>
{status}
<p>Success with its Wilson 95 % interval; other columns are means over the episodes
(bootstrap 95 % intervals in <a href="metrics.json">metrics.json</a>, every episode in
<a href="metrics.csv">metrics.csv</a>).</p>
<table>
{table}</table>
<ul>{"".join(f"<li>{e(v)}</li>" for v in verdicts)}</ul>
<h2>Columns</h2>
<dl>{"".join(f"<dt>{e(k)}</dt><dd>{e(v)}</dd>" for k, v in (legend or {}).items())}</dl>
<h2>Figures</h2>
{images}</body></html>
"""
    path = folder / "report.html"
    path.write_text(page, encoding="utf-8")
    return path
