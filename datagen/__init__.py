"""The world and the data it yields: scenes, houses, scans, ground truth, simulator, datasets.

World (import nothing of `navigator` or `model`): the category tables (`categories`), the
`Scene` type shared by procedural houses and imported scans (`scene`), the procedural
house generator (`layout`, `furniture`, `placement`, `furnish`, `houses`), the scan
importers (`scans`, `scans_mp3d`, `scans_sidecar`, `scan_scenes`), top-down rasterisation
(`topdown`), geodesic ground truth (`geodesic`), distance bins (`bins`), the camera model
(`camera`), ray casting (`raycast`), the simulator and its detector (`simulator`,
`detector`), figures (`draw`), statistics (`stats`) and the world benchmark
(`bench_world`).

Datasets: the Zarr store format (`store`, world-only) and the data-generation driver
(`generate`, `inspect_store`, `bench_data`), which runs the agent's mapper and exploration
policies from `navigator` in the world, as DESIGN.md's data flow has it.

May import: numpy, scipy, trimesh, embreex, scikit-fmm, opencv, zarr, matplotlib, tqdm
(and ray, optionally). Never `model`.
"""
