"""docs/scenes.md is what solver/scene/scene_doc.py generates from the scene definitions now."""

import dataclasses
import difflib
import pathlib
import re

import pytest

from fluidsurf.solver.scene import scene_doc
from fluidsurf.solver.scene.scene import PRESETS, RANGES, SECTIONS, Model, Numerics

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "scenes.md"


def documented_keys(text: str) -> dict[str, set[str]]:
    """{section: keys} of the page's tables: the `key` rows under each "## [section]"."""
    keys, section = {}, None
    for line in text.splitlines():
        heading = re.match(r"^## \[(\w+)\]$", line)
        if heading:
            section = keys.setdefault(heading.group(1), set())
            continue
        row = re.match(r"^\| `(\w+)` \|", line)
        if row and section is not None:
            section.add(row.group(1))
    return keys


def test_docs_scenes_md_is_up_to_date():
    generated = scene_doc.generate()
    committed = DOC.read_text(encoding="utf-8") if DOC.is_file() else ""
    if generated != committed:
        diff = "\n".join(list(difflib.unified_diff(
            committed.splitlines(), generated.splitlines(), "docs/scenes.md (committed)",
            "docs/scenes.md (generated)", lineterm=""))[:40])
        pytest.fail(f"docs/scenes.md differs from the scene definitions; regenerate it with\n"
                    f"    {scene_doc.COMMAND}\n{diff}")


def test_every_key_the_parser_accepts_is_documented():
    accepted = {name: {field.name for field in dataclasses.fields(cls)}
                for name, cls in SECTIONS.items()}
    text = DOC.read_text(encoding="utf-8")
    documented = documented_keys(text)
    assert list(documented) == list(SECTIONS)
    for name, keys in accepted.items():
        assert documented[name] == keys, name
    for (section, key), (_, allowed) in RANGES.items():
        assert f"| `{key}` |" in text and allowed.replace("|", "\\|") in text, (section, key)


def test_presets_table_has_every_choice():
    text = DOC.read_text(encoding="utf-8")
    numerics = text.split("## [numerics]")[1].split("\n## ")[0]
    for key in PRESETS["paper"]:
        row = next(line for line in numerics.splitlines() if line.startswith(f"| `{key}` |"))
        cells = [cell.strip() for cell in row.strip("|").split(" | ")]
        assert cells[-2:] == [scene_doc.toml_value(PRESETS[name][key])
                              for name in ("converged", "paper")], key


def _with_field(cls, name="shininess", doc=None):
    """cls with one more field, and cls's docstring (or `doc`)."""
    return dataclasses.make_dataclass(
        cls.__name__, [(name, float, dataclasses.field(default=1.0))], bases=(cls,),
        frozen=True, namespace={"__doc__": cls.__doc__ if doc is None else doc})


def test_a_key_without_a_description_fails_the_generator():
    with pytest.raises(scene_doc.SceneDocError, match=r"\[model\] shininess: no description"):
        scene_doc.generate({**SECTIONS, "model": _with_field(Model)})
    # the same for [numerics], whose presets must set it as well
    with pytest.raises(scene_doc.SceneDocError, match="shininess"):
        scene_doc.generate({**SECTIONS, "numerics": _with_field(Numerics)})


def test_a_section_without_attributes_fails_the_generator():
    bare = _with_field(Model, doc="Physical parameters.")
    with pytest.raises(scene_doc.SceneDocError, match="no 'Attributes:' section"):
        scene_doc.generate({**SECTIONS, "model": bare})


def test_a_description_of_no_key_fails_the_generator():
    stale = dataclasses.make_dataclass(
        "Model", [], bases=(Model,), frozen=True,
        namespace={"__doc__": Model.__doc__.replace("        Re:", "        gone: a removed "
                                                    "key.\n        Re:")})
    with pytest.raises(scene_doc.SceneDocError, match="gone describe no key"):
        scene_doc.generate({**SECTIONS, "model": stale})


def test_a_range_or_preset_of_no_key_fails_the_generator():
    with pytest.raises(scene_doc.SceneDocError, match="no such scene key"):
        scene_doc.generate(ranges={**RANGES, ("model", "gone"): (bool, "anything")})
    presets = {**PRESETS, "paper": {**PRESETS["paper"], "gone": 1}}
    with pytest.raises(scene_doc.SceneDocError, match="gone are not"):
        scene_doc.generate(presets=presets)


def test_docstring_entries_parse_with_continuations_and_shared_entries():
    @dataclasses.dataclass(frozen=True)
    class Example:
        """Summary line.

        Attributes:
            a, b: two keys,
                one entry.
            c: one key.

        Notes after the entries.
        """

        a: int = 1
        b: int = 2
        c: str = "x"

    summary, entries = scene_doc.parse_docstring(Example)
    assert summary == ["Summary line."]
    assert entries == [scene_doc.Entry(("a", "b"), "two keys, one entry."),
                       scene_doc.Entry(("c",), "one key.")]
