"""The Markdown documents (README.md, docs/*.md) point only at what the repository holds.

`make docs` runs this file (and `make test` with it). Checked, outside code blocks and
code spans:
- every relative link and image, `[text](target)` or `[label]: target`, names a file or
  folder of the repository; a `#anchor` names a heading of the target (GitHub's slugs:
  lower case, punctuation dropped, spaces to hyphens, -1, -2 ... on repeats);
- no link is absolute or leaves the repository.
Checked everywhere, code included:
- no text names a path outside the repository (`../`-paths that leave it, /work/...);
- a repository path written in the text (`solver/stepping/simulation.py`,
  `tests/test_x.py::test_y`) exists, so a moved or renamed file shows up here; a path with
  an upper-case placeholder component (`demos/NAME.toml`) is a pattern, not a file.
Every table row has as many cells as its header (an unescaped | splits a cell), and a
table whose last header cell names a source file (`forms/x.py`) quotes in its last
column only code that is in that file: docs/method.md's tables of form lines.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re
import unicodedata

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Top-level folders that a built or run checkout has but the repository does not hold.
NOT_IN_REPOSITORY = {"build", "runs", "out", "__pycache__"}


def documents(root: pathlib.Path = ROOT) -> list[pathlib.Path]:
    """README.md and every Markdown file under docs/."""
    return [root / "README.md"] + sorted((root / "docs").rglob("*.md"))


@dataclasses.dataclass(frozen=True)
class Problem:
    document: str
    line: int
    target: str
    reason: str

    def __str__(self) -> str:
        return f"{self.document}:{self.line}: {self.target}: {self.reason}"


# -- reading Markdown ---------------------------------------------------------------

LIST_ITEM = re.compile(r"^\s*(?:[-*+]|\d+[.)])\s")
FENCE = re.compile(r"^\s{0,3}(`{3,}|~{3,})")


def prose_lines(text: str) -> list[str]:
    """The lines of a Markdown text with code blocks blanked (fenced ones, and indented
    ones that do not continue a list item), so that line numbers are kept."""
    lines = text.split("\n")
    out = []
    fence = None
    in_list = False      # the current block belongs to a list item
    previous_blank = True
    in_indented_code = False
    for line in lines:
        blank = not line.strip()
        if fence is not None:
            out.append("")
            if re.match(r"^\s{0,3}" + re.escape(fence[0]) + "{%d,}\\s*$" % len(fence), line):
                fence = None
            continue
        match = FENCE.match(line)
        if match:
            fence = match.group(1)
            out.append("")
            continue
        indented = line.startswith("    ") or line.startswith("\t")
        if in_indented_code and (indented or blank):
            out.append("")
            continue
        in_indented_code = False
        if indented and previous_blank and not in_list:
            in_indented_code = True
            out.append("")
            continue
        if LIST_ITEM.match(line):
            in_list = True
        elif not blank and not line.startswith(" ") and previous_blank:
            in_list = False  # a new paragraph, heading or table at the margin
        out.append(line)
        previous_blank = blank
    return out


def strip_code_spans(line: str) -> str:
    """The line with inline code spans replaced by spaces (same length)."""
    return re.sub(r"(`+)(.+?)\1", lambda m: " " * len(m.group(0)), line)


INLINE_LINK = re.compile(
    r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]"     # [text], one level of nested brackets
    r"\(\s*<?([^()\s<>]*)>?(?:\s+\"[^\"]*\")?\s*\)")  # (target "title")
REFERENCE_DEFINITION = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")


def links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every inline link, image and reference definition."""
    found = []
    for number, line in enumerate(prose_lines(text), start=1):
        line = strip_code_spans(line)
        found += [(number, m.group(1)) for m in INLINE_LINK.finditer(line)]
        definition = REFERENCE_DEFINITION.match(line)
        if definition:
            found.append((number, definition.group(1)))
    return found


def heading_text(raw: str) -> str:
    """A heading's rendered text: code spans, links and emphasis reduced to their text."""
    text = re.sub(r"(`+)(.+?)\1", lambda m: m.group(2), raw)
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)
    text = re.sub(r"<[^>]+>", "", text)
    return re.sub(r"(\*{1,3})(\S.*?)\1", r"\2", text)


