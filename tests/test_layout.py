"""The source layout (docs/layout.md, solver/__init__.py): every import runs downwards.

Each module's imports, deferred ones inside functions included, are read from its syntax
tree (nothing is imported): a module may import from its own layer and the layers
below it, never from one above. The modules are those of the packages pyproject.toml
installs, so a new sub-package must be listed there and given a layer in LAYERS.
"""

from __future__ import annotations

import ast
import pathlib
import re
import subprocess
import sys
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: The layers, lowest first: (name, the module prefixes that belong to it). A module's
#: layer is that of its longest prefix here. fluidsurf/__init__.py imports nothing of
#: the package (its public names are strings, imported on first use), so it is at the
#: bottom with the C++ wrappers.
LAYERS = [
    ("kernels", ("fluidsurf", "fluidsurf._geometry", "fluidsurf.geometry", "fluidsurf.assembly")),
    ("forms", ("fluidsurf.forms",)),
    ("base", ("fluidsurf.solver", "fluidsurf.solver.errors", "fluidsurf.solver.logs",
              "fluidsurf.solver.exact")),
    ("scene", ("fluidsurf.solver.scene",)),
    ("formats", ("fluidsurf.solver.formats",)),
    ("linear", ("fluidsurf.solver.linear",)),
    ("assembly", ("fluidsurf.solver.assembly",)),
    ("mesh", ("fluidsurf.solver.mesh",)),
    ("output", ("fluidsurf.solver.output",)),
    ("stepping", ("fluidsurf.solver.stepping",)),
    ("cli", ("fluidsurf.solver.cli",)),
]
#: Prefixes that stand for the package's own __init__ only, not its sub-modules.
EXACT = {"fluidsurf", "fluidsurf.solver"}
#: Modules that are not Python files of the source tree.
EXTENSIONS = {"fluidsurf._geometry"}


def _setuptools() -> dict:
    with open(ROOT / "pyproject.toml", "rb") as stream:
        return tomllib.load(stream)["tool"]["setuptools"]


def source_modules() -> dict[str, pathlib.Path]:
    """{dotted module name: file} of every package pyproject.toml installs."""
    setuptools = _setuptools()
    modules = {}
    for package in setuptools["packages"]:
        folder = ROOT / setuptools["package-dir"][package]
        for file in sorted(folder.glob("*.py")):
            name = package if file.stem == "__init__" else f"{package}.{file.stem}"
            modules[name] = file
    return modules


def layer_of(module: str) -> int | None:
    """The index in LAYERS of the module's layer (its longest declared prefix)."""
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            inside = module.startswith(prefix + ".") and prefix not in EXACT
            if (module == prefix or inside) and len(prefix) > best:
                best, index = len(prefix), i
    return index


