"""The experiment layer: host code over the arrays the algorithms return.

- `sweep`: algorithms x problems x dimensions x runs, resumable cell by cell
  (`Sweep`, `Budget`, `run`, `load`); the front door to `spec` (what a sweep is,
  its seeds), `bundling` (problems sharing one program), `store` (the results
  directory), `provenance` (the code's versions), `execute` (running the cells)
  and `results` (reading them back).
- `programs`, `claims`, `distributed`: the cells' compiled programs, workers
  sharing a directory, the runs axis over devices and `jax.distributed` hosts.
- `protocols`: named sweeps (the paper's protocols, `edmo run`'s default study).
- `archive`: a results directory in one small file, from which reports are built.
- `stats`, `report` (`report_tables`, `paper_comparison`), `plots`: the paper's
  statistics, tables and figures.
- `paper_tables`: the paper's own published values, for comparison.

Nothing here is imported by an algorithm; `edmo_jax.studies` build on this layer.
"""
