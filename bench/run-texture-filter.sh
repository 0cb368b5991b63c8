#!/usr/bin/env bash
# Texture filtering (issue 22): what `[render] texture_filter = "box"` (the default) costs
# against `"none"`, on every scene of examples/ at 640×480 with the rasterizer (wall time of
# `softex render`, median of RUNS runs, alternating; and its CPU time, user + system), and the texture-edge error of both
# renderers is computed and bounded by tests/texture_filter.rs (`cargo test -p softex --test
# texture_filter -- --nocapture` prints it).
# Usage: bench/run-texture-filter.sh [RUNS] (default 5). Prints a Markdown table, then the
# median CPU ratio and the load average. With BASELINE=/path/to/softex (another build, e.g.
# main's), that binary is timed too, in the same alternating runs (before / after columns).
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
runs="${1:-5}"
build softex-cli
bin="$root/target/release/softex"
base="${BASELINE:-}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# A copy of a scene with `[render] texture_filter` set (the examples have no [render] of
# their own with that key; the table is appended, or the key added to the scene's own table).
with_filter() { # SCENE FILTER OUT
    if grep -q '^\[render\]' "$1"; then
        sed "s/^\[render\]/[render]\ntexture_filter = \"$2\"/" "$1" >"$3"
    else
        { cat "$1"; printf '\n[render]\ntexture_filter = "%s"\n' "$2"; } >"$3"
    fi
}
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
load0="$(cut -d' ' -f1-3 /proc/loadavg)"
if [ -n "$base" ]; then
    echo "| scene | none (s) | box (s) | box / none | none CPU (s) | box CPU (s) | CPU box / none | baseline CPU box / none |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
else
    echo "| scene | none (s) | box (s) | box / none | none CPU (s) | box CPU (s) | CPU box / none |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"
fi
: >"$tmp/ratios"
: >"$tmp/base_ratios"
# CPU time (user + system, every thread) is what the 2-core machine's load disturbs least.
TIMEFORMAT='%3U %3S'
for scene in "$root"/examples/*.toml; do
    name="$(basename "$scene")"
    for f in none box; do
        with_filter "$scene" "$f" "$tmp/$f.toml"
        : >"$tmp/$f.times"
        : >"$tmp/$f.cpu"
        : >"$tmp/base-$f.cpu"
    done
    for _ in $(seq "$runs"); do
        for f in none box; do
            s=$(date +%s.%N)
            { time "$bin" render "$tmp/$f.toml" --size 640x480 -o "$tmp/$f.png" 2>/dev/null; } 2>"$tmp/t"
            e=$(date +%s.%N)
            echo "$e - $s" | bc >>"$tmp/$f.times"
            awk '{print $1 + $2}' "$tmp/t" >>"$tmp/$f.cpu"
            if [ -n "$base" ]; then
                { time "$base" render "$tmp/$f.toml" --size 640x480 -o "$tmp/$f.png" 2>/dev/null; } 2>"$tmp/t"
                awk '{print $1 + $2}' "$tmp/t" >>"$tmp/base-$f.cpu"
            fi
        done
    done
    n=$(median <"$tmp/none.times"); b=$(median <"$tmp/box.times")
    nc=$(median <"$tmp/none.cpu"); bc_=$(median <"$tmp/box.cpu")
    r=$(echo "$bc_ / $nc" | bc -l)
    echo "$r" >>"$tmp/ratios"
    row=$(printf '| %s | %.3f | %.3f | %.2f× | %.3f | %.3f | %.2f× |' "$name" "$n" "$b" "$(echo "$b / $n" | bc -l)" \
        "$nc" "$bc_" "$r")
    if [ -n "$base" ]; then
        rb=$(echo "$(median <"$tmp/base-box.cpu") / $(median <"$tmp/base-none.cpu")" | bc -l)
        echo "$rb" >>"$tmp/base_ratios"
        row="$row $(printf '%.2f× |' "$rb")"
    fi
    echo "$row"
done
echo
printf 'Median CPU box / none: %.2f×' "$(median <"$tmp/ratios")"
[ -n "$base" ] && printf ' (baseline %.2f×)' "$(median <"$tmp/base_ratios")"
printf '; under 1.20× on %d of %d scenes' "$(awk '$1 < 1.195' "$tmp/ratios" | wc -l)" "$(wc -l <"$tmp/ratios")"
[ -n "$base" ] && printf ' (baseline %d)' "$(awk '$1 < 1.195' "$tmp/base_ratios" | wc -l)"
echo "; load average $load0 at the start, $(cut -d' ' -f1-3 /proc/loadavg) at the end."
