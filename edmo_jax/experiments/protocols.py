"""Named sweeps: the paper's experiments, and the embedded default of `edmo run`.

    from edmo_jax.experiments import protocols, sweep as experiment
    sweep = protocols.get("paper-cec2020-d10")            # a experiment.Sweep
    sweep = protocols.get("paper-cec2017-d30", runs=5)    # fields can be overridden

Paper protocol (Section 5): N = 50, T = 500 iterations, 30 runs, every algorithm
of Tables 5-7 in the paper's column order (`PAPER_ALGORITHMS`), all but CO_DWO,
which could not be identified (docs/rivals.md). `edmo run` and the studies keep
the general-purpose baselines (`RUN_BASELINES`): the paper's rivals include MSMA,
whose local search spends about 239000 evaluations a run (docs/rivals.md).

CEC-budget protocol (`cec-budget-*`): the same algorithms, and EDMO-guided beside
EDMO as printed, each given the CEC budget, 10000 D evaluations a run (N = 50, 30
runs, seed 0): every run spends exactly that many and reads each `t/T` schedule as
evaluations spent / budget, so no algorithm is cut short. Its seeds are the paper
presets' (they depend on the problem and the run only), so its cells pair with
theirs.
"""

from __future__ import annotations

from typing import Callable, Dict, Tuple

from edmo_jax import algorithms
from edmo_jax.experiments.spec import Budget, Sweep

PAPER_BUDGET = Budget(pop_size=50, max_iters=500)
CEC_BUDGET = Budget(pop_size=50, evals_per_dim=10000)
PAPER_RUNS = 30
# Tables 5-7's columns, in order (CO_DWO left out: not identified).
PAPER_ALGORITHMS = ("QANA", "SMO", "IAO", "CMA-ES", "L-SHADE", "LSHADE-cnEpSin", "GSA", "IPO",
                    "MSMA", "GWCA", "OMA", "DMO", "BDMSAO", "EDMO")
RUN_BASELINES = ("CMA-ES", "L-SHADE", "LSHADE-cnEpSin", "GSA", "PSO", "DE", "GD-Adam")
# Table 4's single-strategy variants, and the pairs its text discusses (Section 5.3).
ABLATION = ("EDMO", "DMO", "LDMO", "DDMO", "BDMO", "LDDMO", "LBDMO", "DBDMO")
PEEP = tuple(f"EDMO[peep={p}]" for p in (1, 2, 3, 4))

# `edmo run`: EDMO, DMO and the general-purpose baselines, CEC2020 at D = 10, 30 runs,
# sized to finish in minutes on a 2-core machine, compilation included (its time:
# docs/benchmarks.md): N = 30 and T = 200 instead of the paper's N = 50, T = 500.
RUN_BUDGET = Budget(pop_size=30, max_iters=200)


def _present(names) -> Tuple[str, ...]:
    have = algorithms.available()
    return tuple(n for n in names if n in have)


def paper_algorithms() -> Tuple[str, ...]:
    return _present(PAPER_ALGORITHMS)


def run_algorithms() -> Tuple[str, ...]:
    return ("EDMO", "DMO") + _present(RUN_BASELINES)


def _paper(suite: str, dim: int, name: str, algos=None, reference: str = "EDMO",
           budget: Budget = PAPER_BUDGET) -> Sweep:
    return Sweep(suite=suite, dims=(dim,), algorithms=algos or paper_algorithms(),
                 runs=PAPER_RUNS, budget=budget, seed=0, name=name, reference=reference)


def cec_budget_algorithms() -> Tuple[str, ...]:
    """The paper's algorithms (EDMO as printed among them) and EDMO-guided last."""
    return paper_algorithms() + ("EDMO-guided",)


def _cec_budget(suite: str, dim: int) -> Sweep:
    return _paper(suite, dim, f"cec-budget-{suite}-d{dim}", cec_budget_algorithms(),
                  budget=CEC_BUDGET)


PRESETS: Dict[str, Tuple[str, Callable[[], Sweep]]] = {
    "paper-cec2017-d30": ("Table 5: CEC2017 F1, F3-F30, D = 30, paper's algorithms",
                          lambda: _paper("cec2017", 30, "paper-cec2017-d30")),
    "paper-cec2017-d100": ("Table 6: CEC2017 F1, F3-F30, D = 100, paper's algorithms",
                           lambda: _paper("cec2017", 100, "paper-cec2017-d100")),
    "paper-cec2020-d10": ("Table 7: CEC2020 F1-F10, D = 10, paper's algorithms",
                          lambda: _paper("cec2020", 10, "paper-cec2020-d10")),
    "paper-ablation": ("Table 4: EDMO, DMO, LDMO, DDMO, BDMO and the pairs on CEC2017, D = 30",
                       lambda: _paper("cec2017", 30, "paper-ablation", ABLATION)),
    "paper-peep": ("Table 2: EDMO with peep = 1, 2, 3, 4 on CEC2017, D = 30",
                   lambda: _paper("cec2017", 30, "paper-peep", PEEP, "EDMO[peep=2]")),
    "cec-budget-cec2017-d30": ("CEC2017 F1, F3-F30, D = 30, paper's algorithms and "
                               "EDMO-guided, 10000 D evaluations each",
                               lambda: _cec_budget("cec2017", 30)),
    "cec-budget-cec2020-d10": ("CEC2020 F1-F10, D = 10, paper's algorithms and EDMO-guided, "
                               "10000 D evaluations each",
                               lambda: _cec_budget("cec2020", 10)),
    "run": ("`edmo run`: EDMO, DMO and the baselines on CEC2020, D = 10, 30 runs, N = 30, "
            "T = 200", lambda: Sweep(suite="cec2020", dims=(10,), algorithms=run_algorithms(),
                                     runs=30, budget=RUN_BUDGET, seed=0, name="edmo run",
                                     reference="EDMO")),
}


def _fields(sweep: Sweep) -> dict:
    import dataclasses
    return {f.name: getattr(sweep, f.name) for f in dataclasses.fields(sweep)}


def names() -> Tuple[str, ...]:
    return tuple(PRESETS)


def describe() -> str:
    return "\n".join(f"  {n:20s} {d}" for n, (d, _) in PRESETS.items())


def get(name: str, **overrides) -> Sweep:
    """The preset `name` as a Sweep, with `overrides` of its fields."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid presets: {list(PRESETS)}")
    sweep = PRESETS[name][1]()
    if overrides:
        sweep = Sweep(**{**_fields(sweep), **overrides})
    return sweep
