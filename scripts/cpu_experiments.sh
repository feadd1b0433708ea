#!/usr/bin/env bash
# The CPU experiment set of docs/results.md: the four stage-2 variants of the paper's ablation
# (configs/ppo/cpu.yaml + configs/ppo/variants/*.yaml), each trained for MINUTES minutes and
# tested on the same held-out episodes as the baselines, then one table with the baselines
# beside them.
#   [RECIPE=paper|cpu|il|bearing] [FINETUNE=hard] [NEAR_GOAL=1] \
#     scripts/cpu_experiments.sh STAGE1_CKPT [MINUTES=8] [SEED=0] [OUT=runs/exp_cpu]
# RECIPE=paper (default): the variants as configured (paper reward, encoder trained from scratch).
# RECIPE=cpu: each variant with configs/ppo/recipes/learning_curve_cpu.yaml's options for short
# CPU budgets (best-progress reward, R(x_t, goal) input, auxiliary direction loss, frozen stage-1
# encoder, STOP bias -2.5, 100-step episodes), so that no variant collapses onto STOP; tested
# with sampled actions.
# RECIPE=il (not in the paper): each variant is cloned from the shortest-path expert with DAgger
# (configs/il/cpu.yaml, the frozen stage-1 encoder; the expert's episodes are collected once and
# reused), then PPO fine-tunes it for MINUTES minutes (configs/il/finetune_cpu.yaml).
# RECIPE=bearing (not in the paper): the goal-bearing stage first (configs/bearing/cpu.yaml: it
# collects the expert episodes every variant's imitation then reuses), then RECIPE=il with the
# bearing network's prediction as a policy input (configs/il/bearing_cpu.yaml,
# configs/il/finetune_bearing_cpu.yaml; MINUTES=14 as measured).
# FINETUNE=hard (with RECIPE=il or bearing; not in the paper): the fine-tuning also sees hard
# episodes, 250 steps long, and a STOP short of the goal costs 0.5
# (configs/il/finetune_hard_cpu.yaml).
# PPO_ENV_STEPS=N: each fine-tuning stops at N env steps instead (MINUTES then only caps it),
# so a slow or shared VM gives every variant the same experience (the results' 53,760).
# NEAR_GOAL=1 (with RECIPE=il or bearing; not in the paper): the near-goal stage first
# (configs/near_goal/cpu.yaml, 2,400 steps: ~10 min of rendering, ~9 of training), trained once
# into OUT/near_goal_cpu and reused by every seed as stage 1 is; its probability that the goal
# is within the success radius is then an input of every variant's clone and fine-tuning
# (configs/il/near_goal_input_cpu.yaml).
# Testing: TEST_SCENES test houses x TEST_EPISODES consecutive episodes (default 4 x 12; the
# imitation issue's protocol is TEST_SCENES=8 TEST_EPISODES=50), TEST_MAX_STEPS steps (500) for
# every method; the baselines add SPTM (stage 1's network), the goal-bearing walker with
# RECIPE=bearing, and the best blind walkers tuned on the same episodes (blind.json). Each test
# runs as TEST_SHARDS processes (default 2, one per core) over contiguous whole houses; the table
# pools the shards, which are exactly one process's episodes. VARIANTS picks and orders the
# variants (default: "rl_baseline data_aug ep_memory lt_memory"). BASELINES=0 skips the baselines
# and blind walkers (a further seed: they do not depend on SEED); the table then has the variants.
# Every run directory the script writes (OUT/seedSEED/{bearing,il_VARIANT,ppo_VARIANT}_cpu) must
# not exist yet: it reads each stage back from version_0, so it stops, naming the directory,
# rather than read an earlier run's results (the near-goal stage alone is reused, as above).
set -euo pipefail
STAGE1=${1:?usage: [RECIPE=paper|cpu|il|bearing] scripts/cpu_experiments.sh STAGE1_CKPT [MINUTES] [SEED] [OUT]}
MINUTES=${2:-8} SEED=${3:-0} OUT=${4:-runs/exp_cpu}
PY=${PYTHON:-.venv/bin/python}
VARIANTS=${VARIANTS:-rl_baseline data_aug ep_memory lt_memory}
for variant in $VARIANTS; do  # before anything runs
  [ -f "configs/ppo/variants/$variant.yaml" ] \
    || { echo "VARIANTS: no configs/ppo/variants/$variant.yaml" >&2; exit 2; }
done
runs=()  # the run directories this script writes and then reads back as version_0
[ "${RECIPE:-paper}" = bearing ] && runs+=(bearing_cpu)
for variant in $VARIANTS; do
  case ${RECIPE:-paper} in il|bearing) runs+=("il_${variant}_cpu") ;; esac
  runs+=("ppo_${variant}_cpu")
