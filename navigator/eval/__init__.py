"""The evaluation: ObjectNav episodes in held-out houses, scored against baselines.

Episode lists (`episodes`), the oracles that read ground truth (`oracles`), the metrics
(`metrics`: success, SPL, table I, as reset / update / compute objects), the episode loop
and the methods (`runner`), the suite driver and its command line (`evaluate`), the
statistics and tables (`report`), per-episode figures and MP4 (`figures`) and the latency
benchmark (`bench_nav`).

May import: `datagen`, `model.export`, `navigator.agent`.
"""
