"""What the docs cite exists: every script command, file path and dotted name.

The hand-written docs are README.md, docs/*.md and the pages of docs/results that no
archive rebuilds. A page that `edmo report` rebuilds from an archive beside it is
left alone: it names the commit it was made at, and its commands are that commit's.
"""

import importlib
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]

COMMAND = re.compile(r"\bpython3? ((?:benchmarks|scripts)/[\w/.-]+\.py)")
TICKED = re.compile(r"`([^`\n]+)`")
DOTTED = re.compile(r"(?<![\w./-])((?:edmo_jax|problems)(?:\.[A-Za-z_]\w*)+)")
PATH = re.compile(r"(?<![\w./-])((?:edmo_jax|problems|benchmarks|scripts|tests|notebooks|docs)"
                  r"/[\w/.-]*[\w/])")


def hand_written_docs(root=ROOT):
    pages = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    results = root / "docs" / "results"
    for page in sorted(results.rglob("*.md")):
        folders = [page.parent, *page.parent.parents]
        if not any((d / "archive.npz").exists() for d in folders[:folders.index(results)]):
            pages.append(page)
    return [p for p in pages if p.exists()]


def cited_commands(text):
    return sorted(set(COMMAND.findall(text)))


def cited_names(text):
    return sorted({m for span in TICKED.findall(text) for m in DOTTED.findall(span)})


def cited_paths(text):
    return sorted({m.rstrip("/.") for span in TICKED.findall(text) for m in PATH.findall(span)
                   if not set("*<{") & set(span)})


def resolves(name: str) -> bool:
    """`a.b.c` names a module, or an attribute reached from the longest module prefix."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def missing(pages, root=ROOT):
    """Every cited script, path or name that does not exist, as 'page: what'."""
    out = []
    for page in pages:
        text = page.read_text()
        where = page.relative_to(root)
        out += [f"{where}: no script {c}" for c in cited_commands(text)
                if not (root / c).is_file()]
        out += [f"{where}: no path {p}" for p in cited_paths(text) if not (root / p).exists()]
        out += [f"{where}: no name {n}" for n in cited_names(text) if not resolves(n)]
    return out


def test_every_cited_path_and_name_exists():
    assert missing(hand_written_docs()) == []


COMMANDS = sorted({c for page in hand_written_docs() for c in cited_commands(page.read_text())})


@pytest.mark.parametrize("script", COMMANDS)
def test_every_cited_command_answers_help(script):
    if not (ROOT / script).is_file():
        pytest.fail(f"{script} is cited but missing")
    done = subprocess.run([sys.executable, script, "--help"], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "usage" in done.stdout.lower(), done.stdout[-500:]


def test_the_check_catches_a_missing_command_path_and_name(tmp_path):
    """A planted page citing a script, a file and a name that do not exist, beside
    ones that do: only the missing ones are reported."""
    (tmp_path / "scripts").mkdir()
    (tmp_path / "scripts" / "real.py").write_text("")
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "page.md"
    page.write_text(
        "Run `python scripts/real.py` then `python benchmarks/gone.py --fast`.\n"
        "See `scripts/real.py` and `edmo_jax/stats.py`; call `problems.make`,\n"
        "`edmo_jax.edmo.Config`, `edmo_jax.edmo.no_such_thing` and `edmo_jax.runner.run`.\n")
    assert missing([page], tmp_path) == [
        "docs/page.md: no script benchmarks/gone.py",
        "docs/page.md: no path benchmarks/gone.py",
        "docs/page.md: no path edmo_jax/stats.py",
        "docs/page.md: no name edmo_jax.edmo.no_such_thing",
        "docs/page.md: no name edmo_jax.runner.run"]
