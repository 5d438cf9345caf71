"""The agent: semantic mapping, exploration frontier, Fast Marching planner, policies.

Lives here: the SemExp-style mapper (`mapper`: depth + semantics + pose -> the 17-channel
map), the frontier and B_exp masks (`frontier`), the FMM planner (`planner`,
`planner_fields`, `planner_state`), the RandomExp and FrontierExp baselines
(`exploration`), the distance sources (`distance`: an export, or the ground truth for the
Oracle), the door classifier (`doors`), the PP / CF / DEF goal selection (`strategies`),
the Navigator itself (`agent`), and the evaluator: episode lists (`episodes`), the episode
loop and the methods (`runner`), the suite driver and command line (`evaluate`), the
statistics and tables (`report`), per-episode figures and MP4 (`figures`) and the latency
benchmark (`bench_nav`).

May import: numpy, scipy, opencv, scikit-fmm, torch (inference only), `datagen` (the world
and its simulator, for the evaluator), and the Lightning-free parts of `model` (network,
export loader). Never imports Lightning.
"""
