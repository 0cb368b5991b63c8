#!/usr/bin/env bash
# Encode the frames that `softex animate SCENE -o DIR/` (or its --shard K/N processes) wrote into
# one H.264 MP4, with the settings of `softex animate SCENE -o OUT.mp4`: the same bytes where the
# frame size is even (yuv420p needs even sides; softex animate pads odd ones, this script refuses
# them). The job arrays' last step (slurm-array.sh, k8s-indexed-job.yaml); needs ffmpeg.
#
#   bash examples/farm/encode.sh DIR OUT.mp4 [FPS]      # FPS: the scene's fps (default 24)
#
# OUT appears only when complete (ffmpeg writes a temporary file beside it, renamed at the end).
set -euo pipefail
dir=${1:?usage: encode.sh DIR OUT.mp4 [FPS]}
out=${2:?usage: encode.sh DIR OUT.mp4 [FPS]}
fps=${3:-24}

shopt -s nullglob
frames=("$dir"/frame_*.png)
[ ${#frames[@]} -gt 0 ] || { echo "encode.sh: no frame_*.png in $dir" >&2; exit 1; }
# frame_00000.png …: at least 5 digits, sorted by name = by number.
first=$(basename "${frames[0]}" .png); first=${first#frame_}
last=$(basename "${frames[-1]}" .png); last=${last#frame_}
digits=${#first}
count=$((10#$last - 10#$first + 1))
if [ "$count" -ne ${#frames[@]} ]; then
    echo "encode.sh: $dir has ${#frames[@]} frames but numbers $first..$last: frames are missing" \
        "(rerun the missing shards with --resume first)" >&2
    exit 1
fi

tmp="$(dirname "$out")/.$(basename "$out").$$.tmp"
trap 'rm -f "$tmp"' EXIT
# softex animate's video arguments (crates/softex-cli/src/sink/video.rs): BT.709, yuv420p,
# libx264 -preset medium -crf 18, +faststart.
ffmpeg -hide_banner -nostats -loglevel error -y \
    -framerate "$fps" -start_number "$((10#$first))" -i "$dir/frame_%0${digits}d.png" -an \
    -vf scale=out_color_matrix=bt709:out_range=tv -pix_fmt yuv420p \
    -colorspace bt709 -color_primaries bt709 -color_trc bt709 -color_range tv \
    -c:v libx264 -preset medium -crf 18 -movflags +faststart -f mp4 "$tmp"
mv "$tmp" "$out"
trap - EXIT
echo "encode.sh: $out: frames $first..$last of $dir at $fps fps" >&2
