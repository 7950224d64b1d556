"""Transcribe the paper's Tables 2, 5, 6 and 7 into edmo_jax/experiments/paper_tables.py.

    python scripts/transcribe_paper_tables.py [paper.txt]          # print the module
    python scripts/transcribe_paper_tables.py [paper.txt] --write  # rewrite it

The input (default ../shared/seed/000_c3395bbc0ff9b26d.txt next to the repository, or
$EDMO_PAPER_TEXT) is the markdown text of the EDMO paper (Yu et al.). Each table is a
caption line "Table N. ..." followed by one or more markdown tables (the paper splits
Tables 5-7 in two halves, F1-F16 and F17-F30), with rows "| CEC2017-F1 | Ave | ... |",
"|  | Std | ... |", and, under Tables 5-7, "Friedman average" and "Overall Rank".
Bold marks (**x**) are dropped; every number is kept as printed (5 significant digits).
The parse refuses anything unexpected (a header that changes between halves, a row of
the wrong width, an Ave without its Std, a column it cannot name) rather than guess.
"""

from __future__ import annotations

import os
import re
import sys
import textwrap
from pathlib import Path
from typing import Dict, List, Tuple

ROOT = Path(__file__).resolve().parents[1]
PAPER_NAME = "000_c3395bbc0ff9b26d.txt"
MODULE = ROOT / "edmo_jax" / "experiments" / "paper_tables.py"

# The paper's column names -> our labels (edmo_jax.experiments.protocols.PAPER_ALGORITHMS;
# CO_DWO is transcribed although we have no implementation of it).
LABELS = {"CMA_ES": "CMA-ES", "LSHADE": "L-SHADE", "LSHADE_cnEpSin": "LSHADE-cnEpSin",
          **{a: a for a in ("QANA", "SMO", "IAO", "GSA", "IPO", "MSMA", "GWCA", "OMA", "DMO",
                            "CO_DWO", "BDMSAO", "EDMO")}}
PEEP = re.compile(r"^EDMO \(\*peep\*=(\d)\)$")

# (table number, module variable, suite, dimension). Table 2's caption names no suite
# or dimension: its text (Section 5.1) says CEC2017 at d = 30.
TABLES = ((2, "PEEP_CEC2017_D30", "cec2017", 30), (5, "CEC2017_D30", "cec2017", 30),
          (6, "CEC2017_D100", "cec2017", 100), (7, "CEC2020_D10", "cec2020", 10))
NUMBER = re.compile(r"^-?\d+(\.\d+)?E[+-]\d+$")


def default_paper() -> Path:
    env = os.environ.get("EDMO_PAPER_TEXT")
    if env:
        return Path(env)
    for base in (ROOT.parent, ROOT.parent.parent, Path("/work")):
        p = base / "shared" / "seed" / PAPER_NAME
        if p.exists():
            return p
    return ROOT.parent / "shared" / "seed" / PAPER_NAME


def _label(column: str) -> str:
    m = PEEP.match(column)
    if m:
        return f"EDMO[peep={m.group(1)}]"
    if column not in LABELS:
        raise ValueError(f"unknown column {column!r}; known: {sorted(LABELS)}")
    return LABELS[column]


def _cells(line: str) -> List[str]:
    return [c.strip().replace("**", "") for c in line.strip().strip("|").split("|")]


def _number(text: str, where: str) -> float:
    if not NUMBER.match(text):
        raise ValueError(f"{where}: not a number in the paper's format: {text!r}")
    return float(text)


def table_lines(lines: List[str], number: int) -> List[Tuple[int, str]]:
    """(1-based line number, text) of the markdown rows under the caption "Table N.",
    up to the first line that is neither blank nor a table row."""
    starts = [i for i, s in enumerate(lines) if s.startswith(f"Table {number}. ")]
    if len(starts) != 1:
        raise ValueError(f"expected one caption 'Table {number}.', found {len(starts)}")
    out = []
    for i in range(starts[0] + 1, len(lines)):
        s = lines[i].strip()
        if s.startswith("|"):
            out.append((i + 1, s))
        elif s:
            break
    return out