def imports(file: pathlib.Path, known: set[str]) -> list[tuple[int, str]]:
    """(line, module) of every fluidsurf module the file imports, anywhere in it.

    `from package import name` counts as importing package.name where that is a
    module, else package itself."""
    found = []
    for node in ast.walk(ast.parse(file.read_text(), str(file))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                found.append((node.lineno, "." * node.level + (node.module or "")))
                continue
            for alias in node.names:
                candidate = f"{node.module}.{alias.name}"
                found.append((node.lineno, candidate if candidate in known else node.module))
    return [(line, name) for line, name in found
            if name.startswith(".") or name == "fluidsurf" or name.startswith("fluidsurf.")]


@pytest.fixture(scope="module")
def graph():
    modules = source_modules()
    known = set(modules) | EXTENSIONS
    return modules, {name: imports(file, known) for name, file in modules.items()}


def test_every_module_has_a_layer(graph):
    modules, _ = graph
    missing = [name for name in modules if layer_of(name) is None]
    assert not missing, f"modules in no layer of tests/test_layout.py LAYERS: {missing}"


def test_imports_run_downwards(graph):
    modules, edges = graph
    known = set(modules) | EXTENSIONS
    problems = []
    for source, targets in edges.items():
        where = modules[source].relative_to(ROOT)
        for line, target in targets:
            if target.startswith("."):
                problems.append(f"{where}:{line}: relative import {target} (absolute only)")
                continue
            if target not in known:
                problems.append(f"{where}:{line}: imports {target}, which is no module")
                continue
            if layer_of(target) > layer_of(source):
                problems.append(f"{where}:{line}: {source} ({LAYERS[layer_of(source)][0]}) "
                                f"imports {target} ({LAYERS[layer_of(target)][0]}, above it)")
    assert not problems, "imports that run upwards or go nowhere:\n" + "\n".join(problems)


def test_no_import_cycles(graph):
    """Within a layer too, no module imports (directly or not) one that imports it."""
    _, edges = graph
    targets = {source: sorted({t for _, t in found if t in edges and t != source})
               for source, found in edges.items()}
    state, cycles = {}, []

    def visit(module, path):
        state[module] = "open"
        for target in targets[module]:
            if state.get(target) == "open":
                cycles.append(" -> ".join(path[path.index(target):] + [target]))
            elif target not in state:
                visit(target, path + [target])
        state[module] = "done"

    for module in sorted(targets):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_dotted_names_in_the_code_exist(graph):
    """Strings that name a fluidsurf module or one of its top-level names (the lazy
    exports of fluidsurf/__init__.py, the PETSc python types a scene may name) name
    something that exists."""
    modules, _ = graph
    known = set(modules) | EXTENSIONS
    defined = {}
    for name, file in modules.items():
        names = set()
        for node in ast.parse(file.read_text()).body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
                names.add(node.name)
            elif isinstance(node, ast.Assign):
                names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        defined[name] = names
    problems = []
    for name, file in modules.items():
        for node in ast.walk(ast.parse(file.read_text())):
            if not (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and re.fullmatch(r"fluidsurf(\.\w+)+", node.value)):
                continue
            text = node.value
            module, _, attribute = text.rpartition(".")
            if text in known or (module in defined and attribute in defined[module]):
                continue
            problems.append(f"{file.relative_to(ROOT)}:{node.lineno}: {text!r}")
    assert not problems, "strings naming no fluidsurf module or name:\n" + "\n".join(problems)


def test_pyproject_installs_every_package():
    """Every folder of the source tree with an __init__.py is a package pyproject.toml
    lists, with its own package-dir entry (a non-editable install needs both), and the
    console script names a function of an installed module."""
    setuptools = _setuptools()
    listed = {package: ROOT / folder for package, folder in setuptools["package-dir"].items()}
    assert sorted(setuptools["packages"]) == sorted(listed)
    found = {}
    for root in {"fluidsurf": "fluidsurf", "fluidsurf.forms": "forms",
                 "fluidsurf.solver": "solver"}.items():
        package, folder = root
        for init in sorted((ROOT / folder).rglob("__init__.py")):
            parts = init.parent.relative_to(ROOT / folder).parts
            found[".".join((package, *parts))] = init.parent
    assert found == listed
    with open(ROOT / "pyproject.toml", "rb") as stream:
        script = tomllib.load(stream)["project"]["scripts"]["fluidsurf"]
    module, function = script.split(":")
    assert module in source_modules() and function in {
        node.name for node in ast.parse(source_modules()[module].read_text()).body
        if isinstance(node, ast.FunctionDef)}


def test_every_layer_is_documented():
    """docs/layout.md and solver/__init__.py name every sub-package of solver/."""
    layout = (ROOT / "docs" / "layout.md").read_text()
    package_doc = ast.get_docstring(ast.parse((ROOT / "solver" / "__init__.py").read_text()))
    for folder in sorted((ROOT / "solver").glob("*/__init__.py")):
        name = folder.parent.name
        assert f"`solver/{name}/`" in layout, f"docs/layout.md does not describe solver/{name}/"
        assert f"{name}/" in package_doc, f"solver/__init__.py does not list {name}/"


def test_reading_a_scene_loads_neither_gmsh_nor_dolfinx():
    """The scene layer (and a scene read and checked with it: every demo scene, and the
    scene page generated) needs neither gmsh, dolfinx, MPI nor PETSc."""
    code = (
        "import pathlib, sys\n"
        "import fluidsurf.solver.scene.scene as scene\n"
        "import fluidsurf.solver.scene.scene_doc as scene_doc\n"
        "import fluidsurf.solver.scene.surface_spec\n"
        f"for path in sorted(pathlib.Path({str(ROOT / 'demos')!r}).glob('*.toml')):\n"
        "    scene.load_scene(str(path)).as_dict()\n"
        "scene_doc.generate()\n"
        "print([m for m in ('gmsh', 'dolfinx', 'mpi4py', 'petsc4py', 'ufl', 'matplotlib')\n"
        "       if m in sys.modules])\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[]"], result.stdout
