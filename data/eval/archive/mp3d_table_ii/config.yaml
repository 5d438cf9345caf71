# distnav table data/eval/archive/mp3d_detector data/eval/archive/mp3d_pp data/eval/archive/mp3d_def data/eval/archive/mp3d_ssc data/eval/archive/mp3d_gt_map data/eval/archive/mp3d_fe_gt data/eval/archive/mp3d_cf_gt_map data/eval/archive/mp3d_pp_def_gt --out data/eval/archive/mp3d_table_ii
runs:
- data/eval/archive/mp3d_detector
- data/eval/archive/mp3d_pp
- data/eval/archive/mp3d_def
- data/eval/archive/mp3d_ssc
- data/eval/archive/mp3d_gt_map
- data/eval/archive/mp3d_fe_gt
- data/eval/archive/mp3d_cf_gt_map
- data/eval/archive/mp3d_pp_def_gt
out: data/eval/archive/mp3d_table_ii
overwrite: false
