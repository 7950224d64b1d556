"""Fixed-seed regression values of every EDMO preset and every baseline.

The runs are those of `reference_runs` (shared with test_edmo and test_baselines, so
they cost no extra compilation in a full session); their final best, evaluation count
and a few curve points are stored in tests/data/regression.json and checked: counts
exactly, values to 1e-9 relative plus 1e-8 of the run's initial best (another CPU's
vector instructions round differently; `reference_runs.SCALE_TOL`). A change here means the numbers an algorithm produces changed: if that is
intended (a new default, another random draw), regenerate the file deliberately with
`python scripts/regenerate_regression.py --write`, read what it prints, and commit the
file with the reason.
"""

import pytest

import reference_runs

CASES = reference_runs.cases()


def _stored():
    try:
        return reference_runs.load()
    except FileNotFoundError:
        return {}


STORED = _stored()


def test_stored_entries_are_the_current_algorithms():
    missing, stale = sorted(set(CASES) - set(STORED)), sorted(set(STORED) - set(CASES))
    assert not missing and not stale, (
        f"tests/data/regression.json is out of date (missing: {missing}, stale: {stale}); "
        f"run `{reference_runs.REGENERATE}` deliberately")


@pytest.mark.parametrize("name", sorted(CASES))
def test_regression_values(name):
    if name not in STORED:
        pytest.fail(f"no stored values for {name}; run `{reference_runs.REGENERATE}`")
    new = reference_runs.entry(CASES[name]())
    diff = reference_runs.differences(STORED[name], new)
    assert not diff, (
        f"{name} no longer reproduces its stored values:\n  " + "\n  ".join(diff) +
        f"\nIf the change is intended, run `{reference_runs.REGENERATE}` and commit "
        "tests/data/regression.json with the reason; otherwise the algorithm changed "
        "by accident.")
