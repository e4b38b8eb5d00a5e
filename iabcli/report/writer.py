"""Self-contained reports: one folder with ``index.html`` (figures embedded), ``report.md``,
``metrics.json`` and the PNG figures.

A report folder is written only where that destroys nothing the tool did not write:

- a new folder, or an existing empty one: the whole report is written into a temporary sibling
  and renamed into place, so it appears whole or not at all;
- a report folder ``iab`` wrote before, recognised by its marker file :data:`MARKER` (a JSON
  stamp listing the files it wrote): each file is replaced atomically, files of the old report
  that the new one lacks are removed, and nothing else in the folder is touched;
- any other folder: refused (exit 2) unless ``force``, which writes the report's files into it
  the same way, again touching no other file;
- a file (or a FIFO, a device ...) where the folder should be: always refused.
"""

from __future__ import annotations

import base64
import contextlib
import datetime as _dt
import html
import json
import os
import shutil
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..fileio import atomic_write_bytes

__all__ = [
    "MARKER",
    "Figure",
    "Report",
    "Section",
    "Table",
    "check_report_dir",
    "is_report_dir",
    "render_html",
    "render_markdown",
    "write_report",
]

#: Marker file in every report folder ``iab`` writes: ``{"tool": "iab", "files": [...], ...}``.
MARKER = ".iab-report"
_MARKER_MAX_BYTES = 1 << 20


@dataclass(frozen=True)
class Figure:
    """A rendered figure: file name (``layout-3d.png``), PNG bytes and a caption."""

    name: str
    png: bytes
    caption: str


