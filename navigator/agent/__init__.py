"""The agent: it sees observations and an export, never the world's ground truth.

Observation parsing and checks (`observation`), whether an export fits the navigator's
maps and camera (`compat`), where the distance map comes from (`distance`: an
export), the door classifier protocol (`doors`), PP / CF / DEF goal selection
(`strategies`), the goal object's votes and trust (`targets`), the stall fallback
(`stall`), the Navigator's validated configuration (`config`), the Navigator (`navigator`:
reset(goal) / act(observation)) and its per-step record, what an evaluator reads of it
(`record`).

May import: `datagen.spec`, `datagen.world` (camera, categories, bins, grids),
`datagen.explore` (mapper, frontier, planner, exploration), `model.export`. Never
`navigator.eval`.
"""
