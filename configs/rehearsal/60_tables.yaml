# notebooks/60_tables, rehearsal: the five tables from the metrics JSONs notebooks 40, 50 and 55 wrote.
profile: full
out_dir: outputs/rehearsal/60_tables
tables_dir: outputs/rehearsal/tables
stage1_json: outputs/rehearsal/40_headnet/stage1_metrics.json
stage2_json: outputs/rehearsal/50_diffusion/metrics.json
pipeline_json: outputs/rehearsal/55_pipeline/pipeline_metrics.json
dataset_dir: outputs/rehearsal/10_ares_synthesis/dataset
samples: 1
