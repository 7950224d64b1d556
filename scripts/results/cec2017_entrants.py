"""Reference results of two CEC2017 competition entrants, from their own result files.

    python scripts/results/cec2017_entrants.py PATH/Collect_CEC2017_data > scripts/results/data/cec2017_entrants.json

PATH is a checkout of github.com/dgsotiropoulos/CEC-Benchmarks, which collects the
result files of the CEC2017 bound-constrained competition as published in
github.com/P-N-Suganthan/CEC2017-BoundContrained. For each D in (10, 30) and F in 1..30:

- jSO (Brest, Maucec & Boskovic, CEC 2017; entrant A01, a descendant of L-SHADE):
  mean and median over its 51 runs of the error after 10000 D evaluations (the last
  of the 14 checkpoints of `jSO_F_D.txt`), errors below 1e-8 counted as 0;
- LSHADE-cnEpSin (Awad, Ali & Suganthan, CEC 2017; entrant A11): the mean and median
  columns of the authors' `results_stat_D.txt` (best, worst, median, mean, std).

No paper table of plain L-SHADE (Tanabe & Fukunaga 2014) on CEC2017 could be
retrieved here; L-SHADE itself was not an entrant in 2017.
"""

import argparse
import json
import os
import sys

import numpy as np


def main(root):
    out = {"source": "CEC2017 competition result files (P-N-Suganthan/CEC2017-BoundContrained, "
                     "as collected in dgsotiropoulos/CEC-Benchmarks/Collect_CEC2017_data)"}
    for d in (10, 30):
        jso, cn = {}, {}
        for f in range(1, 31):
            with open(os.path.join(root, "A01", f"jSO_{f}_{d}.txt")) as fh:
                last = np.array([float(v) for v in fh.read().split("\n")[13].split()])
            last = np.where(last < 1e-8, 0.0, last)
            jso[f] = {"mean": float(last.mean()), "median": float(np.median(last)),
                      "runs": int(last.size)}
        with open(os.path.join(root, "A11", f"results_stat_{d}.txt")) as fh:
            stats = [[float(v) for v in line.split()] for line in fh if line.strip()]
        for f in range(1, 31):
            cn[f] = {"mean": stats[f - 1][3], "median": stats[f - 1][2]}
        out[f"D{d}"] = {"jSO": jso, "LSHADE-cnEpSin": cn}
    json.dump(out, sys.stdout, indent=1)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", help="the Collect_CEC2017_data folder of a CEC-Benchmarks checkout")
    main(ap.parse_args().root)
