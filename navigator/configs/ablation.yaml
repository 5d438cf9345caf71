# Table III with navigation (`make eval SUITE=ablation`, after `make ablate`): Ours-CF with
# the detector on the default suite's episodes, once with the main export and once with each
# variant's export of model/train/ablate.py.
out: data/eval/ablation
methods: [Ours-CF]
semantics: [detector]
figures: 0
ablation:
  - data/ablate/bins_1_2_4_8_inf/export
  - data/ablate/bins_1_2_4_inf/export
  - data/ablate/bins_1_2_inf/export
  - data/ablate/bins_1_inf/export
  - data/ablate/bins_2_4_8_12_inf/export
  - data/ablate/regression/export
