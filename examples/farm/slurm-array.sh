#!/usr/bin/env bash
# A Slurm job array that renders an animation as N shards into one directory on a shared
# filesystem, then one job that encodes it. No Python needed: each task runs
#
#   softex animate SCENE -o DIR/ --shard $((SLURM_ARRAY_TASK_ID + 1))/N --resume
#
# Submit both (from the repository, or with this script and encode.sh copied beside your scene):
#
#   N=16
#   jid=$(sbatch --parsable --array=0-$((N - 1)) --export=ALL,SHARDS=$N \
#       examples/farm/slurm-array.sh /shared/scene.toml /shared/frames)
#   sbatch --dependency=afterok:$jid --cpus-per-task=4 \
#       --wrap "bash examples/farm/encode.sh /shared/frames /shared/scene.mp4 24"
#
# Failures: a task that fails, times out or is preempted leaves every frame it finished (each frame
# file is written atomically: complete or absent) and no partial frame. With --requeue below
# Slurm requeues a preempted task, which starts again with --resume and renders only the frames
# of its shard that are not there yet. To rerun failed tasks by hand, submit only their indices,
# with the same N:  sbatch --array=3,7 --export=ALL,SHARDS=16 examples/farm/slurm-array.sh ...
# The encode job runs only when every task succeeded (afterok); submit it again after a rerun.
#
#SBATCH --job-name=softex-frames
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=softex-frames-%A_%a.out
set -euo pipefail
scene=${1:?usage: slurm-array.sh SCENE DIR   (with SHARDS=N in the environment)}
dir=${2:?usage: slurm-array.sh SCENE DIR   (with SHARDS=N in the environment)}
n=${SHARDS:?set SHARDS=N, the number of shards (the array is 0..N-1)}
k=$((SLURM_ARRAY_TASK_ID + 1))
[ "$k" -le "$n" ] || { echo "array index $SLURM_ARRAY_TASK_ID is outside 0..$((n - 1))" >&2; exit 1; }
# softex renders with one thread per allocated CPU (rayon would otherwise take every core of the node).
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec softex animate "$scene" -o "$dir/" --shard "$k/$n" --resume
