"""REPORT.md and index.html: every table and figure of a report on one page, from one list of blocks."""

from __future__ import annotations

import html
import os
from dataclasses import dataclass
from pathlib import Path

from fbperl.report.render import Table, to_markdown


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2  # 2 is "##"


@dataclass(frozen=True)
class Paragraph:
    text: str  # may use **bold** and `code`, rendered in both formats


@dataclass(frozen=True)
class Bullets:
    items: list[str]


@dataclass(frozen=True)
class TableBlock:
    table: Table
    level: int = 4  # of the heading the table gets


@dataclass(frozen=True)
class Figure:
    png: Path
    caption: str
    pdf: Path | None = None


Block = Heading | Paragraph | Bullets | TableBlock | Figure


def write_page(blocks: list[Block], out_dir: Path, title: str) -> list[Path]:
    """Write REPORT.md and index.html (image paths relative to ``out_dir``)."""
    md_path, html_path = out_dir / "REPORT.md", out_dir / "index.html"
    md_path.write_text(to_markdown_page(blocks, out_dir, title), encoding="utf-8")
    html_path.write_text(to_html_page(blocks, out_dir, title), encoding="utf-8")
    return [md_path, html_path]


def to_markdown_page(blocks: list[Block], root: Path, title: str) -> str:
    out = [f"# {title}", ""]
    for block in blocks:
        if isinstance(block, Heading):
            out += [f"{'#' * block.level} {block.text}", ""]
        elif isinstance(block, Paragraph):
            out += [block.text, ""]
        elif isinstance(block, Bullets):
            out += [f"- {item}" for item in block.items] + [""]
        elif isinstance(block, TableBlock):
            out += [to_markdown(block.table, heading_level=block.level)]
        elif isinstance(block, Figure):
            pdf = f" ([PDF]({_rel(block.pdf, root)}))" if block.pdf else ""
            out += [f"![{block.caption}]({_rel(block.png, root)})", "", f"*{block.caption}*{pdf}", ""]
    return "\n".join(out).rstrip() + "\n"


def to_html_page(blocks: list[Block], root: Path, title: str) -> str:
    body = [f"<h1>{html.escape(title)}</h1>"]
    for block in blocks:
        if isinstance(block, Heading):
            anchor = _anchor(block.text)
            body.append(f'<h{block.level} id="{anchor}">{html.escape(block.text)}</h{block.level}>')
        elif isinstance(block, Paragraph):
            body.append(f"<p>{_inline(block.text)}</p>")
        elif isinstance(block, Bullets):
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in block.items) + "</ul>")
        elif isinstance(block, TableBlock):
            body.append(_html_table(block.table, block.level))
        elif isinstance(block, Figure):
            pdf = f' (<a href="{html.escape(_rel(block.pdf, root))}">PDF</a>)' if block.pdf else ""
            body.append(
                f'<figure><img src="{html.escape(_rel(block.png, root))}" alt="{html.escape(block.caption)}">'
                f"<figcaption>{html.escape(block.caption)}{pdf}</figcaption></figure>"
            )
    return HTML_TEMPLATE.format(title=html.escape(title), body="\n".join(body))


def _html_table(table: Table, level: int) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in table.columns)
    rows = []
    for r, row in enumerate(table.rows):
        cells = []
        for i, cell in enumerate(row):
            text = html.escape(cell)
            cells.append(f"<td><strong>{text}</strong></td>" if (r, i) in table.bold and cell else f"<td>{text}</td>")
        css = ' class="block"' if r in table.rule_before and r > 0 else ""
        rows.append(f"<tr{css}>{''.join(cells)}</tr>")
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in table.notes)
    return (
        f"<h{level}>{html.escape(table.title)}</h{level}>"
        f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
        + (f'<ul class="notes">{notes}</ul>' if notes else "")
    )


def _inline(text: str) -> str:
    """The two Markdown inline forms the report uses: **bold** and `code`."""
    parts = html.escape(text).split("**")
    text = "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))
    parts = text.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _anchor(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-")


def _rel(path: Path | None, root: Path) -> str:
    return Path(os.path.relpath(path, root)).as_posix() if path else ""


HTML_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }}
th, td {{ border-bottom: 1px solid #ddd; padding: 0.25em 0.6em; text-align: right; }}
th:nth-child(-n+2), td:nth-child(-n+2) {{ text-align: left; }}
thead th {{ border-bottom: 2px solid #444; }}
tr.block td {{ border-top: 1px solid #444; }}
ul.notes {{ font-size: 0.85em; color: #555; }}
figure {{ margin: 1em 0; }}
figure img {{ max-width: 100%; }}
figcaption {{ font-size: 0.9em; color: #555; }}
code {{ background: #f3f3f3; padding: 0 0.2em; }}
</style>
</head>
<body>
{body}
</body>
</html>
"""