done
# (Lightning would write a rerun to version_1 and the script would read the stale version_0)
for run in ${runs[@]+"${runs[@]}"}; do
  [ ! -e "$OUT/seed$SEED/$run" ] || { echo "$OUT/seed$SEED/$run: exists from an earlier run;" \
    "move it away or pick another OUT or SEED (this script reads each stage's version_0)" >&2
    exit 2; }
done
best_checkpoint() {  # a finished stage's best checkpoint, from RUN_DIR/summary.json
  $PY -c "import json, sys; print(json.load(open(sys.argv[1]))['best_checkpoint'])" \
      "$1/summary.json"
}
il_extra=()
case ${RECIPE:-paper} in
  paper) recipe=() ;;
  il) recipe=(--config configs/il/finetune_cpu.yaml --model.model.encoder_checkpoint "$STAGE1") ;;
  bearing)
    $PY -m memnav.lit fit --config configs/bearing/cpu.yaml --model.bearing.stage1_checkpoint "$STAGE1" \
        --seed_everything "$SEED" --trainer.logger.init_args.save_dir "$OUT/seed$SEED" \
        --trainer.logger.init_args.version 0
    BEARING=$(best_checkpoint "$OUT/seed$SEED/bearing_cpu/version_0")
    il_extra=(--config configs/il/bearing_cpu.yaml --model.model.bearing_checkpoint "$BEARING")
    recipe=(--config configs/il/finetune_cpu.yaml --config configs/il/finetune_bearing_cpu.yaml
            --model.model.encoder_checkpoint "$STAGE1" --model.model.bearing_checkpoint "$BEARING") ;;
  cpu) recipe=(--model.task.progress_mode best --model.model.goal_reachability true
               --model.model.aux_head true --model.ppo.aux_coef 1.0
               --model.model.encoder_checkpoint "$STAGE1" --model.model.freeze_encoder true
               --model.model.stop_bias -2.5 --model.task.max_steps 100
               # sampled actions at test time: with STOP's prior at -2.5 an argmax never stops
               --model.evaluation.greedy false) ;;
  *) echo "RECIPE: expected 'paper', 'cpu', 'il' or 'bearing', got '$RECIPE'" >&2; exit 2 ;;
esac
case ${FINETUNE:-}:${RECIPE:-paper} in
  :*) ;;
  hard:il|hard:bearing) recipe+=(--config configs/il/finetune_hard_cpu.yaml) ;;
  hard:*) echo "FINETUNE=hard: needs RECIPE=il or bearing, got '${RECIPE:-paper}'" >&2; exit 2 ;;
  *) echo "FINETUNE: expected 'hard' or nothing, got '$FINETUNE'" >&2; exit 2 ;;
esac
case ${NEAR_GOAL:-0}:${RECIPE:-paper} in
  0:*) ;;
  1:il|1:bearing)
    detector_run=$OUT/near_goal_cpu/version_0
    # trained again unless a finished run named its best checkpoint (a killed run leaves
    # version_0 without a summary; one stopped before its first validation, none in it)
    grep -qs '"best_checkpoint"' "$detector_run/summary.json" \
      || $PY -m memnav.lit fit --config configs/near_goal/cpu.yaml \
             --model.near_goal.stage1_checkpoint "$STAGE1" --trainer.max_steps 2400 \
             --trainer.max_time 00:00:45:00 --seed_everything 0 \
             --trainer.logger.init_args.save_dir "$OUT" --trainer.logger.init_args.version 0
    DETECTOR=$(best_checkpoint "$detector_run")
    near=(--config configs/il/near_goal_input_cpu.yaml
          --model.model.near_goal_checkpoint "$DETECTOR")
    il_extra+=("${near[@]}") recipe+=("${near[@]}") ;;
  1:*) echo "NEAR_GOAL=1: needs RECIPE=il or bearing, got '${RECIPE:-paper}'" >&2; exit 2 ;;
  *) echo "NEAR_GOAL: expected 1 or 0, got '$NEAR_GOAL'" >&2; exit 2 ;;
esac
# SEED seeds training only: every seed and every method is tested on the same held-out episodes,
# the stream of TEST_SEED (which also seeds the test's sampled actions).
TEST_SEED=0
TEST_SCENES=${TEST_SCENES:-4} TEST_EPISODES=${TEST_EPISODES:-12} TEST_MAX_STEPS=${TEST_MAX_STEPS:-500}
TEST_SHARDS=${TEST_SHARDS:-2}
test_set=(--split test --scenes "$TEST_SCENES" --episodes-per-scene "$TEST_EPISODES" --size 64
          --max-steps "$TEST_MAX_STEPS" --seed "$TEST_SEED")
