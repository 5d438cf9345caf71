"""The world: scenes, procedural houses, scan import, top-down ground truth, distances.

Lives here: the category tables (`categories`), the `Scene` type shared by procedural houses
and imported scans (`scene`), the procedural house generator (`layout`, `furniture`,
`furnish`, `houses`), the scan importers (`scans`), top-down rasterisation (`topdown`),
geodesic ground-truth distance (`geodesic`), distance bins (`bins`), figures (`draw`),
statistics (`stats`) and the world benchmark (`bench_world`).

May import: numpy, scipy, trimesh, scikit-fmm, opencv, matplotlib. Never `navigator` or
`model`: the world knows nothing of the agent or of training.
"""
