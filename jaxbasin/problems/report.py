"""The report of a ``jaxbasin reproduce`` run: ``report.md``, a self-contained
``report.html`` (figures embedded as PNG data URIs) and ``reproduce.json`` (the run's record
with every experiment's settings and numbers), from the plain data
``jaxbasin.problems.reproduce.reproduce`` returns.

Both documents are rendered from one list of blocks (``report_blocks``), so they say the
same: a summary table (figure, thesis claim, our number, ground truth, time, command), then
per experiment the thesis's claim, our numbers, each comparison with a ground truth (or why
none exists), the run time, the command that reruns it at full size and its figures.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from jaxbasin.core.jsonio import write_json

REPORT_FILES = ("report.md", "report.html", "reproduce.json")


def _value(v) -> str:
    """A table cell: numbers to 4 significant digits, None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _time(record: dict) -> str:
    cpu = record.get("cpu_seconds")
    return f"{record['seconds']:.1f} s" + ("" if cpu is None else f" / {cpu:.1f} s")


def command_text(command: str) -> str:
    """A command as report text: the shell line in a `code` span and a remark the entry
    appends in parentheses (``jaxbasin reproduce --only x (benchmarks/x.py adds …)``)
    outside it, so that what the span holds can be pasted into a shell."""
    m = re.fullmatch(r"(.*?\S)\s+\((.*)\)", str(command).strip(), flags=re.S)
    if m is None:
        return f"`{command}`"
    return f"`{m.group(1)}` ({m.group(2)})"


def verdict(record: dict) -> str:
    """One line on an experiment's ground truth: how many criteria hold, or why it has none
    (or that it failed)."""
    if record["status"] != "ok":
        return f"FAILED: {record.get('error', '')}"
    judged = [c for c in record["checks"] if c["ok"] is not None]
    met = sum(bool(c["ok"]) for c in judged)
    text = f"{met} of {len(judged)} criteria met" if judged else ""
    if record["checks"] and len(judged) < len(record["checks"]):
        text += ("; " if text else "") + f"{len(record['checks']) - len(judged)} compared only"
    if record.get("no_reference"):
        text += ("; " if text else "") + "part without ground truth (see below)"
    return text or "no ground truth (see below)"


def report_blocks(record: dict) -> list[tuple]:
    """The report as blocks: ("h1"|"h2"|"p", text), ("table", header, rows),
    ("img", path relative to the report, alt), ("ul", items). Text may hold `code` and
    **bold** spans."""
    m = record["machine"]
    size = "quick sizes (--quick)" if record["quick"] else "thesis sizes"
    blocks = [
        ("h1", f"jaxbasin reproduce: the thesis's experiments at {size}"),
        ("p", f"Command: `{record.get('command_line', 'jaxbasin reproduce')}`; started "
              f"{record['started']}; {_time(record)} in all (wall clock / CPU time of "
              f"all threads, compiling included) on {m['cores']} CPU core(s), "
              f"{m['platform']}, jax {m['jax']}, "
              f"jaxbasin {m['jaxbasin']}. Every setting and number is in `reproduce.json`; "
              "each experiment's folder holds its arrays and figures."),
    ]
    if record.get("interrupted"):
        blocks.append(("p", "**Interrupted:** the experiments after the last one listed did "
                            "not run."))
    rows = [[r["figure"], f"{r['title']} ({r['section']})", r.get("headline", "—"),
             verdict(r), _time(r), command_text(r["command"])]
            for r in record["experiments"]]
    blocks.append(("table", ["figure", "experiment (thesis §)", "our number",
                             "ground truth", "time (wall / CPU)", "full-size command"], rows))
    for r in record["experiments"]:
        blocks += _experiment_blocks(r)
    notes = [f"{fig}: {why}" for fig, why in record.get("not_reproduced", [])]
    notes += [f"system `{name}`: registered, but no entry of `jaxbasin reproduce` runs it"
              for name in record.get("uncovered", [])]
    if notes:
        blocks += [("h2", "Not reproduced"), ("ul", notes)]
    return blocks


