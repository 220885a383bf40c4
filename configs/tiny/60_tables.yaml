# notebooks/60_tables, tiny profile (the notebook's defaults): assembles the five tables from notebook 40's
# stage-1, notebook 50's stage-2 and notebook 55's end-to-end metrics JSONs (seconds; nothing is trained or
# evaluated when they exist and match the current code, config and data; a missing one is computed from the
# tiny profile's cached runs), and writes all five tables to outputs/tables/.
profile: tiny
out_dir: outputs/tiny/60_tables
tables_dir: outputs/tables
stage1_json: ""
stage2_json: ""
pipeline_json: ""
dataset_dir: ""
samples: 1