shards=$(seq 0 $((TEST_SHARDS - 1)))
# one thread per process when the shards share the cores
[ "$TEST_SHARDS" -gt 1 ] && thread=(env OMP_NUM_THREADS=1 MKL_NUM_THREADS=1) || thread=()
tables=()
wait_all() {  # waits for every background shard; fails if any failed
  local pid status=0
  for pid in $(jobs -p); do wait "$pid" || status=$?; done
  return "$status"
}
for variant in $VARIANTS; do
  # the recipe's config files before the run's name: a later --config overrides earlier flags
  common=(--config configs/ppo/cpu.yaml --config "configs/ppo/variants/$variant.yaml"
          ${recipe[@]+"${recipe[@]}"}  # (bash < 4.4: an empty array is "unbound")
          --model.model.reachability_checkpoint "$STAGE1" --seed_everything "$SEED"
          --trainer.logger.init_args.save_dir "$OUT/seed$SEED"
          --trainer.logger.init_args.name "ppo_${variant}_cpu")
  if [ "${RECIPE:-paper}" = il ] || [ "${RECIPE:-paper}" = bearing ]; then
    # these recipes cache frozen features, which needs augmentation off, also in the memory
    # variants; data_aug keeps its augmentation, else it would be the RL baseline itself
    augment=false
    [ "$variant" = data_aug ] && augment=true
    common+=(--model.model.augment "$augment")
    $PY -m memnav.lit fit --config configs/il/cpu.yaml --config "configs/ppo/variants/$variant.yaml" \
        ${il_extra[@]+"${il_extra[@]}"} \
        --model.model.augment "$augment" --model.model.reachability_checkpoint "$STAGE1" \
        --model.model.encoder_checkpoint "$STAGE1" --seed_everything "$SEED" \
        --trainer.logger.init_args.save_dir "$OUT/seed$SEED" \
        --trainer.logger.init_args.name "il_${variant}_cpu" --trainer.logger.init_args.version 0
    common+=(--model.init_checkpoint "$OUT/seed$SEED/il_${variant}_cpu/version_0/checkpoints/last.ckpt")
  fi
  $PY -m memnav.lit fit "${common[@]}" --trainer.max_steps -1 --trainer.logger.init_args.version 0 \
      --trainer.max_time "$(printf 00:%02d:%02d:00 $((MINUTES / 60)) $((MINUTES % 60)))" \
      ${PPO_ENV_STEPS:+--model.ppo.max_env_steps "$PPO_ENV_STEPS"}
  ckpt="$OUT/seed$SEED/ppo_${variant}_cpu/version_0/checkpoints/last.ckpt"
  for k in $shards; do
    ${thread[@]+"${thread[@]}"} $PY -m memnav.lit test "${common[@]}" --ckpt_path "$ckpt" \
        --model.evaluation.seed "$TEST_SEED" --model.evaluation.scenes "$TEST_SCENES" \
        --model.evaluation.episodes_per_scene "$TEST_EPISODES" \
        --model.evaluation.max_steps "$TEST_MAX_STEPS" --model.evaluation.shard "$k" \
        --model.evaluation.num_shards "$TEST_SHARDS" --trainer.logger.init_args.version "test_shard$k" &
    tables+=("$variant=$OUT/seed$SEED/ppo_${variant}_cpu/test_shard$k/test/episodes.json")
  done
  wait_all  # the next variant trains alone: its budget is wall time
done
methods=(random forward oracle sptm)
baseline_extra=(--reachability-checkpoint "$STAGE1")
if [ "${RECIPE:-paper}" = bearing ]; then
  methods+=(bearing) baseline_extra+=(--bearing-checkpoint "$BEARING")
fi
[ "${BASELINES:-1}" = 0 ] && methods=()
for k in $shards; do
  [ ${#methods[@]} -eq 0 ] && break
  ${thread[@]+"${thread[@]}"} $PY -m memnav.eval baselines "${test_set[@]}" --methods "${methods[@]}" \
      "${baseline_extra[@]}" --shard "$k" --num-shards "$TEST_SHARDS" \
      --out "$OUT/seed$SEED/baselines/shard$k" &
  for m in "${methods[@]}"; do tables+=("$m=$OUT/seed$SEED/baselines/shard$k/$m/episodes.json"); done
done
wait_all
[ ${#methods[@]} -eq 0 ] \
  || $PY -m memnav.eval blind "${test_set[@]}" --out "$OUT/seed$SEED/blind.json"
$PY -m memnav.eval table --episodes "${tables[@]}" --out "$OUT/seed$SEED/table.md"