def _experiment_blocks(r: dict) -> list[tuple]:
    out = [("h2", f"{r['figure']}: {r['title']} (`{r['key']}`)"),
           ("p", f"**Thesis ({r['section']}).** {r['claim']}")]
    if r["status"] != "ok":
        out.append(("p", f"**Failed** after {r['seconds']:.1f} s: `{r.get('error', '')}`"))
        return out
    out.append(("p", f"**Ours.** {r['headline']}"))
    if r["checks"]:
        out.append(("table", ["quantity", "ours", "ground truth", "error", "criterion",
                              "agrees"],
                    [[c["what"], _value(c["ours"]), _value(c["reference"]),
                      _value(c["error"]), c["criterion"] or "—",
                      "—" if c["ok"] is None else _value(c["ok"])] for c in r["checks"]]))
    if r.get("note"):
        out.append(("p", f"**Reading it.** {r['note']}"))
    if r.get("no_reference"):
        out.append(("p", f"**No ground truth.** {r['no_reference']}"))
    quick = f" Quick sizes: {r['quick']}." if r.get("quick") else ""
    out.append(("p", f"**Run time** {_time(r)} (wall clock / CPU, compiling included)."
                     f"{quick} **Rerun at full size:** {command_text(r['command'])}"))
    out += [("img", path, f"{r['figure']}: {Path(path).name}") for path in r["figures"]]
    return out


# ---- renderers ---------------------------------------------------------------------------


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks) -> str:
    lines = []
    for kind, *rest in blocks:
        if kind in ("h1", "h2"):
            lines += [f"{'#' if kind == 'h1' else '##'} {rest[0]}", ""]
        elif kind == "p":
            lines += [rest[0], ""]
        elif kind == "ul":
            lines += [f"- {item}" for item in rest[0]] + [""]
        elif kind == "table":
            header, rows = rest
            lines.append("| " + " | ".join(map(_md_cell, header)) + " |")
            lines.append("|" + "---|" * len(header))
            lines += ["| " + " | ".join(map(_md_cell, row)) + " |" for row in rows]
            lines.append("")
        elif kind == "img":
            lines += [f"![{rest[1]}]({rest[0]})", ""]
    return "\n".join(lines)


def _inline(text: str) -> str:
    """Escaped HTML of ``text`` with `code` and **bold** spans."""
    out = html.escape(str(text), quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", out)


_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
          "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
          "td,th{border:1px solid #bbb;padding:3px 6px;vertical-align:top}"
          "th{background:#eee}code{background:#f4f4f4}img{max-width:100%;margin:.5em 0}")


def to_html(blocks, root) -> str:
    """A self-contained HTML page: images read from ``root`` / path and embedded as
    ``data:image/png;base64`` URIs."""
    body = []
    for kind, *rest in blocks:
        if kind in ("h1", "h2", "p"):
            body.append(f"<{kind}>{_inline(rest[0])}</{kind}>")
        elif kind == "ul":
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in rest[0]) + "</ul>")
        elif kind == "table":
            header, rows = rest
            head = "".join(f"<th>{_inline(h)}</th>" for h in header)
            cells = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>"
                            for row in rows)
            body.append(f"<table><tr>{head}</tr>{cells}</table>")
        elif kind == "img":
            data = base64.b64encode((Path(root) / rest[0]).read_bytes()).decode("ascii")
            body.append(f'<img alt="{html.escape(rest[1])}" '
                        f'src="data:image/png;base64,{data}">')
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>jaxbasin reproduce"
            f"</title><style>{_STYLE}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")


def write_report(record: dict, out) -> list[str]:
    """Write ``reproduce.json``, ``report.md`` and ``report.html`` into ``out``; returns
    their paths."""
    out = Path(out)
    blocks = report_blocks(record)
    write_json(out / "reproduce.json", record)
    (out / "report.md").write_text(to_markdown(blocks))
    (out / "report.html").write_text(to_html(blocks, out))
    return [str(out / name) for name in REPORT_FILES]


__all__ = ["REPORT_FILES", "command_text", "report_blocks", "to_html", "to_markdown", "verdict",
           "write_report"]