def slug(text: str) -> str:
    """GitHub's anchor of a heading: lower case; letters, digits, '_', '-' and spaces
    kept, everything else dropped; spaces to hyphens."""
    kept = "".join(c for c in heading_text(text).strip().lower()
                   if unicodedata.category(c)[0] in "LMN" or unicodedata.category(c) == "Pc"
                   or c in " -")
    return kept.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a Markdown text defines: heading slugs (numbered on repeats, as
    GitHub does) and explicit <a name/id> anchors."""
    seen: dict[str, int] = {}
    result = set()
    for line in prose_lines(text):
        heading = re.match(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$", line)
        if heading:
            base = slug(heading.group(1))
            count = seen.get(base, 0)
            seen[base] = count + 1
            result.add(base if count == 0 else f"{base}-{count}")
        result.update(re.findall(r"<a\s+(?:name|id)=\"([^\"]+)\"", line))
    return result


# -- the checks ---------------------------------------------------------------------

def inside(path: pathlib.Path, root: pathlib.Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def link_problems(document: pathlib.Path, root: pathlib.Path = ROOT) -> list[Problem]:
    """The links of one document that do not resolve inside the repository."""
    text = document.read_text(encoding="utf-8")
    name = document.relative_to(root).as_posix()
    problems = []
    for number, target in links(text):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):  # http:, https:, mailto:
            if target.lower().startswith("file:"):
                problems.append(Problem(name, number, target,
                                        "a file: URL points off the repository"))
            continue
        path_part, _, anchor = target.partition("#")
        if path_part.startswith("/"):
            problems.append(Problem(name, number, target, "absolute path: links must be relative"))
            continue
        destination = (document.parent / path_part) if path_part else document
        if not inside(destination, root):
            problems.append(Problem(name, number, target, "points outside the repository"))
            continue
        if not destination.exists():
            problems.append(Problem(name, number, target, "no such file or folder"))
            continue
        if anchor:
            if destination.suffix != ".md" or not destination.is_file():
                problems.append(Problem(name, number, target, "an anchor into a non-Markdown file"))
            elif anchor not in anchors(destination.read_text(encoding="utf-8")):
                problems.append(Problem(name, number, target, "no heading with this anchor"))
    return problems


OUTSIDE_PATH = re.compile(r"(?<![\w.])(?:\.\./)+[\w.-]*\w|(?<![\w./-])/work(?:/[\w.+-]*[\w+-])*")


def repository_folders(root: pathlib.Path) -> list[str]:
    return sorted(p.name for p in root.iterdir()
                  if p.is_dir() and not p.name.startswith(".") and p.name not in NOT_IN_REPOSITORY)


def path_problems(document: pathlib.Path, root: pathlib.Path = ROOT) -> list[Problem]:
    """Paths written in a document's text (code included) that leave the repository, or
    that name a repository file which does not exist."""
    name = document.relative_to(root).as_posix()
    folders = repository_folders(root)
    written_path = re.compile(r"(?<![\w./-])((?:%s)/[\w./-]*[\w/])"
                              % "|".join(map(re.escape, folders)))
    problems = []
    for number, line in enumerate(document.read_text(encoding="utf-8").split("\n"), start=1):
        for match in OUTSIDE_PATH.finditer(line):
            token = match.group(0)
            if token.startswith("/work") or not inside(document.parent / token, root):
                problems.append(Problem(name, number, token, "a path outside the repository"))
        for match in written_path.finditer(line):
            token = match.group(1).split("::")[0]
            if any(re.fullmatch(r"[A-Z][A-Z0-9_]*(?:\.\w+)?", part) for part in token.split("/")):
                continue  # a placeholder such as demos/NAME.toml
            if not (root / token).exists():
                problems.append(Problem(name, number, token,
                                        "no such file or folder in the repository"))
    return problems


def form_line_problems(document: pathlib.Path, root: pathlib.Path = ROOT) -> list[Problem]:
    """In tables whose last header cell names a file (`forms/x.py`), every code span of
    the last column must occur in that file (spaces normalised)."""
    name = document.relative_to(root).as_posix()
    problems = []
    source = None
    for number, line in enumerate(document.read_text(encoding="utf-8").split("\n"), start=1):
        if not line.startswith("|"):
            source = None
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if source is None:
            named = re.findall(r"`([\w/]+\.(?:py|h|cpp))`", cells[-1]) if cells else []
            source = (root / named[0]) if named else False
            if source and not source.is_file():
                problems.append(Problem(name, number, named[0], "no such file"))
                source = False
            continue
        if not source or set(cells[-1]) <= set("-: "):
            continue
        code = " ".join(source.read_text(encoding="utf-8").split())
        for fragment in re.findall(r"`([^`]+)`", cells[-1]):
            if " ".join(fragment.split()) not in code:
                problems.append(Problem(name, number, fragment,
                                        f"not a line of {source.relative_to(root).as_posix()}"))
    return problems


def table_cells(line: str) -> int:
    """How many cells a table row has: GitHub splits on every pipe not escaped as \\|,
    inside code spans too."""
    parts = re.split(r"(?<!\\)\|", line.strip())
    return len(parts) - (parts[0] == "") - (len(parts) > 1 and parts[-1] == "")


def table_problems(document: pathlib.Path, root: pathlib.Path = ROOT) -> list[Problem]:
    """Table rows with another number of cells than their header (an unescaped |, as in
    |L|, splits a cell and shifts the rest of the row)."""
    name = document.relative_to(root).as_posix()
    problems = []
    header = None
    for number, line in enumerate(prose_lines(document.read_text(encoding="utf-8")), start=1):
        if not line.lstrip().startswith("|"):
            header = None
            continue
        cells = table_cells(line)
        if header is None:
            header = cells
        elif cells != header:
            problems.append(Problem(name, number, line.strip()[:60],
                                    f"{cells} cells in a table of {header} columns "
                                    "(escape a | inside a cell as \\|)"))
    return problems


def all_problems(root: pathlib.Path = ROOT) -> list[Problem]:
    problems = []
    for document in documents(root):
        problems += link_problems(document, root) + path_problems(document, root)
        problems += form_line_problems(document, root) + table_problems(document, root)
    return problems


# -- the tests ----------------------------------------------------------------------

@pytest.mark.parametrize("document", documents(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_links_resolve_inside_the_repository(document):
    problems = link_problems(document)
    assert not problems, "broken links:\n" + "\n".join(map(str, problems))


@pytest.mark.parametrize("document", documents(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_paths_in_the_text_exist_in_the_repository(document):
    problems = path_problems(document)
    assert not problems, "bad paths:\n" + "\n".join(map(str, problems))


@pytest.mark.parametrize("document", documents(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_table_rows_have_as_many_cells_as_the_header(document):
    problems = table_problems(document)
    assert not problems, "\n".join(map(str, problems))


def test_method_quotes_form_lines_that_exist():
    method = ROOT / "docs" / "method.md"
    problems = form_line_problems(method)
    assert not problems, "\n".join(map(str, problems))
    quoted = sum(len(re.findall(r"`[^`]+`", line.rsplit("|", 2)[-2]))
                 for line in method.read_text(encoding="utf-8").split("\n")
                 if line.startswith("|") and line.count("|") > 2)
    assert quoted > 20, "docs/method.md should name the form line of every term"


def test_the_checker_finds_what_is_broken(tmp_path):
    """The checks on a small repository of their own: each kind of fault is reported,
    and nothing else."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "forms").mkdir()
    (tmp_path / "demos").mkdir()
    (tmp_path / "forms" / "row.py").write_text("a = V / tau * alpha * dx\n")
    (tmp_path / "docs" / "other.md").write_text(
        "# Other page\n\n## The `[numerics]` keys\n\n## Repeat\n\n## Repeat\n")
    (tmp_path / "README.md").write_text(
        "# Title\n\n"
        "Good: [other](docs/other.md), [keys](docs/other.md#the-numerics-keys),\n"
        "[second](docs/other.md#repeat-1), [self](#title), [web](https://example.org/x).\n"
        "Bad: [gone](docs/missing.md), [anchor](docs/other.md#no-such-heading),\n"
        "[up](../outside.md), [absolute](/work/main/README.md).\n"
        "Code is not a link: `[x](nowhere.md)`, and\n\n"
        "    [y](nowhere_either.md)\n\n"
        "Text paths: forms/row.py exists, forms/gone.py does not, demos/NAME.toml is a\n"
        "pattern, and ../elsewhere/notes.md leaves the repository.\n\n"
        "| term | line in `forms/row.py` |\n|---|---|\n"
        "| time derivative | `V / tau * alpha` |\n| missing | `V * tau` |\n\n"
        "| a | b |\n|---|---|\n| \\|L\\| | fine |\n| |L| | split |\n")
    found = {(p.line, p.target) for p in all_problems(tmp_path)}
    assert found == {(5, "docs/missing.md"), (5, "docs/other.md#no-such-heading"),
                     (6, "../outside.md"), (6, "/work/main/README.md"),
                     (11, "forms/gone.py"), (12, "../elsewhere"), (17, "V * tau"),
                     (22, "| |L| | split |")}, found
