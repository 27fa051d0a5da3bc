"""docs/scenes.md, generated from the scene definitions: every key of every section.

    .venv/bin/python -m fluidsurf.solver.scene.scene_doc > docs/scenes.md

Everything in the page comes from the code: the sections and their dataclasses
(`SECTIONS`), each field's name, type annotation and default, the "Attributes:" entries
of the dataclass docstrings ("name: text" or "a, b: text", continuation lines indented
deeper), the allowed-range texts of `RANGES`, the presets (`PRESETS`) for [numerics],
the choices of [surface] (`KINDS`, `NORMAL_SOURCES`, `HARMONIC_DEGREES`) and the values
of the module constants a description names (DEFAULT_H, NORMAL_SOURCES, ...). A key
without an "Attributes:" entry, an entry for no key, a range or a preset value for no
key, or a type the page cannot name raises `SceneDocError`: a new key cannot go
undocumented (tests/test_scenes_doc.py).
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
import sys
import textwrap
import types
import typing

from fluidsurf.solver.scene import scene as scene_module
from fluidsurf.solver.scene import surface_spec

#: The command that writes docs/scenes.md, named in the page and by the test.
COMMAND = ".venv/bin/python -m fluidsurf.solver.scene.scene_doc > docs/scenes.md"

#: TOML's names of the value types a scene key may have (`_coerce` in solver/scene/scene.py).
TOML_TYPES = {str: "string", float: "float", int: "integer", bool: "boolean",
              tuple: "array", dict: "table"}

WIDTH = 90
_ENTRY = re.compile(r"^([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s*:\s*(.*)$")
_CONSTANT = re.compile(r"`?\b([A-Z][A-Z0-9]*_[A-Z0-9_]*[A-Z0-9]|[A-Z][A-Z0-9]{3,})\b`?")


class SceneDocError(Exception):
    """The scene definitions cannot be documented as they stand (a key without a
    description, a description of no key, ...)."""


@dataclasses.dataclass(frozen=True)
class Entry:
    """One "Attributes:" entry: the keys it describes and its text, one paragraph."""

    names: tuple[str, ...]
    text: str


def _paragraphs(lines: list[str]) -> list[str]:
    """Lines -> paragraphs (blank lines separate them), each joined into one line."""
    paragraphs, current = [], []
    for line in lines + [""]:
        if line.strip():
            current.append(line.strip())
        elif current:
            paragraphs.append(" ".join(current))
            current = []
    return paragraphs


def parse_docstring(cls) -> tuple[list[str], list[Entry]]:
    """(summary paragraphs, "Attributes:" entries) of a dataclass's docstring.

    The summary is the text before "Attributes:". The entries end at the first line
    indented no deeper than the "Attributes:" line; an entry is "name: text" or
    "a, b, c: text" at the entries' indentation, continued by lines indented deeper.
    """
    name = cls.__name__
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")
    lines = doc.splitlines()
    header = next((i for i, line in enumerate(lines) if line.strip() == "Attributes:"), None)
    if header is None:
        raise SceneDocError(f"{name}: the docstring has no 'Attributes:' section")
    header_indent = len(lines[header]) - len(lines[header].lstrip())
    entries: list[tuple[tuple[str, ...], list[str]]] = []
    entry_indent = None
    for line in lines[header + 1:]:
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        if indent <= header_indent:
            break
        if entry_indent is None:
            entry_indent = indent
        if indent == entry_indent:
            match = _ENTRY.match(line.strip())
            if match is None:
                raise SceneDocError(f"{name}: 'Attributes:' line {line.strip()!r} is not "
                                    "'name: text'")
            names = tuple(n.strip() for n in match.group(1).split(","))
            entries.append((names, [match.group(2)]))
        elif indent < entry_indent:
            raise SceneDocError(f"{name}: 'Attributes:' line {line.strip()!r} is indented "
                                "less than the entries")
        else:
            entries[-1][1].append(line.strip())
    summary = _paragraphs(lines[:header])
    result = []
    for names, text in entries:
        text = " ".join(part for part in text if part)
        if not text:
            raise SceneDocError(f"{name}: the 'Attributes:' entry of {', '.join(names)} "
                                "is empty")
        result.append(Entry(names, text))
    return summary, result


def _annotation(cls, name: str) -> tuple[str, bool]:
    """(TOML type name, whether the key may be unset) of a field's annotation."""
    annotation = typing.get_type_hints(cls)[name]
    is_union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    kinds = typing.get_args(annotation) if is_union else (annotation,)
    optional = types.NoneType in kinds
    kinds = [kind for kind in kinds if kind not in (types.NoneType,)]
    if not kinds or any(kind not in TOML_TYPES for kind in kinds):
        raise SceneDocError(f"{cls.__name__}.{name}: no TOML type for the annotation "
                            f"{annotation!r}")
    return " or ".join(TOML_TYPES[kind] for kind in kinds), optional


