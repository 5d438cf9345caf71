"""The top layer: the agent that consumes an export, and its evaluation.

- `navigator.agent`: the thin agent: observations, distance sources (an export), door
  classifiers, goal selection (PP / CF / DEF), goal voting, the stall fallback and the
  `Navigator` itself (`reset(goal)` / `act(observation)` plus one per-step record).
- `navigator.eval`: ObjectNav episodes, the oracles that read world ground truth, the
  runner (the episode loop), metrics (success, SPL, table I), the suite driver, the
  report, figures and the latency benchmark.
- `navigator.cli`: the `distnav` command, one subcommand per user job.

May import: `datagen`, the Lightning-free parts of `model` (network, export); the CLI
dispatches to every stage. Never imports Lightning outside `navigator.cli`'s dispatch.
"""
