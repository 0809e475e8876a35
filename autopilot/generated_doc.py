"""A section of a document generated from code, between two marker lines (the parameter table in
docs/params.md, the ULog topics in docs/logs.md): checked against the code by the tests,
rewritten with `--write`."""
from __future__ import annotations

from pathlib import Path


def check_section(path: Path, begin: str, end: str, rendered: str, what: str, differs: str) -> list[str]:
    """The problems of `path`'s generated section (empty: it is `rendered`); `what` names the
    markers, `differs` says what is stale when the section is not `rendered`."""
    if not path.exists():
        return [f"{path} missing"]
    text = path.read_text()
    if begin not in text or end not in text:
        return [f"{path}: {what} markers missing"]
    current = text.split(begin, 1)[1].split(end, 1)[0].strip()
    return [] if current == rendered else [f"{path}: {differs}"]


def write_section(path: Path, begin: str, end: str, rendered: str) -> None:
    """Replace the section between the markers with `rendered`."""
    text = path.read_text()
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{begin}\n{rendered}\n{end}{tail}")
