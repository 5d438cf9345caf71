"""The bottom layer: the world, the exploration that data generation runs, and the dataset.

- `datagen.spec`: the numbers of DESIGN.md section 2 (map, camera, agent, categories,
  partition) in one frozen dataclass that every layer reads, and the one comparison of a
  recorded spec with the running one.
- `datagen.world`: scenes (procedural houses and imported scans), top-down ground truth,
  geodesic distance and its bins, the camera, the ray-cast simulator and its detector.
- `datagen.explore`: the SemExp-style agent machinery the world is explored with: the
  semantic mapper, the frontier and B_exp, the Fast Marching planner, RandomExp and
  FrontierExp.
- `datagen.dataset`: the Zarr store format, data generation, inspection, its benchmark.
- `datagen.stage_cli`: the one command-line style of every stage's `main()` (jsonargparse,
  YAML `--config`, defaults in `--help`, the resolved settings saved beside the outputs);
  at the bottom so that every layer's stages use it.

May import: numpy, scipy, trimesh, embreex, scikit-fmm, opencv, zarr, matplotlib, tqdm,
jsonargparse (and ray, optionally). Never `model` or `navigator` (the import-linter
contract in pyproject.toml refuses it).
"""
