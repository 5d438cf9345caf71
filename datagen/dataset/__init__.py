"""The dataset stage: random exploration in the world -> (local map, GT distance) pairs.

The Zarr v3 store format (`store`), the per-shard manifests and their checks
(`integrity`), the generator with local-process and Ray back ends (`generate`), its lock,
worker lifetime and atomic store creation (`lock`), the summary of a run (`summary`),
inspection and verification of a store (`inspect_store`) and the data benchmark
(`bench_data`).

May import: `datagen.spec`, `datagen.world`, `datagen.explore`. Never `model` or
`navigator`.
"""
