"""Provenance: the versions and the git state of the code that computes a sweep.

Every manifest records `versions()` and every cell the `git_state` of the code
that computed it, so a results directory filled at several commits says which
cell came from which.
"""

from __future__ import annotations

import copy
import os
import platform
import subprocess
from typing import Optional


def _git(*args: str) -> Optional[str]:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        done = subprocess.run(["git", *args], cwd=here, capture_output=True, text=True,
                              timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


def versions() -> dict:
    """Python, platform and package versions, and the code's git state:
    `git_commit` (None outside a checkout) and `git_dirty`, the changed paths under
    edmo_jax/ and problems/ (the code that makes the numbers).

    Read once per process, when this module is imported (`_LOADED`): a commit made
    while a long sweep runs changes the checkout, not the code the process loaded,
    so every cell it writes records the code that computed it."""
    return copy.deepcopy(_LOADED)


def _read_versions() -> dict:
    import importlib.metadata as md
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("edmo-jax", "jax", "jaxlib", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    out["git_commit"] = (_git("rev-parse", "HEAD") or "").strip() or None
    top = (_git("rev-parse", "--show-toplevel") or "").strip()
    status = _git("-C", top, "status", "--porcelain", "--", "edmo_jax", "problems") if top \
        else None
    out["git_dirty"] = None if status is None else sorted(
        {line[3:].strip() for line in status.splitlines() if line.strip()})
    return out


_LOADED = _read_versions()


def git_state(record: dict) -> str:
    """`<short commit>`, `+dirty(<paths>)` when edmo_jax/ or problems/ differed from it,
    of a `versions()` record ("unknown" outside a git checkout)."""
    commit = record.get("git_commit")
    if not commit:
        return "unknown"
    dirty = record.get("git_dirty") or []
    return commit[:7] + (f"+dirty({', '.join(dirty)})" if dirty else "")