@dataclass(frozen=True)
class Table:
    """A table: header cells and rows of already formatted cells."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """A report section: heading, paragraphs (plain text), tables and figures, in that order."""

    heading: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()


@dataclass(frozen=True)
class Report:
    title: str
    subtitle: str
    sections: tuple[Section, ...]
    metrics_json: str = "{}"
    extra_files: dict[str, bytes] = field(default_factory=dict)


_CSS = """
body { font-family: -apple-system, Segoe UI, Helvetica, Arial, sans-serif; max-width: 1100px;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { border-bottom: 2px solid #446; padding-bottom: .2em; }
h2 { margin-top: 1.8em; color: #334; }
table { border-collapse: collapse; margin: .8em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: .25em .6em; text-align: left; }
th { background: #eef; }
figure { margin: 1em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
.subtitle { color: #555; }
"""


def _md_table(t: Table) -> list[str]:
    lines = ["| " + " | ".join(t.header) + " |", "|" + "---|" * len(t.header)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in t.rows]
    if t.caption:
        lines += ["", f"*{t.caption}*"]
    return lines


def render_markdown(report: Report) -> str:
    out = [f"# {report.title}", "", report.subtitle, ""]
    for s in report.sections:
        out += [f"## {s.heading}", ""]
        for p in s.paragraphs:
            out += [p, ""]
        for t in s.tables:
            out += [*_md_table(t), ""]
        for f in s.figures:
            out += [f"![{f.caption}]({f.name})", "", f"*{f.caption}*", ""]
    return "\n".join(out)


def render_html(report: Report) -> str:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{e(report.title)}</h1>",
        f'<p class="subtitle">{e(report.subtitle)}</p>',
    ]
    for s in report.sections:
        out.append(f"<h2>{e(s.heading)}</h2>")
        for p in s.paragraphs:
            out.append(f"<p>{e(p)}</p>")
        for t in s.tables:
            out.append(
                "<table><thead><tr>"
                + "".join(f"<th>{e(h)}</th>" for h in t.header)
                + "</tr></thead><tbody>"
            )
            for row in t.rows:
                out.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>")
            out.append("</tbody></table>")
            if t.caption:
                out.append(f"<p><em>{e(t.caption)}</em></p>")
        for f in s.figures:
            data = base64.b64encode(f.png).decode("ascii")
            out.append(
                f'<figure><img alt="{e(f.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{e(f.caption)}</figcaption></figure>"
            )
    out.append("</body></html>")
    return "\n".join(out)


def _marker(path: Path) -> dict[str, Any] | None:
    """The JSON stamp of a report folder ``iab`` wrote, or ``None``."""
    from ..layout.textfile import describe_non_regular

    marker = path / MARKER
    try:
        st = marker.lstat()
        if describe_non_regular(st.st_mode) is not None or st.st_size > _MARKER_MAX_BYTES:
            return None
        stamp = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # deeply nested JSON: not a stamp we wrote
        return None
    if not isinstance(stamp, dict) or stamp.get("tool") != "iab":
        return None
    return stamp


def is_report_dir(path: str | os.PathLike[str]) -> bool:
    """True if ``path`` is a folder holding the marker of a report ``iab`` wrote."""
    return Path(path).is_dir() and _marker(Path(path)) is not None


def check_report_dir(out_dir: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Refuse an output folder a report may not be written to (see the module docstring).

    Commands call this before their computation, so a refusal comes before any work.

    Raises
    ------
    InputError
        A file or other non-folder is in the way, or the folder holds files and is not a report
        ``iab`` wrote (and ``force`` is false).
    """
    from ..layout.textfile import describe_non_regular

    out_dir = Path(out_dir)
    try:
        st = out_dir.stat()
    except FileNotFoundError:
        return out_dir
    except OSError as exc:
        raise InputError(
            f"cannot use as a report folder ({exc.strerror})", file=str(out_dir)
        ) from None
    kind = describe_non_regular(st.st_mode)
    if kind != "a folder":
        what = "a file" if kind is None else kind
        raise InputError(
            f"is {what}, not a folder (expected a report folder to create; choose another path)",
            file=str(out_dir),
        )
    if force or _marker(out_dir) is not None:
        return out_dir
    try:
        empty = not any(out_dir.iterdir())
    except OSError as exc:
        raise InputError(f"cannot list the folder ({exc.strerror})", file=str(out_dir)) from None
    if not empty:
        raise InputError(
            f"folder exists and is not a report iab wrote (no {MARKER} marker); choose a new or "
            f"empty folder, or pass --force to add the report's files to it",
            file=str(out_dir),
        )
    return out_dir


def _report_files(report: Report) -> dict[str, bytes]:
    files: dict[str, bytes] = {
        "index.html": render_html(report).encode("utf-8"),
        "report.md": render_markdown(report).encode("utf-8"),
        "metrics.json": report.metrics_json.encode("utf-8"),
        **report.extra_files,
    }
    for s in report.sections:
        for f in s.figures:
            files[f.name] = f.png
    for name in files:
        parts = Path(name).parts
        if Path(name).is_absolute() or ".." in parts or not parts or name == MARKER:
            raise ValueError(f"report file name {name!r} must be a relative path inside the report")
    return files


def _stamp(files: dict[str, bytes]) -> bytes:
    from .. import __version__

    stamp = {
        "tool": "iab",
        "version": __version__,
        "written_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "files": sorted(files),
    }
    return (json.dumps(stamp, indent=2) + "\n").encode("utf-8")


def _write_new(files: dict[str, bytes], out_dir: Path) -> bool:
    """Write into a temporary sibling and rename it into place; False if the folder filled up."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        os.chmod(tmp, 0o755)
        for name, data in files.items():
            path = tmp / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        (tmp / MARKER).write_bytes(_stamp(files))
        try:
            # renaming onto an existing folder succeeds only if it is (still) empty
            os.rename(tmp, out_dir)
        except OSError:
            if out_dir.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
                return False
            raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return True


def _check_target(out_dir: Path, name: str) -> None:
    """Refuse a report file's place when something other than a file (or nothing) is there.

    A symbolic link is refused too: writing through it would replace a file outside the report
    folder, and replacing it would delete a link iab did not make. A folder on the way to the
    file (``layouts/``) must be a real folder of the report.
    """
    from ..layout.textfile import describe_non_regular

    target = out_dir / name
    for part in [*reversed(target.relative_to(out_dir).parents[:-1]), Path(name)]:
        path = out_dir / part
        try:
            st = path.lstat()
        except FileNotFoundError:
            return
        except OSError as exc:
            raise InputError(f"cannot use this path ({exc.strerror})", file=str(path)) from None
        leaf = path == target
        if stat.S_ISLNK(st.st_mode):
            raise InputError(
                f"is a symbolic link where the report writes {name} (expected a file or "
                f"nothing; remove the link or choose another folder)",
                file=str(path),
            )
        if leaf and not stat.S_ISREG(st.st_mode):
            raise InputError(
                f"is {describe_non_regular(st.st_mode)} where the report writes {name} "
                f"(expected a file or nothing)",
                file=str(path),
            )
        if not leaf and not stat.S_ISDIR(st.st_mode):
            raise InputError(
                f"is not a folder where the report writes {name} (expected a folder or nothing)",
                file=str(path),
            )


def _write_into(files: dict[str, bytes], out_dir: Path) -> None:
    """Replace the report's own files one by one, each atomically; leave every other file."""
    old = _marker(out_dir) or {}
    old_files = old.get("files", [])
    for name in files:  # every target checked before the first is written: all or nothing
        _check_target(out_dir, name)
    for name, data in files.items():
        atomic_write_bytes(out_dir / name, data)
    for name in old_files if isinstance(old_files, list) else []:
        if not isinstance(name, str) or name in files:
            continue
        parts = Path(name).parts
        if Path(name).is_absolute() or ".." in parts or not parts:
            continue
        with contextlib.suppress(FileNotFoundError, IsADirectoryError, NotADirectoryError):
            (out_dir / name).unlink()  # a file the previous report wrote, listed in its stamp
    atomic_write_bytes(out_dir / MARKER, _stamp(files))


def write_report(report: Report, out_dir: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write the report folder; returns its path.

    Parameters
    ----------
    report
        What to write.
    out_dir
        The folder: new, empty, or a report folder ``iab`` wrote before.
    force
        Also write into a folder that is not an ``iab`` report (only the report's files are
        added or replaced there; nothing else is removed).

    Raises
    ------
    InputError
        As :func:`check_report_dir`.
    """
    out_dir = check_report_dir(out_dir, force=force)
    files = _report_files(report)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    if not out_dir.exists() or (out_dir.is_dir() and not any(out_dir.iterdir())):
        if _write_new(files, out_dir):
            return out_dir
        check_report_dir(out_dir, force=force)  # it filled up meanwhile: decide again
    _write_into(files, out_dir)
    return out_dir