def toml_value(value) -> str:
    """A value as a scene file writes it."""
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{key} = {toml_value(item)}" for key, item in value.items()) \
            + "}"
    return repr(value)


def _default(field: dataclasses.Field):
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    raise SceneDocError(f"{field.name}: a scene key needs a default")


def _constant_text(value) -> str | None:
    """A module constant's value for a description, or None for what is not a value."""
    if isinstance(value, range):
        return f"{value[0]} to {value[-1]}"
    if isinstance(value, (tuple, list)) and all(isinstance(v, str) for v in value):
        return " | ".join(value)
    if isinstance(value, dict) and all(isinstance(key, str) for key in value):
        texts = [_constant_text(item) for item in value.values()]
        if value and None not in texts:
            return ", ".join(f"{key}: {text}" for key, text in zip(value, texts))
        return None
    if isinstance(value, (str, int, float)) and not isinstance(value, bool):
        return str(value) if isinstance(value, str) else repr(value)
    return None


def with_constants(text: str, module) -> str:
    """The text with the value of each constant of `module` it names, after the name:
    "unset, DEFAULT_H" -> "unset, `DEFAULT_H` (0.1)"."""
    def replace(match):
        name = match.group(1)
        value = _constant_text(getattr(module, name, None))
        return match.group(0) if value is None else f"`{name}` ({value})"
    return _CONSTANT.sub(replace, text)


def _surface_allowed(key: str) -> str | None:
    """What [surface] allows of a key where a constant of solver/scene/surface_spec.py says
    it; the other conditions (checked in `SurfaceSpec.__post_init__`) are in the
    descriptions."""
    if key == "kind":
        return " | ".join(surface_spec.KINDS)
    if key == "normals":
        return " | ".join(surface_spec.NORMAL_SOURCES)
    if key == "l":
        degrees = surface_spec.HARMONIC_DEGREES
        return f"an integer {degrees[0]} <= l <= {degrees[-1]}"
    return None


def _allowed(section: str, key: str, toml_type: str, ranges: dict) -> str:
    if (section, key) in ranges:
        allowed = ranges[(section, key)][1]
    elif section == "surface" and _surface_allowed(key) is not None:
        allowed = _surface_allowed(key)
    elif toml_type == "boolean":
        return "true | false"
    elif toml_type == "float":
        allowed = "a finite number"
    else:
        return "see the description"
    return allowed


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(cell) for cell in row) + " |" for row in rows]
    return lines


def _wrap(text: str, prefix: str = "", indent: str = "") -> list[str]:
    return textwrap.wrap(text, WIDTH, initial_indent=prefix, subsequent_indent=indent,
                         break_long_words=False, break_on_hyphens=False)


def _preset_order(fields: list[str], presets: dict, default: str) -> list[str]:
    """The preset names, the default first; every preset must set every choice."""
    for name, values in presets.items():
        missing = [key for key in fields if key not in values]
        extra = [key for key in values if key not in fields]
        if missing:
            raise SceneDocError(f"PRESETS[{name!r}] sets no [numerics] {', '.join(missing)}")
        if extra:
            raise SceneDocError(f"PRESETS[{name!r}]: {', '.join(extra)} are not [numerics] "
                                "keys")
    if default not in presets:
        raise SceneDocError(f"[numerics] preset: the default {default!r} is not in PRESETS")
    return [default] + [name for name in presets if name != default]


