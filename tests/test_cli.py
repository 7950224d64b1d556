"""`edmo` smoke tests at tiny settings (in-process, no compilation cache)."""

import json
import os
import warnings

import jax
import pytest

from edmo_jax import cli
from edmo_jax.experiments import protocols, sweep as ex
from test_experiment_helpers import tiny_sweep

TINY = ["--suite", "tiny", "--dims", "3", "--algorithms", "PSO", "--runs", "3", "--pop", "6",
        "--iters", "4", "--seed", "7", "--no-compile-cache", "-q"]


@pytest.mark.parametrize("argv", [[], ["run"], ["bench"], ["ablation"], ["report"],
                                  ["engineering"], ["uav"]])
def test_help_everywhere(argv, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(argv + ["--help"])
    assert e.value.code == 0
    assert "usage: edmo" in capsys.readouterr().out


def test_no_command_prints_help(capsys):
    assert cli.main([]) == 2  # bare `edmo` is a usage error
    assert "bench" in capsys.readouterr().err


def test_bad_names_list_valid_ones(tmp_path, capsys):
    assert cli.main(["bench", "--preset", "nope", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "unknown preset 'nope'" in err and "paper-cec2020-d10" in err
    argv = TINY.copy()
    argv[argv.index("PSO")] = "NOPE"
    assert cli.main(["bench"] + argv + ["--out", str(tmp_path / "b")]) == 2
    assert "unknown algorithm 'NOPE'; valid:" in capsys.readouterr().err
    assert cli.main(["bench", "--suite", "nosuite", "--dims", "3", "--algorithms", "PSO",
                     "--out", str(tmp_path / "c"), "--no-compile-cache"]) == 2
    assert "valid suites" in capsys.readouterr().err
    assert not any((tmp_path / d).exists() for d in "abc")


def test_bench_report_and_refusal(tmp_path, capsys):
    out = str(tmp_path / "bench")
    assert cli.main(["bench"] + TINY + ["--out", out, "--no-plots"]) == 0
    assert os.path.exists(os.path.join(out, "report.md"))
    assert os.path.exists(os.path.join(out, "tables", "summary_D3.tex"))
    spec = json.load(open(os.path.join(out, "manifest.json")))["spec"]
    assert spec == tiny_sweep(algorithms=("PSO",)).spec()
    os.remove(os.path.join(out, "report.md"))
    assert cli.main(["report", out, "--formats", "png"]) == 0
    assert os.path.exists(os.path.join(out, "report.md"))
    assert os.path.exists(os.path.join(out, "plots", "box_D3.png"))
    capsys.readouterr()
    argv = TINY.copy()
    argv[argv.index("--runs") + 1] = "4"
    assert cli.main(["bench"] + argv + ["--out", out]) == 2
    err = capsys.readouterr().err
    assert "different sweep" in err and "runs: directory has 3, this sweep has 4" in err


def test_run_uses_embedded_default(tmp_path, monkeypatch):
    default = protocols.get("run")
    assert default.suite == "cec2020" and default.dims == (10,) and default.runs == 30
    assert [a.label for a in default.algorithms][:2] == ["EDMO", "DMO"]
    tiny = tiny_sweep(algorithms=("PSO",), name="edmo run")
    monkeypatch.setitem(protocols.PRESETS, "run", ("tiny", lambda: tiny))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "--no-compile-cache", "-q", "--no-plots"]) == 0
    res = ex.load(str(tmp_path / cli.DEFAULT_OUT))
    assert res.labels == ("PSO",) and res.runs == 3
    assert os.path.exists(tmp_path / cli.DEFAULT_OUT / "report.md")


def test_presets():
    assert set(protocols.names()) >= {"paper-cec2017-d30", "paper-cec2017-d100",
                                    "paper-cec2020-d10", "paper-ablation", "paper-peep"}
    s = protocols.get("paper-cec2017-d30")
    assert (s.suite, s.dims, s.runs, s.budget) == ("cec2017", (30,), 30, ex.Budget(50, 500))
    # Tables 5-7's columns in the paper's order (CO_DWO not identified), EDMO the reference
    assert [a.label for a in s.algorithms] == list(protocols.PAPER_ALGORITHMS)
    assert s.reference_label == "EDMO"
    assert s.resolved_functions() == (1,) + tuple(range(3, 31))
    ab = protocols.get("paper-ablation")
    assert [a.label for a in ab.algorithms] == ["EDMO", "DMO", "LDMO", "DDMO", "BDMO", "LDDMO", "LBDMO",
                                                "DBDMO"]
    peep = protocols.get("paper-peep")
    assert [dict(a.options)["peep"] for a in peep.algorithms] == [1, 2, 3, 4]
    assert peep.reference_label == "EDMO[peep=2]"
    assert protocols.get("paper-cec2020-d10", runs=2).runs == 2


# One vocabulary: the same flags, with the same syntax, for every sweep subcommand.
SHARED = ["--pop", "7", "--runs", "3", "--algorithms", "PSO", "P2=PSO[c1=1.5]", "--seed", "5",
          "--float32", "--no-compile-cache", "-q"]
OWN = {"run": [], "bench": ["--suite", "tiny", "--dims", "3"], "ablation": [],
       "engineering": ["--problems", "spring", "3"], "uav": ["--scenario", "both"]}
# (flags, the budget fields they set; an evaluation budget leaves the iterations unused)
BUDGETS = [(["--iters", "9"], dict(pop_size=7, max_iters=9, max_evals=None, evals_per_dim=None)),
           (["--evals", "90"], dict(pop_size=7, max_evals=90, evals_per_dim=None)),
           (["--evals-per-dim", "30"], dict(pop_size=7, max_evals=None, evals_per_dim=30))]


@pytest.mark.parametrize("command", sorted(OWN))
@pytest.mark.parametrize("budget, expected", BUDGETS, ids=["iters", "evals", "evals-per-dim"])
def test_every_subcommand_parses_the_shared_flags(command, budget, expected, tmp_path):
    out = str(tmp_path / "out")
    args = cli.build_parser().parse_args([command, *OWN[command], *SHARED, *budget,
                                          "--out", out])
    sweep = args.make_sweep(args)
    labels = [a.label for a in sweep.algorithms]
    assert labels[-2:] == ["PSO", "P2"] and sweep.algorithms[-1].options == (("c1", 1.5),)
    assert labels == (["EDMO", "PSO", "P2"] if command == "ablation" else ["PSO", "P2"])
    assert (sweep.runs, sweep.seed, args.out, args.float32) == (3, 5, out, True)
    assert {k: getattr(sweep.budget, k) for k in expected} == expected
    if command == "engineering":
        assert sweep.functions == (2, 3) and sweep.suite == "engineering"
    if command == "uav":
        assert sweep.functions == (1, 2) and sweep.suite == "uav"


class Ran(Exception):
    pass


@pytest.mark.parametrize("command", sorted(OWN))
def test_float32_is_honoured_everywhere(command, tmp_path, monkeypatch):
    """`--float32` reaches the sweep of every subcommand (x64 off when it runs, and
    recorded in its spec); the studies warn that they are meant for float64."""
    seen = {}

    def fake_run(sweep, out, **kw):
        seen.update(x64=jax.config.jax_enable_x64, spec=sweep.spec(), out=out)
        raise Ran

    monkeypatch.setattr(ex, "run", fake_run)
    out = str(tmp_path / "out")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pytest.raises(Ran):
                cli.main([command, *OWN[command], *SHARED, "--iters", "4", "--out", out])
    finally:
        jax.config.update("jax_enable_x64", True)  # conftest's setting, for the others
    assert seen["x64"] is False and seen["spec"]["x64"] is False and seen["out"] == out
    float32_warned = any("float32" in str(w.message) for w in caught)
    assert float32_warned == (command in ("engineering", "uav"))
