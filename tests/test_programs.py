"""Compiling a sweep's programs ahead: same programs, same results, another order."""

import dataclasses
import threading

import numpy as np
import pytest

from edmo_jax.experiments import sweep as ex
from edmo_jax.experiments.programs import Programs
from test_experiment_helpers import cell_arrays, tiny_sweep


@dataclasses.dataclass(frozen=True)
class Job:
    program: str
    function: int

    @property
    def id(self):
        return f"{self.program}{self.function}"


CELLS = [Job("A", 1), Job("B", 1), Job("A", 2), Job("B", 2)]


def test_cells_whose_program_is_ready_go_first():
    release = threading.Event()
    compiled = []

    def compile_(cell):
        if cell.program == "B":
            assert release.wait(30), "B's compilation was never released"
        compiled.append(cell.program)
        return f"exe {cell.program}"

    order = []
    with Programs(CELLS, lambda c: c.program, compile_) as programs:
        for cell in programs.ready_first(CELLS):
            exe, seconds, first, _ = programs.get(cell)
            assert exe == f"exe {cell.program}" and first == f"{cell.program}1"
            assert (seconds > 0) == (cell.function == 1)  # counted once, on its first cell
            order.append(cell.id)
            if cell.id == "A2":  # B compiles while A's cells run
                release.set()
    assert order == ["A1", "A2", "B1", "B2"]
    assert compiled == ["A", "B"]  # each program once, in the order of first need


def test_without_ahead_the_order_and_compilation_are_on_demand():
    calls = []
    programs = Programs(CELLS, lambda c: c.program, lambda c: calls.append(c.id) or c.id,
                        ahead=False)
    order = []
    for cell in programs.ready_first(CELLS):
        order.append(programs.get(cell)[0])
        assert calls == sorted({c.program + "1" for c in CELLS[: CELLS.index(cell) + 1]})
    assert order == ["A1", "B1", "A1", "B1"] and calls == ["A1", "B1"]


def test_a_failed_compilation_raises_at_its_first_cell():
    def compile_(cell):
        if cell.program == "B":
            raise ValueError("B does not compile")
        return cell.program

    with Programs(CELLS, lambda c: c.program, compile_) as programs:
        assert programs.get(CELLS[0])[0] == "A"
        with pytest.raises(ValueError, match="B does not compile"):
            programs.get(CELLS[1])


def test_a_sweep_compiled_ahead_gives_the_same_cells(tmp_path):
    sweep = tiny_sweep(algorithms=("DMO", "PSO", "EDMO"))
    ahead = ex.run(sweep, str(tmp_path / "ahead"), progress=False)
    plain = ex.run(sweep, str(tmp_path / "plain"), progress=False, compile_ahead=False)
    a, b = cell_arrays(ahead.root), cell_arrays(plain.root)
    assert sorted(a) == sorted(b) and len(a) == 9
    for cell in a:
        for k in a[cell]:
            np.testing.assert_array_equal(a[cell][k], b[cell][k], err_msg=f"{cell}:{k}")
    cells = ahead.manifest["cells"]
    assert sum(c["compile_s"] > 0 for c in cells.values()) == 3  # one program per algorithm
    for c in cells.values():  # each program is counted on a cell of its own algorithm
        assert cells[c["compiled_by"]]["label"] == c["label"] and c["compile_wait_s"] >= 0