def section_doc(section: str, cls, ranges: dict, presets: dict) -> list[str]:
    """The Markdown of one section: its summary, a table of its keys, their descriptions."""
    summary, entries = parse_docstring(cls)
    module = sys.modules[cls.__module__]
    fields = [field for field in dataclasses.fields(cls) if field.init]
    names = [field.name for field in fields]
    described = {name: entry for entry in entries for name in entry.names}
    stale = [name for name in described if name not in names]
    if stale:
        raise SceneDocError(f"[{section}] {cls.__name__}: the 'Attributes:' entries of "
                            f"{', '.join(stale)} describe no key")
    missing = [name for name in names if name not in described]
    if missing:
        raise SceneDocError(f"[{section}] {', '.join(missing)}: no description; add "
                            f"'{missing[0]}: ...' to the 'Attributes:' of {cls.__name__} "
                            f"({cls.__module__})")
    lines = [f"## [{section}]", ""]
    for paragraph in summary:
        lines += _wrap(with_constants(paragraph, module)) + [""]
    types_ = {name: _annotation(cls, name) for name in names}
    if section == "numerics":
        choices = [name for name in names if name != "preset"]
        default = _default(next(f for f in fields if f.name == "preset"))
        order = _preset_order(choices, presets, default)
        header = ["key", "type", "allowed"] + [f'"{name}"' for name in order]
        rows = []
        for field in fields:
            toml_type, _ = types_[field.name]
            allowed = _allowed(section, field.name, toml_type, ranges)
            if field.name == "preset":
                values = [f"default: {toml_value(default)}"] + [""] * (len(order) - 1)
            else:
                values = [toml_value(presets[name][field.name]) for name in order]
            rows.append([f"`{field.name}`", toml_type, allowed] + values)
        lines += _table(header, rows)
        lines += ["", "Each choice left unset takes the preset's value."]
    else:
        rows = []
        for field in fields:
            toml_type, optional = types_[field.name]
            default = _default(field)
            if default is None and not optional:
                raise SceneDocError(f"[{section}] {field.name}: default None, but the type "
                                    "does not allow it")
            rows.append([f"`{field.name}`", toml_type, toml_value(default),
                         _allowed(section, field.name, toml_type, ranges)])
        lines += _table(["key", "type", "default", "allowed"], rows)
    lines.append("")
    done = set()
    for name in names:
        entry = described[name]
        if entry in done:
            continue
        done.add(entry)
        keys = ", ".join(f"`{key}`" for key in entry.names)
        lines += _wrap(with_constants(entry.text, module), f"- {keys}: ", "  ")
    lines.append("")
    return lines


def _model_conflicts() -> list[str]:
    """The bullet list of `check_model_conflicts`'s docstring."""
    doc = inspect.cleandoc(scene_module.check_model_conflicts.__doc__)
    lines = doc.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("- ")), None)
    if start is None:
        raise SceneDocError("check_model_conflicts: its docstring lists no conflicts")
    items = []
    for line in lines[start:]:
        if line.startswith("- "):
            items.append(line[2:].strip())
        elif line.strip():
            items[-1] += " " + line.strip()
    out = ["Combinations of keys that contradict each other are refused, naming both:", ""]
    for item in items:
        out += _wrap(item, "- ", "  ")
    return out + [""]


def _resolution() -> list[str]:
    """The paragraphs of `Scene.resolved_numerics`'s docstring after its summary line."""
    paragraphs = _paragraphs(inspect.cleandoc(
        scene_module.Scene.resolved_numerics.__doc__).splitlines())[1:]
    out = []
    for paragraph in paragraphs:
        out += _wrap(paragraph) + [""]
    return out


def _validation() -> list[str]:
    """The paragraphs of solver/scene/scene.py's docstring that are not its section list."""
    lines = inspect.cleandoc(scene_module.__doc__).splitlines()[1:]
    out = []
    for paragraph in _paragraphs([line for line in lines if not line.startswith(" ")]):
        out += _wrap(with_constants(paragraph, scene_module)) + [""]
    return out


def generate(sections: dict | None = None, ranges: dict | None = None,
             presets: dict | None = None) -> str:
    """The text of docs/scenes.md (by default from SECTIONS, RANGES and PRESETS)."""
    sections = scene_module.SECTIONS if sections is None else sections
    ranges = scene_module.RANGES if ranges is None else ranges
    presets = scene_module.PRESETS if presets is None else presets
    for section, key in ranges:
        if section not in sections or key not in {
                field.name for field in dataclasses.fields(sections[section])}:
            raise SceneDocError(f"RANGES[({section!r}, {key!r})]: no such scene key")
    lines = ["# Scene files", "",
             "<!-- Generated from the scene definitions (solver/scene/scene.py and",
             f"     solver/scene/surface_spec.py); do not edit. Regenerate: {COMMAND} -->", ""]
    lines += _wrap("A scene is a TOML file of the sections below; every key may be left out "
                   "and then takes its default. `fluidsurf run SCENE.toml --set "
                   "section.key=value` sets a key from the command line (the value read as "
                   "TOML). Sections: " + ", ".join(f"[{name}]" for name in sections) + ".")
    lines.append("")
    lines += _validation()
    for section, cls in sections.items():
        lines += section_doc(section, cls, ranges, presets)
        if section == "model":
            lines += _model_conflicts()
        if section == "numerics":
            lines += _resolution()
    while lines[-1] == "":
        lines.pop()
    return "\n".join(lines) + "\n"


def main() -> None:
    sys.stdout.write(generate())


if __name__ == "__main__":
    main()
