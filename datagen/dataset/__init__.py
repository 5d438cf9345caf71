"""The dataset stage: random exploration in the world -> (local map, GT distance) pairs.

The Zarr v3 store format (`store`), the generator with local-process and Ray back ends
(`generate`), the summary of a run (`summary`), inspection of a store (`inspect_store`)
and the data benchmark (`bench_data`).

May import: `datagen.spec`, `datagen.world`, `datagen.explore`. Never `model` or
`navigator`.
"""
