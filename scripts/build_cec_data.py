"""Build problems/cec/data/cec2017.npz and cec2020.npz from the organisers' input data.

    python scripts/build_cec_data.py [path/to/cec_input_data.tar.xz]

The archive (default ../shared/data/cec_input_data.tar.xz) holds the unchanged
`input_data/` folders of the CEC2017 and CEC2020 reference C code. Only what the
reference code reads is kept, and it is read the way that code reads it:

- `M_k_D.txt`: the first D*D numbers (simple and hybrid functions), or the first
  `n_comp*D*D` numbers for a composition function (the code reads 10 stacked matrices
  but its components use only the first `n_comp`). Stored as `F{k}_D{D}_M` with shape
  `(D, D)` or `(n_comp, D, D)`.
- `shift_data_k.txt`: simple/hybrid functions read the first D numbers of the file
  (the first row has 100); composition functions read the first D numbers of each of
  the first rows. Stored once per function as `F{k}_shift`, `(rows, 100)`, rows = 1 or
  `n_comp`; slice `[:, :D]` at use.
- `shuffle_data_k_D.txt`: 1-based permutation(s), read only for the functions whose
  code reads them (hybrids; CEC2017 F29/F30 read `10*D` numbers, one permutation per
  component). Stored as `F{k}_D{D}_S`, int16, 1-based, `(D,)` or `(n_comp, D)`.

`k` is the reference code's internal function number (for CEC2020 the internal
numbers 1, 2, 3, 7, 4, 16, 6, 22, 24, 25 of F1..F10).
"""

from __future__ import annotations

import sys
import tarfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ARCHIVE = ROOT.parent / "shared" / "data" / "cec_input_data.tar.xz"
OUT_DIR = ROOT / "problems" / "cec" / "data"

# internal function number -> number of composition components (None: not a composition)
SUITES = {
    "cec2017": {
        "dims": (10, 30, 50, 100),
        "functions": {
            **{k: None for k in range(1, 21)},
            21: 3, 22: 3, 23: 4, 24: 4, 25: 5, 26: 5, 27: 6, 28: 6, 29: 3, 30: 3,
        },
        # functions whose shuffle file the reference code reads
        "shuffled": set(range(11, 21)) | {29, 30},
    },
    "cec2020": {
        "dims": (5, 10, 15, 20, 30, 50, 100),
        "functions": {1: None, 2: None, 3: None, 7: None, 4: None, 16: None, 6: None,
                      22: 3, 24: 4, 25: 5},
        "shuffled": {4, 6, 16},
    },
}


def _numbers(text: str) -> np.ndarray:
    return np.array(text.split(), dtype=np.float64)


def _rows(text: str) -> list:
    return [np.array(line.split(), dtype=np.float64) for line in text.splitlines() if line.strip()]


def build(archive: Path, out_dir: Path = OUT_DIR) -> dict:
    files = {}
    with tarfile.open(archive, "r:xz") as tar:
        for member in tar.getmembers():
            if member.isfile() and member.name.endswith(".txt"):
                parts = Path(member.name).parts
                suite, name = parts[-2], parts[-1]
                files[(suite, name)] = tar.extractfile(member).read().decode()
    out_dir.mkdir(parents=True, exist_ok=True)
    sizes = {}
    for suite, spec in SUITES.items():
        arrays = {}
        for k, n_comp in spec["functions"].items():
            shift_text = files[(suite, f"shift_data_{k}.txt")]
            if n_comp is None:
                arrays[f"F{k}_shift"] = _numbers(shift_text)[:100][None, :]
            else:
                rows = _rows(shift_text)[:n_comp]
                assert all(r.size >= 100 for r in rows), (suite, k)
                arrays[f"F{k}_shift"] = np.stack([r[:100] for r in rows])
            for d in spec["dims"]:
                m = _numbers(files[(suite, f"M_{k}_D{d}.txt")])
                if n_comp is None:
                    arrays[f"F{k}_D{d}_M"] = m[: d * d].reshape(d, d)
                else:
                    arrays[f"F{k}_D{d}_M"] = m[: n_comp * d * d].reshape(n_comp, d, d)
                if k in spec["shuffled"]:
                    s = _numbers(files[(suite, f"shuffle_data_{k}_D{d}.txt")]).astype(np.int64)
                    if n_comp is None:
                        s = s[:d]
                    else:
                        s = s[: n_comp * d].reshape(n_comp, d)
                    for perm in s.reshape(-1, d):
                        assert sorted(perm.tolist()) == list(range(1, d + 1)), (suite, k, d)
                    arrays[f"F{k}_D{d}_S"] = s.astype(np.int16)
        path = out_dir / f"{suite}.npz"
        np.savez_compressed(path, **arrays)
        sizes[suite] = path.stat().st_size
    return sizes


if __name__ == "__main__":
    archive = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_ARCHIVE
    for suite, size in build(archive).items():
        print(f"{suite}: {size / 1e6:.2f} MB")
