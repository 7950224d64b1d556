"""A bbob page's archive (edmo_jax/experiments/coco_results.py): packed from COCO data
folders, it holds every run's runtime to cocopp's targets as the runs made them; it
saves to the same bytes each time and refuses an altered, foreign or incomplete file;
`edmo report PAGE` rebuilds the tables from it alone.

The COCO folders are written (experiments/coco.py) from traces of every evaluation with
seeded, geometrically falling errors, so the runtime to each target is known here: the
first evaluation whose best error is at or below it.
"""

import os

import numpy as np
import pytest

from edmo_jax import cli
from edmo_jax.experiments import coco, coco_results

FUNCTIONS, DIMS, INSTANCES, PER_DIM = (1, 7), (2, 5), (1, 2, 3), 100


def _trace(rng, dim, fopt, rate):
    """Every evaluation's best value: errors from about 1e3 falling by `rate` per
    evaluation on average (random steps, some evaluations without improvement)."""
    n = PER_DIM * dim
    steps = rng.exponential(rate, n) * (rng.random(n) < 0.6)
    errors = 1e3 * 10.0 ** -np.cumsum(steps)
    return np.arange(1, n + 1), fopt + errors


def _experiment(tmp_path):
    """{label: folder} of two algorithms' COCO data and {label: runtimes} as known."""
    rng = np.random.default_rng(7)
    folders, want = {}, {}
    for label, rate in (("fast", 0.1), ("slow", 0.02)):
        runs, rt = [], np.zeros((len(FUNCTIONS), len(DIMS), len(INSTANCES),
                                 len(coco_results.TARGETS)), np.int64)
        for fi, f in enumerate(FUNCTIONS):
            for di, d in enumerate(DIMS):
                for ii, i in enumerate(INSTANCES):
                    fopt = float(rng.uniform(-100, 100))
                    evals, best = _trace(rng, d, fopt, rate)
                    runs.append(coco.Run(f, d, i, fopt, evals, best))
                    err = best - fopt
                    rt[fi, di, ii] = [evals[np.argmax(err <= t)] if err[-1] <= t else 0
                                      for t in coco_results.TARGETS]
        folders[label] = str(tmp_path / "exdata" / label)
        coco.write(folders[label], label, runs)
        want[label] = rt
    return folders, want


def _pack(folders, **kwargs):
    return coco_results.pack(folders, PER_DIM, functions=FUNCTIONS, dims=DIMS,
                             instances=INSTANCES, extra=dict(pair=["fast", "slow"]), **kwargs)


def test_the_archive_holds_the_runtimes_the_runs_made(tmp_path):
    folders, want = _experiment(tmp_path)
    arc = _pack(folders)
    for a, label in enumerate(folders):
        np.testing.assert_array_equal(arc.arrays["runtimes"][a], want[label])
        assert np.all(arc.arrays["evals"][a] == np.array(DIMS)[None, :, None] * PER_DIM)
    assert want["fast"][..., -1].any() and not want["fast"].all()  # some targets, not all
    # the tables' fractions are those of the known runtimes
    d, budget = DIMS[1], PER_DIM * DIMS[1]
    rt = want["slow"][:, 1]
    assert arc.reached("slow", list(FUNCTIONS), d) == pytest.approx(np.mean(rt > 0))
    assert arc.reached("slow", list(FUNCTIONS), d, PER_DIM / 10) == pytest.approx(
        np.mean((rt > 0) & (rt <= budget / 10)))
    assert arc.solved("fast", 7, d) == int(np.sum(want["fast"][1, 1, :, -1] > 0))


def test_saved_twice_the_same_bytes_and_loaded_as_packed(tmp_path):
    folders, _ = _experiment(tmp_path)
    arc = _pack(folders)
    a = coco_results.save(arc, str(tmp_path / "a" / coco_results.FILE))
    b = coco_results.save(_pack(folders), str(tmp_path / "b" / coco_results.FILE))
    assert open(a, "rb").read() == open(b, "rb").read()
    back = coco_results.load(a)
    assert back.meta == arc.meta
    for k in coco_results.ARRAYS:
        np.testing.assert_array_equal(back.arrays[k], arc.arrays[k])


def test_altered_foreign_or_incomplete_data_is_refused(tmp_path):
    folders, _ = _experiment(tmp_path)
    path = coco_results.save(_pack(folders), str(tmp_path / "page" / coco_results.FILE))
    data = bytearray(open(path, "rb").read())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="bad.npz"):
        coco_results.load(str(bad))
    other = tmp_path / "other.npz"
    np.savez(other, runtimes=np.zeros(3))
    with pytest.raises(ValueError, match="not an edmo results archive"):
        coco_results.load(str(other))
    with pytest.raises(ValueError, match="no run of f1 D2 instance 4"):
        coco_results.pack(folders, PER_DIM, functions=FUNCTIONS, dims=DIMS,
                          instances=INSTANCES + (4,))
    with pytest.raises(ValueError, match="past the budget"):
        coco_results.pack(folders, PER_DIM // 2, functions=FUNCTIONS, dims=DIMS,
                          instances=INSTANCES)
    arc = _pack(folders)
    arrays = dict(arc.arrays, runtimes=arc.arrays["runtimes"][..., ::-1].copy())
    with pytest.raises(ValueError, match="smaller target reached before a larger"):
        coco_results.check(arrays, arc.meta, "planted")
    with pytest.raises(ValueError, match="not COCO bbob data"):
        coco_results.read_folder(str(tmp_path))


def test_edmo_report_rebuilds_the_tables_from_the_archive_alone(tmp_path, capsys):
    folders, want = _experiment(tmp_path)
    page = tmp_path / "page"
    path = coco_results.save(_pack(folders), str(page / coco_results.FILE))
    first = coco_results.write_report(coco_results.load(path), str(page))
    text = {p: open(p).read() for p in first}
    for label in folders:  # the archive alone: the COCO data is not needed
        for root, _, names in os.walk(folders[label]):
            for n in names:
                os.remove(os.path.join(root, n))
    assert cli.main(["report", str(page)]) == 0
    assert "bbob tables" in capsys.readouterr().out
    assert {p: open(p).read() for p in first} == text
    report = text[str(page / "report.md")]
    fast = _pack_fraction(want["fast"], DIMS.index(2))
    assert f"| fast | {fast:.2f} |" in report
    assert cli.main(["report", str(page), "--out", str(tmp_path / "elsewhere")]) == 0
    assert (tmp_path / "elsewhere" / "report.md").read_text() == report
    capsys.readouterr()
    assert cli.main(["report", str(page), "--partial", "--out", str(tmp_path / "no")]) == 2
    err = capsys.readouterr().err
    assert "--partial: options of a sweep's report" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


def _pack_fraction(rt, d_index):
    return float(np.mean(rt[:, d_index] > 0))


def test_coco_data_is_never_written_through_a_link(tmp_path):
    """A planted link in a COCO folder (to a folder or a file outside) is refused and
    nothing outside changes (the writer goes through experiments/files.py)."""
    rng = np.random.default_rng(0)
    run = coco.Run(1, 2, 1, 0.0, *_trace(rng, 2, 0.0, 0.1))
    outside = tmp_path / "outside"
    outside.mkdir()
    for planted in ("data_f1", "bbobexp_f1.info"):
        folder = tmp_path / f"exdata-{planted}"
        folder.mkdir()
        os.symlink(outside if planted == "data_f1" else outside / "x.info", folder / planted)
        with pytest.raises(ValueError, match="link"):
            coco.write(str(folder), "alg", [run])
        assert os.listdir(outside) == []