def parse_table(lines: List[str], number: int, suite: str) -> dict:
    """{"values": {label: {F: (Ave, Std)}}, "friedman": {row name: {label: value}},
    "lines": {(label, F): line of its Ave}} of Table `number`."""
    header = None
    values: Dict[str, Dict[int, tuple]] = {}
    friedman: Dict[str, Dict[str, float]] = {}
    where_ave: Dict[tuple, int] = {}
    pending = None  # (function, [Ave of each column], line) until its Std row
    prefix = f"{suite.upper()}-F"
    for n, line in table_lines(lines, number):
        cells = _cells(line)
        if set("".join(cells)) <= set("-: "):
            continue  # the |---|---| separator
        if cells[:2] == ["ID", "Metric"]:
            labels = [_label(c) for c in cells[2:]]
            if header is not None and labels != header:
                raise ValueError(f"line {n}: Table {number}'s header changes: {labels}")
            header = labels
            continue
        if header is None or len(cells) != 2 + len(header):
            raise ValueError(f"line {n}: Table {number}: expected {2 + len(header or [])} "
                             f"cells, got {len(cells)}")
        name, metric, row = cells[0], cells[1], cells[2:]
        if name in ("Friedman average", "Overall Rank"):
            cast = float if name == "Friedman average" else int
            friedman[name] = {a: cast(v) for a, v in zip(header, row)}
        elif metric == "Ave" and name.startswith(prefix):
            if pending is not None:
                raise ValueError(f"line {n}: F{pending[0]}'s Ave has no Std row")
            f = int(name[len(prefix):])
            pending = (f, [_number(v, f"line {n}") for v in row], n)
        elif metric == "Std" and name == "" and pending is not None:
            f, aves, n_ave = pending
            for a, ave, v in zip(header, aves, row):
                if f in values.setdefault(a, {}):
                    raise ValueError(f"line {n_ave}: F{f} appears twice in Table {number}")
                values[a][f] = (ave, _number(v, f"line {n}"))
                where_ave[a, f] = n_ave
            pending = None
        else:
            raise ValueError(f"line {n}: Table {number}: unexpected row {cells[:2]}")
    if pending is not None:
        raise ValueError(f"Table {number}: F{pending[0]}'s Ave has no Std row")
    return {"values": values, "friedman": friedman, "lines": where_ave}


def parse(text: str) -> Dict[int, dict]:
    """Every table of `TABLES`: {number: parse_table(...) plus "suite", "dim", "name"}."""
    lines = text.splitlines()
    out = {}
    for number, name, suite, dim in TABLES:
        out[number] = dict(parse_table(lines, number, suite), suite=suite, dim=dim, name=name)
    return out


# ------------------------------------------------------------------- the module text
DOCSTRING = '''"""The paper's published numbers, Tables 2, 5, 6 and 7 (data only).

Generated by scripts/transcribe_paper_tables.py from the paper's markdown text
(Yu et al., EDMO; ../shared/seed/000_c3395bbc0ff9b26d.txt): do not edit by hand, rerun
the script (tests/test_paper_tables.py checks the two agree). Values are the best
fitness f (not the error f - f*), mean (Ave) and standard deviation (Std) over 30 runs,
N = 50, T = 500, as printed (5 significant digits). Keys: our algorithm labels
(protocols.PAPER_ALGORITHMS; the paper's CMA_ES, LSHADE, LSHADE_cnEpSin are CMA-ES,
L-SHADE, LSHADE-cnEpSin; CO_DWO, which we could not identify, is transcribed too).
`FRIEDMAN` holds the Friedman average and overall rank printed under Tables 5-7 (among
the paper's 15 algorithms). The error of a paper value is Ave - f*, with f* the
suite's optimum from the problem registry (report.paper_comparison).

Known problems of these tables (../shared/docs/paper-notes.md), kept as printed:
- Table 2 and Table 5 disagree on EDMO in the same setting (peep = 2, CEC2017 D = 30):
  F1 5.3879E+05 in Table 2 against 2.7061E+03 in Table 5.
- Table 6 (D = 100): the rows printed as F27-F30 repeat those of F1, F3, F4 and F5
  value for value. The whole table looks shifted by five functions: the row printed
  as F1 (about 6.3E+02, CMA-ES std 0.47) reads like F6 (optimum 600), F3 like F7, and
  so on, so F1-F5 of D = 100 are probably missing; its errors Ave - f* are not reliable.
- Table 7 (CEC2020 D = 10): F1 (about 2.5E+03 to 2.7E+03) is far from that function's
  optimum of 100, and F1 and F2 look like copies of the F9 and F10 rows' magnitudes
  (optima 2400 and 2500), so their errors are not reliable either.
Treat every value as indicative.
"""
'''


