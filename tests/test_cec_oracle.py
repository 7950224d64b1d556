"""CEC2017/CEC2020 against values computed by the organisers' reference C code.

tests/data/cec_reference.json is a copy of ../shared/oracle/cec_reference.json: cases
{suite, function, dim, x, f}; the first point of each case is the shift vector. Every
value must match to a relative error of 1e-9 in float64 (NaN where the C code gives NaN:
CEC2020 F7 at D = 5).
"""

import json
from pathlib import Path

import numpy as np
import pytest

import fast_compile
import problems
from problems.cec import cec2020

CASES = json.loads((Path(__file__).parent / "data" / "cec_reference.json").read_text())


@fast_compile.jit  # to 1e-9 of the C code, not to the last bit
def _evaluate(problem, x):
    return problem(x)


@pytest.mark.parametrize(
    "case", CASES, ids=[f"{c['suite']}-F{c['function']}-D{c['dim']}" for c in CASES]
)
def test_matches_reference_c_code(case):
    key = (case["function"], case["dim"])
    if case["suite"] == "cec2020" and key in cec2020.UNDEFINED:  # make() refuses it
        with pytest.raises(ValueError, match="NaN at every point"):
            problems.make(case["suite"], *key)
        p = cec2020.build(*key)  # and the builder still matches the C code: NaN
    else:
        p = problems.make(case["suite"], case["function"], dim=case["dim"])
    x = np.array(case["x"], dtype=np.float64)
    ref = np.array([np.nan if v is None else v for v in case["f"]], dtype=np.float64)
    f = np.asarray(_evaluate(p, x))
    assert f.dtype == np.float64
    np.testing.assert_array_equal(np.isnan(f), np.isnan(ref))
    ok = ~np.isnan(ref)
    rel = np.abs(f[ok] - ref[ok]) / np.abs(ref[ok])
    assert np.all(rel <= 1e-9), (rel, f, ref)


def test_oracle_covers_both_suites():
    seen = {(c["suite"], c["dim"]) for c in CASES}
    assert {("cec2017", 10), ("cec2017", 30), ("cec2020", 5), ("cec2020", 20)} <= seen
