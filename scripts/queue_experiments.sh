#!/usr/bin/env bash
# Queue the ladder's experiments (docs/experiments.md: the ladder in four worlds, the noise ablation, the data
# budget, two tuning probes) on the current commit; then run them and write the tables:
#
#   scripts/queue_experiments.sh
#   setsid nohup dvc queue start -j 2 &      # two workers; `dvc queue status` follows them
#   python scripts/exp_table.py --docs       # once `dvc queue status` shows none left
#
# Each experiment runs in its own temporary workspace; DVC's run cache restores every stage
# whose inputs an earlier run (the workspace's `dvc repro` included) already had.
set -euo pipefail

q() { dvc exp run --queue "$@"; }
rung1=(-S train.mode=state -S train.reward=ground_truth)    # the learner alone: pose state, true reward
shards() {  # collect.shards of n half-hour shards (n / 2 robot-hours)
  local list="" i
  for ((i = 0; i < $1; i++)); do list+="${list:+,}{name:s$i,seed:$i,minutes:30}"; done
  echo "collect.shards=[$list]"
}

# rung 1 in every world, then its noise ablation (50 episodes each) and data budget
q -n rung1-state-gt "${rung1[@]}"
for w in simple complex; do q -n "$w-rung1" -S world.name=$w "${rung1[@]}"; done
for n in pink_gaussian white_uniform white_gaussian ou; do
  q -n "noise-$n-rung1" -S collect.noise=$n -S evaluate.goals=10 "${rung1[@]}"
done
q -n budget-2h-rung1 -S "$(shards 4)" "${rung1[@]}"
q -n budget-3h-rung1 -S "$(shards 6)" "${rung1[@]}"
q -n medium-rung1 -S world.name=medium "${rung1[@]}"

# rung 2 (images, true reward); probes of a larger critic ensemble (SAC-N-style pessimism, no
# baselines re-evaluated); rung 3 (the method) in the other worlds, with more data, with the
# random CNN
q -n rung2-image-gt -S train.reward=ground_truth
for n in 5 10; do q -n "tune-critics-$n" -S train.critics=$n -S evaluate.baselines=false; done
for w in simple complex; do q -n "$w-rung3" -S world.name=$w; done
q -n budget-3h-rung3 -S "$(shards 6)"
q -n medium-rung3 -S world.name=medium -S evaluate.goals=10     # 50 episodes: queued last, time
q -n rung3-random-cnn -S encode.model=random-cnn -S encode.feature=grid -S evaluate.goals=10
