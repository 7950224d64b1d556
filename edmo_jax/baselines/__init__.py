"""Every algorithm but DMO/EDMO, one module each, on the contract of
`edmo_jax.core.contract` (as `edmo_jax.edmo`): `Config`, `PHASES`, `State`, `Info`,
`init`, `step`, and from those `run(key, problem, config) -> loop.Result`, jit- and
vmap-able as `edmo.run`.

    from edmo_jax.baselines import cmaes
    res = jax.jit(cmaes.run)(key, problem, cmaes.Config(pop_size=50, max_iters=500))

`algorithms.BASELINES` lists them by name (docs/rivals.md says what each is and
which reference it follows); each is imported on demand.
"""
