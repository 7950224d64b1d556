"""Another commit checked out beside this one, for the scripts that compare the two.

    with other_commit("3f622df", "edmo-cold-") as (short, path, scratch):
        ...  # run `python -m edmo_jax.cli ...` with PYTHONPATH=path, cwd=path

`git worktree` in a new temporary folder (`scratch`, also the scripts' place for
outputs and caches), removed with everything in it afterwards.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", ROOT, *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def here_label() -> str:
    """This checkout's short commit, with "+" when tracked files are modified."""
    return git("rev-parse", "--short", "HEAD") + ("+" if git("status", "--porcelain",
                                                             "--untracked-files=no") else "")


@contextlib.contextmanager
def other_commit(commit: str, prefix: str):
    """(its short hash, its checkout, the scratch folder holding it)."""
    short = git("rev-parse", "--short", commit)
    scratch = tempfile.mkdtemp(prefix=prefix)
    path = os.path.join(scratch, "before")
    git("worktree", "add", "--detach", path, short)
    try:
        yield short, path, scratch
    finally:
        git("worktree", "remove", "--force", path)
        shutil.rmtree(scratch, ignore_errors=True)
