# notebooks/60_tables, tiny profile (the notebook's defaults): reads notebook 40's stage-1 and notebook 50's
# stage-2 metrics (computed here if missing), runs `egoego evaluate pipeline` on ARES-tiny's 4 test sequences
# (trains the two video baselines on first use, about 2 minutes on 2 CPU cores; seconds once cached), and
# writes all five tables to outputs/tables/.
profile: tiny
out_dir: outputs/tiny/60_tables
tables_dir: outputs/tables
stage1_json: ""
stage2_json: ""
pipeline_json: ""
dataset_dir: ""
samples: 1
