"""The evaluation: ObjectNav episodes in held-out houses, scored against baselines.

Episode lists (`episodes`), the oracles that read ground truth (`oracles`), the metrics
(`metrics`: success, SPL, table I, as reset / update / compute objects), the episode loop
and the methods (`runner`), the local and Ray back ends that stream each episode run
back as it ends (`backends`), the suite driver and its command line (`evaluate`), the
per-run records file (`records`: resume) and run folder (`rundir`: lock, --overwrite),
the report of a suite (`suite_report`), the merge of disjoint runs (`merge`), the
statistics and tables (`report`), per-episode figures and MP4 (`figures`) and the latency
benchmark (`bench_nav`).

May import: `datagen`, `model.export`, `navigator.agent`.
"""
