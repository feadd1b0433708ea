#!/usr/bin/env bash
# The paper-scale experiment set on a SLURM GPU cluster, in one command:
#   scripts/paper_slurm.sh [--nodes N] [--gpus G] [--partition P] [--time HH:MM:SS] [--out DIR]
# Submits stage 1 (reachability, DDP over N nodes x G GPUs), then the four stage-2 variants of
# the paper's ablation (configs/ppo/paper.yaml + configs/ppo/variants/{rl_baseline,data_aug,
# ep_memory,lt_memory}.yaml: ResNet18, 4 x 128^2, 72 train houses, 500M env steps, DD-PPO)
# once stage 1 has finished, then `test` of each on the test split (one GPU). Every run writes
# under DIR (default runs/paper). DRY_RUN=1 prints the sbatch commands instead of submitting them.
# RECIPE=il (not in the paper): each variant is first cloned from the shortest-path expert with
# DAgger (configs/il/paper.yaml), then PPO fine-tunes that checkpoint (configs/il/finetune_paper.yaml).
# RECIPE=bearing (not in the paper): RECIPE=il after the goal-bearing stage (configs/bearing/paper.yaml,
# which collects the expert episodes the clones reuse); the clones and their fine-tuning read its
# last checkpoint's prediction of where the goal lies (model.bearing_checkpoint, goal_fusion).
set -euo pipefail
NODES=2 GPUS=8 PARTITION="" TIME="72:00:00" OUT=runs/paper
while [ $# -gt 0 ]; do
  case "$1" in
    --nodes) NODES=$2; shift 2 ;;
    --gpus) GPUS=$2; shift 2 ;;
    --partition) PARTITION=$2; shift 2 ;;
    --time) TIME=$2; shift 2 ;;
    --out) OUT=$2; shift 2 ;;
    *) echo "paper_slurm.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
PY=${PYTHON:-.venv/bin/python}
PART=${PARTITION:+--partition=$PARTITION}

submit() {  # submit <name> <dependency or ""> <nodes> <gpus> <command...>; prints the job id
  local name=$1 dep=$2 nodes=$3 gpus=$4; shift 4
  local args=(--parsable --job-name="memnav-$name" --nodes="$nodes" --ntasks-per-node="$gpus"
              --gpus-per-node="$gpus" --cpus-per-task=8 --time="$TIME" --output="$OUT/slurm-%x-%j.log")
  [ -n "$PART" ] && args+=("$PART")
  [ -n "$dep" ] && args+=(--dependency="afterok:$dep")
  if [ "${DRY_RUN:-0}" = 1 ]; then
    echo "sbatch ${args[*]} --wrap=\"srun $*\"" >&2
    echo "$name"
  else
    sbatch "${args[@]}" --wrap="srun $*"
  fi
}

mkdir -p "$OUT"
logger() { echo "--trainer.logger.init_args.save_dir $OUT --trainer.logger.init_args.name $1 --trainer.logger.init_args.version main"; }
multi="--config configs/trainer/ddp_multinode.yaml --trainer.num_nodes $NODES --trainer.devices $GPUS"
stage1=$(submit stage1 "" "$NODES" "$GPUS" \
  "$PY -m memnav.lit fit --config configs/reachability.yaml $multi $(logger reachability)")
reach_ckpt="$OUT/reachability/main/checkpoints/last.ckpt"
bearing_after=$stage1 bearing=""
if [ "${RECIPE:-paper}" = bearing ]; then
  bearing_after=$(submit bearing "$stage1" "$NODES" "$GPUS" \
    "$PY -m memnav.lit fit --config configs/bearing/paper.yaml $multi $(logger bearing) \
     --model.bearing.stage1_checkpoint $reach_ckpt")
  bearing="--model.model.bearing_checkpoint $OUT/bearing/main/checkpoints/last.ckpt --model.model.goal_fusion true"
fi
for variant in rl_baseline data_aug ep_memory lt_memory; do
  ppo="--config configs/ppo/paper.yaml --config configs/ppo/variants/$variant.yaml"
  after=$stage1 init=""
  if [ "${RECIPE:-paper}" = il ] || [ "${RECIPE:-paper}" = bearing ]; then
    after=$(submit "$variant-il" "$bearing_after" "$NODES" "$GPUS" \
      "$PY -m memnav.lit fit --config configs/il/paper.yaml --config configs/ppo/variants/$variant.yaml \
       $multi $(logger "$variant-il") --model.model.reachability_checkpoint $reach_ckpt $bearing")
    ppo="$ppo --config configs/il/finetune_paper.yaml $bearing"
    init="--model.init_checkpoint $OUT/$variant-il/main/checkpoints/last.ckpt"
  fi
  fit=$(submit "$variant" "$after" "$NODES" "$GPUS" \
    "$PY -m memnav.lit fit $ppo $multi $(logger "$variant") \
     --model.model.reachability_checkpoint $reach_ckpt $init")
  submit "$variant-test" "$fit" 1 1 \
    "$PY -m memnav.lit test $ppo --trainer.devices 1 \
     $(logger "$variant-test") --model.model.reachability_checkpoint $reach_ckpt \
     --ckpt_path $OUT/$variant/main/checkpoints/last.ckpt" >/dev/null
done
echo "submitted; results under $OUT (tables: $OUT/*-test/main/test/table.md)" >&2
