"""The reproduction report: ``report.md``, ``report.html`` and ``results.json`` in one folder."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

from chuteflow.reproduction.base import CaseResult


def _atomic_write(path: Path, text: str) -> None:
    from chuteflow.io.safety import check_target, write_atomic

    check_target(path, overwrite=True, what="report file", directory=False)
    write_atomic(path, text)  # a report is read like its PNGs: the umask's permissions


#: words of the measured values' keys, spelled out for a reader
_WORDS = {"corr": "correlation", "len": "length", "lv": "2-D spectrum", "cv": "CV", "n": "number of",
          "deg": "(deg)", "y": "along y", "x": "along x", "lam": "Lambda", "dist": "distance",
          "frac": "fraction", "std": "std. dev."}


def readable(key: str) -> str:
    """A measured value's key for a reader: ``corr_len_y`` -> "correlation length along y"."""
    words = [_WORDS.get(w, w) for w in str(key).split("_")]
    return " ".join(words)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return "; ".join(f"{readable(k)} {_fmt(x)}" for k, x in v.items())
    return str(v)


def _json_safe(v):
    import numpy as np

    if isinstance(v, (np.generic,)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    if isinstance(v, float) and v != v:
        return None
    return v


def write_report(results: list[CaseResult], out: Path, *, command: str, elapsed_s: float, fast: bool) -> dict[str, Path]:
    from chuteflow import __version__

    out = Path(out)
    claims = [c.to_dict() for r in results for c in r.claims]
    held = sum(1 for c in claims if c["holds"])
    header = (f"chuteflow {__version__} on {platform.node() or 'this machine'} "
              f"({os.cpu_count()} cores), {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    md = ["# chuteflow reproduction of the paper's case studies", "",
          f"{header}. Command: `{command}`. Total time {elapsed_s:.1f} s"
          + (" (fast, CI-sized runs)." if fast else "."), "",
          f"**{held} of {len(claims)} claims hold.** Each `holds` is computed from the measured value; "
          "see `docs/reproduction.md` for calibration choices and differences from the paper.", ""]
    md += ["| figure | claim | paper | measured | holds |", "|---|---|---|---|---|"]
    for c in claims:
        cells = [c["figure"], c["claim"], str(c["paper"]), _fmt(c["measured"])]
        md.append("| " + " | ".join(x.replace("|", "\\|") for x in cells) + f" | {'yes' if c['holds'] else '**no**'} |")
    md.append("")
    for r in results:
        md += [f"## Fig. {r.figure}: {r.title}", "", f"Run time {r.elapsed_s:.1f} s.", ""]
        if r.notes:
            md += [r.notes, ""]
        for c in r.claims:
            md.append(f"- {'holds' if c.holds else 'does NOT hold'}: {c.claim} (paper: {c.paper}; measured: {_fmt(c.measured)})"
                      + (f" -- {c.detail}" if c.detail else ""))
        md.append("")
        for caption, img in r.images.items():
            rel = os.path.relpath(Path(img), out)
            md += [f"![{caption}]({rel})", f"*{caption}*", ""]
    from markdown_it import MarkdownIt

    # the HTML is the Markdown rendered (tables, emphasis, images): it carries the same text
    page = MarkdownIt("commonmark", {"html": False}).enable("table").render("\n".join(md) + "\n")
    page = page.replace("<td>**no**</td>", "<td class='no'>no</td>").replace("<td><strong>no</strong></td>", "<td class='no'>no</td>")
    body = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>chuteflow reproduction</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
            "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:4px 8px;vertical-align:top}"
            ".no{color:#b00;font-weight:bold}img{max-width:100%;border:1px solid #eee}</style></head><body>",
            page, "</body></html>"]
    paths = {"report.md": out / "report.md", "report.html": out / "report.html", "results.json": out / "results.json"}
    _atomic_write(paths["results.json"], json.dumps(_json_safe(claims), indent=2) + "\n")
    _atomic_write(paths["report.md"], "\n".join(md) + "\n")
    _atomic_write(paths["report.html"], "\n".join(body) + "\n")
    return paths
