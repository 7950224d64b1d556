"""Writing into an output directory: every file whole, never through a symbolic
link, never outside the directory. Every results file a sweep, a report, a merge
or a study writes (cells, manifest, archive, report, tables, plots) goes through
`write`; the claims of shared workers are exclusive creates (`claims`).

    files.write(os.path.join(out, "tables", "x.csv"), text, root=out)

`write(path, data, root)`:

- refuses a `path` that leaves `root` once `..` is resolved, and a folder below
  `root` on the way to it that is a symbolic link or not a folder (the real
  path of the target's folder must lie inside the real path of `root`); `root`
  itself is the caller's choice (`--out`) and may be a link;
- refuses a `path` that is a symbolic link (a planted `report.md -> /some/file`
  is neither followed nor replaced: the user removes it);
- creates the missing folders below `root`, then writes a temporary file beside
  the target (created exclusively, so a link planted under the temporary name is
  not followed either), flushes and syncs it, and renames it over the target
  (`os.replace`): a reader, or a kill, sees the old file or the new one, never a
  part;
- on a failed write (a full disk) removes the temporary file, leaves the target
  as it was, and raises the OSError with the target's name.

Refusals are one-line ValueErrors naming the path and the fix (the CLI prints
them as `edmo: error: ...`).
"""

from __future__ import annotations

import contextlib
import os
from typing import Callable, Iterable, Union

from edmo_jax.experiments import claims

Data = Union[bytes, str, Callable]


def _within(root: str, path: str) -> bool:
    return os.path.commonpath([root, path]) == root


def inside(root: str, path: str) -> str:
    """`path` made absolute (`..` resolved); a ValueError when it leaves `root`."""
    base, p = os.path.abspath(root), os.path.abspath(path)
    if not _within(base, p):
        raise ValueError(f"{path}: outside the output directory {root}; refusing to write "
                         "it (a name read from a results file may not leave the directory)")
    return p


def _link(path: str) -> ValueError:
    return ValueError(f"{path} is a symbolic link; refusing to write through it (remove "
                      "the link, or give another output directory)")


def directory(root: str, folder: str) -> str:
    """`folder` (inside `root`) created folder by folder below `root`; refuses a
    component that is a link or a file. Returns its absolute path."""
    base = os.path.abspath(root)
    target = inside(root, folder)
    os.makedirs(base, exist_ok=True)
    d = base
    for part in ([] if target == base else os.path.relpath(target, base).split(os.sep)):
        d = os.path.join(d, part)
        if os.path.islink(d):
            raise _link(d)
        with contextlib.suppress(FileExistsError):
            os.mkdir(d)
        if os.path.islink(d) or not os.path.isdir(d):
            raise ValueError(f"{d} is not a directory; refusing to write into it (move "
                             "it away, or give another output directory)")
    if not _within(os.path.realpath(base), os.path.realpath(target)):
        raise ValueError(f"{folder}: resolves outside the output directory {root}; "
                         "refusing to write into it")
    return target


def write(path: str, data: Data, root: str) -> str:
    """Write `data` (bytes, text, or a function of the open binary file) to `path`
    inside `root`, atomically (see the module docstring); returns `path`."""
    p = inside(root, path)
    if p == os.path.abspath(root):
        raise ValueError(f"{path} is the output directory itself, not a file in it")
    directory(root, os.path.dirname(p))
    if os.path.islink(p):
        raise _link(path)
    tmp = f"{p}.tmp-{os.getpid()}@{claims.HOST}"
    with contextlib.suppress(FileNotFoundError):
        os.remove(tmp)  # this process's own leftover (a link is removed, not followed)
    try:
        with open(tmp, "xb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        if os.path.islink(p):
            raise _link(path)
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        if isinstance(e, OSError):  # named by the target (a full disk's error names none)
            raise OSError(e.errno, e.strerror or str(e), path) from None
        raise
    return path


def refuse_links(root: str, names: Iterable[str]) -> None:
    """Refuse, before anything is written, an output directory whose entries
    `names` (or an entry of those that are folders) are symbolic links."""
    for name in names:
        p = os.path.join(root, name)
        if os.path.islink(p):
            raise _link(p)
        if os.path.isdir(p):
            for entry in sorted(os.listdir(p)):
                if os.path.islink(os.path.join(p, entry)):
                    raise _link(os.path.join(p, entry))
