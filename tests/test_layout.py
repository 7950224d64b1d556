"""The layers of docs/architecture.md, enforced: who may import whom, and how.

Read from the source with `ast` (nothing is imported), so a wrong-way import fails
here whether it sits at the top of a module or inside a function. Four rules:

- a layer imports only the layers below it (`FORBIDDEN`), counting the dotted
  module names a module hands to importlib (the registries' lazy imports);
- imports are absolute: `from . import x` hides which layer `x` is in;
- a module uses only the public names of another (`other._name` and
  `from other import _name` are refused): a name two modules share is public;
- the reporting modules never import the executor, so that a report is built from
  stored results alone.
"""

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("edmo_jax", "problems")

# layer -> the edmo_jax layers it must not import ("problems" never imports edmo_jax).
ALGORITHMS = ("edmo_jax.edmo", "edmo_jax.strategies", "edmo_jax.baselines")
# What runs cells: bundles problems, compiles programs, runs cells into the store.
EXECUTOR = ("edmo_jax.experiments.execute", "edmo_jax.experiments.programs",
            "edmo_jax.experiments.bundling")
REPORTING = ("archive.py", "report.py", "report_tables.py", "paper_comparison.py",
             "stats.py", "plots.py", "paper_tables.py")
FORBIDDEN = {
    "problems": ("edmo_jax",),
    "edmo_jax/core": ALGORITHMS + ("edmo_jax.algorithms", "edmo_jax.experiments",
                                   "edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/strategies": ("edmo_jax.edmo", "edmo_jax.baselines", "edmo_jax.algorithms",
                            "edmo_jax.experiments", "edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/edmo.py": ("edmo_jax.baselines", "edmo_jax.algorithms", "edmo_jax.experiments",
                         "edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/baselines": ("edmo_jax.edmo", "edmo_jax.algorithms", "edmo_jax.experiments",
                           "edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/algorithms.py": ("edmo_jax.experiments", "edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/experiments": ("edmo_jax.studies", "edmo_jax.cli"),
    "edmo_jax/studies": ("edmo_jax.cli",),
}
DOTTED = re.compile(r"^(edmo_jax|problems)(\.[A-Za-z_]\w*)+$")


def _is_import_module(call: ast.Call) -> bool:
    f = call.func
    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
    return name in ("import_module", "__import__")


def imported_modules(path: pathlib.Path):
    """Every module a file imports (absolute names; `from a import b` gives a and a.b),
    the strings it hands to importlib, and the dotted module names it keeps in
    strings for a lazy import (a registry's `"edmo_jax.baselines.pso"`)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, node.lineno
            for a in node.names:
                yield f"{node.module}.{a.name}", node.lineno
        elif isinstance(node, ast.Call) and _is_import_module(node) and node.args \
                and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            yield node.args[0].value, node.lineno
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and DOTTED.match(node.value):
            yield node.value, node.lineno


def _files(target: pathlib.Path):
    return [target] if target.suffix == ".py" else sorted(target.rglob("*.py"))


def violations(layer: str, source_root=ROOT):
    out = []
    for f in _files(source_root / layer):
        for mod, line in imported_modules(f):
            for bad in FORBIDDEN[layer]:
                if mod == bad or mod.startswith(bad + "."):
                    out.append(f"{f.relative_to(source_root)}:{line} imports {mod}")
    return list(dict.fromkeys(out))  # a string given to importlib is seen twice


def _module_name(path: pathlib.Path, source_root) -> str:
    parts = list(path.relative_to(source_root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def style_violations(package: str, source_root=ROOT):
    """Relative imports, and private names of another module, in `package`."""
    out = []
    for f in _files(source_root / package):
        where = f.relative_to(source_root)
        me = _module_name(f, source_root)
        tree = ast.parse(f.read_text(), filename=str(f))
        modules = {}  # local name -> the project module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                out.append(f"{where}:{node.lineno} relative import")
            elif isinstance(node, ast.ImportFrom) and node.module \
                    and node.module.split(".")[0] in PACKAGES:
                for a in node.names:
                    # a package's private module (baselines._common) serves its package
                    sibling = node.module == me.rpartition(".")[0] and \
                        (f / ".." / f"{a.name}.py").resolve().exists()
                    if _private(a.name) and node.module != me and not sibling:
                        out.append(f"{where}:{node.lineno} uses {node.module}.{a.name}")
                    modules[a.asname or a.name] = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in PACKAGES:
                        modules[a.asname or a.name.split(".")[0]] = \
                            a.name if a.asname else a.name.split(".")[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _private(node.attr):
                owner = ast.unparse(node.value)
                head, _, rest = owner.partition(".")
                if head in modules:
                    target = modules[head] + (f".{rest}" if rest else "")
                    if target != me:
                        out.append(f"{where}:{node.lineno} uses {target}.{node.attr}")
    return out


def reached(module: str, source_root=ROOT):
    """Every project module that importing `module` imports, directly or not."""
    seen, todo = set(), [module]
    while todo:
        name = todo.pop()
        path = source_root / (name.replace(".", "/") + ".py")
        if not path.exists():
            path = source_root / name.replace(".", "/") / "__init__.py"
        if name in seen:
            continue
        seen.add(name)  # a module, or a name imported from one
        if not path.exists():
            continue
        todo += [m for m, _ in imported_modules(path) if m.split(".")[0] in PACKAGES]
    return seen


def executor_reached(source_root=ROOT):
    """Reporting modules that import the executor, directly or through another module."""
    return [f"{name} reaches {bad}" for name in REPORTING
            for bad in sorted(reached(f"edmo_jax.experiments.{name[:-3]}", source_root)
                              & set(EXECUTOR))]


def test_reporting_never_imports_the_executor():
    assert all((ROOT / "edmo_jax" / "experiments" / n).exists() for n in REPORTING)
    assert executor_reached() == []


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_imports_go_one_way(layer):
    assert (ROOT / layer).exists(), f"layer {layer} is missing from the tree"
    assert violations(layer) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_absolute_imports_and_public_names_only(package):
    assert style_violations(package) == []


def test_the_checks_catch_one_violation_of_each_kind(tmp_path):
    """A core module importing an algorithm, a problem importing edmo_jax, a lazy
    import by string, a relative import, another module's private name (both
    forms), and a reporting module importing the executor: each is caught."""
    for d in ("edmo_jax/core", "edmo_jax/experiments", "problems"):
        (tmp_path / d).mkdir(parents=True)
    (tmp_path / "edmo_jax" / "core" / "bad.py").write_text(
        "def f():\n    from edmo_jax.baselines import pso\n")
    (tmp_path / "edmo_jax" / "core" / "lazy.py").write_text(
        "import importlib\nM = {'a': 'edmo_jax.edmo'}\n"
        "importlib.import_module('edmo_jax.algorithms')\n")
    (tmp_path / "problems" / "bad.py").write_text("import edmo_jax.core.bounds\n")
    (tmp_path / "edmo_jax" / "experiments" / "plots.py").write_text(
        "from edmo_jax.experiments import programs\n")
    (tmp_path / "edmo_jax" / "experiments" / "report.py").write_text(
        "from . import stats\nfrom edmo_jax.experiments.stats import _median\n"
        "import edmo_jax.experiments.archive as archive\n"
        "from edmo_jax.experiments import sweep\n"
        "x = archive._load(sweep._atomic_write, sweep.run, archive.__name__)\n"
        "from edmo_jax.experiments import _helpers\nfrom edmo_jax.core import _hidden\n")
    (tmp_path / "edmo_jax" / "experiments" / "_helpers.py").write_text("y = 1\n")
    (tmp_path / "edmo_jax" / "experiments" / "sweep.py").write_text(
        "from edmo_jax.experiments.programs import compile_cache\n")
    assert sorted(violations("edmo_jax/core", tmp_path)) == [
        "edmo_jax/core/bad.py:2 imports edmo_jax.baselines",
        "edmo_jax/core/bad.py:2 imports edmo_jax.baselines.pso",
        "edmo_jax/core/lazy.py:2 imports edmo_jax.edmo",
        "edmo_jax/core/lazy.py:3 imports edmo_jax.algorithms"]
    assert violations("problems", tmp_path) == ["problems/bad.py:1 imports edmo_jax.core.bounds"]
    assert sorted(executor_reached(tmp_path)) == [
        "plots.py reaches edmo_jax.experiments.programs",
        "report.py reaches edmo_jax.experiments.programs"]  # report -> sweep -> programs
    assert sorted(style_violations("edmo_jax", tmp_path)) == sorted([
        "edmo_jax/experiments/report.py:1 relative import",
        "edmo_jax/experiments/report.py:2 uses edmo_jax.experiments.stats._median",
        "edmo_jax/experiments/report.py:5 uses edmo_jax.experiments.archive._load",
        "edmo_jax/experiments/report.py:5 uses edmo_jax.experiments.sweep._atomic_write",
        "edmo_jax/experiments/report.py:7 uses edmo_jax.core._hidden"])


def test_the_registry_names_only_algorithm_modules():
    """The registry imports algorithms lazily by dotted name; each name is a module of
    the algorithm layers, and each imports (a broken module fails loudly)."""
    import importlib

    from edmo_jax import algorithms
    for name, module in algorithms.BASELINES.items():
        assert module.startswith("edmo_jax.baselines."), name
        importlib.import_module(module)
