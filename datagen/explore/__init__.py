"""Exploration, as SemExp does it: what data generation runs and the navigator builds on.

The semantic mapper (`mapper`: depth + semantics + pose -> the 17-channel map), the
frontier and B_exp (`frontier`), the Fast Marching planner (`planner`, `planner_fields`,
`planner_state`) and the RandomExp and FrontierExp policies (`exploration`). The discrete
actions are `datagen.spec`'s.

May import: `datagen.spec`, `datagen.world` (camera, grids, FMM helpers). Never
`datagen.dataset`, `model` or `navigator`.
"""
