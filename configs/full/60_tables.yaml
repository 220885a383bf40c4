# notebooks/60_tables, full profile: the five tables from the metrics JSONs of your full runs. Make them first:
#   egoego evaluate stage1 --dataset outputs/full/10_ares_synthesis/dataset --gravitynet RUN --headnet RUN \
#       --profile full --out outputs/full/stage1_metrics.json          (notebook 40 writes the same file)
#   egoego evaluate stage2 --motions data/amass_native --run RUN... --samples 200 --json outputs/full/stage2.json
#   notebook 55's full profile (configs/full/55_pipeline.yaml) writes outputs/full/55_pipeline/pipeline_metrics.json;
#   or: egoego evaluate pipeline --dataset outputs/full/10_ares_synthesis/dataset --profile full \
#       --gravitynet RUN --headnet RUN --diffusion RUN --posereg RUN --kinpoly-of RUN \
#       --json outputs/full/55_pipeline/pipeline_metrics.json
profile: full
out_dir: outputs/full/60_tables
tables_dir: outputs/full/tables
stage1_json: outputs/full/40_headnet/stage1_metrics.json
stage2_json: outputs/full/50_diffusion/metrics.json
pipeline_json: outputs/full/55_pipeline/pipeline_metrics.json
dataset_dir: outputs/full/10_ares_synthesis/dataset
samples: 1
