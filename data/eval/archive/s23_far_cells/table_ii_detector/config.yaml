# distnav table data/eval/archive/mp3d_detector:RandomExp,FrontierExp data/eval/archive/s23_far_cells/test_cf data/eval/archive/s23_far_cells/test_pp data/eval/archive/s23_far_cells/test_def data/eval/archive/s23_far_cells/test_oracle data/eval/archive/s23_far_cells/test_ssc --out data/eval/archive/s23_far_cells/table_ii_detector
runs:
- data/eval/archive/mp3d_detector:RandomExp,FrontierExp
- data/eval/archive/s23_far_cells/test_cf
- data/eval/archive/s23_far_cells/test_pp
- data/eval/archive/s23_far_cells/test_def
- data/eval/archive/s23_far_cells/test_oracle
- data/eval/archive/s23_far_cells/test_ssc
out: data/eval/archive/s23_far_cells/table_ii_detector
overwrite: false
