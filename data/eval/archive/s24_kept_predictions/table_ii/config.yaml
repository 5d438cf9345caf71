# distnav table data/eval/archive/mp3d_detector:RandomExp,FrontierExp data/eval/archive/s23_far_cells/test_cf data/eval/archive/s23_far_cells/test_pp data/eval/archive/s23_far_cells/test_def data/eval/archive/s23_far_cells/test_oracle data/eval/archive/s23_far_cells/test_ssc data/eval/archive/mp3d_gt_map:RandomExp data/eval/archive/mp3d_fe_gt data/eval/archive/s23_far_cells/test_cf_gt data/eval/archive/s23_far_cells/test_oracle_gt data/eval/archive/s24_kept_predictions/test_pp_gt data/eval/archive/s24_kept_predictions/test_def_gt data/eval/archive/s24_kept_predictions/test_ssc_gt --out data/eval/archive/s24_kept_predictions/table_ii
runs:
- data/eval/archive/mp3d_detector:RandomExp,FrontierExp
- data/eval/archive/s23_far_cells/test_cf
- data/eval/archive/s23_far_cells/test_pp
- data/eval/archive/s23_far_cells/test_def
- data/eval/archive/s23_far_cells/test_oracle
- data/eval/archive/s23_far_cells/test_ssc
- data/eval/archive/mp3d_gt_map:RandomExp
- data/eval/archive/mp3d_fe_gt
- data/eval/archive/s23_far_cells/test_cf_gt
- data/eval/archive/s23_far_cells/test_oracle_gt
- data/eval/archive/s24_kept_predictions/test_pp_gt
- data/eval/archive/s24_kept_predictions/test_def_gt
- data/eval/archive/s24_kept_predictions/test_ssc_gt
out: data/eval/archive/s24_kept_predictions/table_ii
overwrite: false
