"""The agent: semantic mapping, exploration frontier, Fast Marching planner, policies.

Lives here (issues 3 and 5): the SemExp-style mapper (depth + semantics + pose -> the
17-channel map), the frontier and B_exp masks, the FMM planner, the RandomExp and
FrontierExp baselines, the PP / CF / DEF strategies over a loaded model export, and the
evaluator that owns the episode loop and the metrics (success rate, SPL).

May import: numpy, scipy, opencv, scikit-fmm, torch (inference only), `datagen` (the world
and its simulator, for the evaluator), and the Lightning-free parts of `model` (network,
export loader). Never imports Lightning.
"""
