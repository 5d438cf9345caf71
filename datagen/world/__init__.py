"""The world: what exists, independent of any agent.

Categories (`categories`), the `Scene` type shared by procedural houses and imported scans
(`scene`, `geometry`), the procedural house generator (`layout` -> `furniture`,
`placement`, `furnish` -> `houses`), the scan importers (`scans`, `scans_mp3d`,
`scans_sidecar`, `scan_scenes`, `mappings/category_map.tsv`), top-down rasterisation
(`topdown`), geodesic ground truth (`geodesic`) and its bins (`bins`), the camera
(`camera`), ray casting (`raycast`), the simulator and its detector (`simulator`,
`detector`), pictures and statistics of houses (`draw`, `stats`) and the world benchmark
(`bench_world`).

May import: `datagen.spec` and third-party libraries. Never `datagen.explore`,
`datagen.dataset`, `model` or `navigator`.
"""