NOTES = {
    "Table 2": "Table 2 and Table 5 disagree on EDMO (peep = 2): F1 5.3879E+05 against "
               "2.7061E+03.",
    "Table 6": "Table 6's rows F27-F30 repeat F1, F3, F4 and F5, and its rows look shifted "
               "by five functions (the row printed as F1 reads like F6): its D = 100 values "
               "are not reliable.",
    "Table 7": "Table 7's CEC2020 F1 and F2 (about 2.7E+03 and 2.9E+03) are far from their "
               "optima 100 and 1100: those two rows are not reliable.",
}

# Table 6: every row (shifted, F27-F30 duplicated); Table 7: F1 and F2.
SUSPECT = {"Table 6": (1,) + tuple(range(3, 31)), "Table 7": (1, 2)}


def _dict_text(values: Dict[str, Dict[int, tuple]]) -> str:
    out = ["{"]
    for label, by_f in values.items():
        out.append(f"    {label!r}: {{")
        items = [f"{f}: ({a!r}, {s!r})," for f, (a, s) in sorted(by_f.items())]
        out += _packed(items, "        ")
        out.append("    },")
    out.append("}")
    return "\n".join(out)


def _packed(items: List[str], indent: str, width: int = 96) -> List[str]:
    """`items` joined by spaces into lines of at most `width` characters."""
    lines = [indent]
    for item in items:
        if len(lines[-1]) > len(indent) and len(lines[-1]) + 1 + len(item) > width:
            lines.append(indent)
        lines[-1] += ("" if lines[-1] == indent else " ") + item
    return lines


def render(tables: Dict[int, dict]) -> str:
    """The text of edmo_jax/experiments/paper_tables.py."""
    captions = {2: "Table 2: EDMO with peep in 1..4 on CEC2017, D = 30.",
                5: "Table 5: CEC2017, D = 30.  {label: {function: (Ave, Std)}}",
                6: "Table 6: CEC2017, D = 100 (see the docstring: its rows look shifted).",
                7: "Table 7: CEC2020, D = 10 (see the docstring on F1 and F2)."}
    parts = [DOCSTRING]
    for number in (5, 6, 7, 2):
        t = tables[number]
        parts.append(f"# {captions[number]}\n{t['name']} = {_dict_text(t['values'])}\n")
    fr = ["# Friedman average and overall rank printed under Tables 5-7 (out of 15 algorithms).",
          "FRIEDMAN = {"]
    for number in (5, 6, 7):
        t = tables[number]
        fr.append(f"    ({t['suite']!r}, {t['dim']}): {{")
        for row, by_label in t["friedman"].items():
            fr.append(f"        {row!r}: {{")
            fr += _packed([f"{a!r}: {v!r}," for a, v in by_label.items()], "            ")
            fr.append("        },")
        fr.append("    },")
    fr.append("}")
    parts.append("\n".join(fr) + "\n")
    keyed = "\n".join(f"    ({tables[n]['suite']!r}, {tables[n]['dim']}): "
                      f"(\"Table {n}\", {tables[n]['name']})," for n in (5, 6, 7))
    parts.append(f"TABLES = {{\n{keyed}\n}}\n")
    parts.append("# Tables of a preset rather than of a (suite, dimension).\n"
                 "TABLES_BY_PRESET = {\n"
                 f"    \"paper-peep\": (\"Table 2\", {tables[2]['name']}),\n}}\n")
    notes = ["# One line per table on what makes its errors unreliable (see the docstring).",
             "NOTES = {"]
    for name, note in NOTES.items():
        notes.append(f"    {name!r}: (")
        notes += [f"        {line!r}" for line in textwrap.wrap(note, 80, drop_whitespace=False)]
        notes.append("    ),")
    notes.append("}")
    parts.append("\n".join(notes) + "\n")
    suspect = ["# The functions whose printed rows are suspect (report.paper_comparison shows them",
               "# but leaves them out of its agreement counts).", "SUSPECT = {"]
    for name, fns in SUSPECT.items():
        suspect += [f"    {name!r}: ("] + _packed([f"{f}," for f in fns], "        ") + ["    ),"]
    suspect.append("}")
    parts.append("\n".join(suspect) + "\n")
    return "\n\n".join(parts)


def main(argv: List[str]) -> int:
    args = [a for a in argv if a != "--write"]
    path = Path(args[0]) if args else default_paper()
    text = render(parse(path.read_text(encoding="utf-8")))
    if "--write" in argv:
        MODULE.write_text(text)
        print(f"wrote {MODULE}")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
