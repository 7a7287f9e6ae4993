#!/usr/bin/env bash
# Counts the instructions one thread spends tracing each scene at 360x360, with the
# caustics off and on, under callgrind, and prints the caustic overhead in
# instructions as a Markdown table (README, "Session 24: what a lookup costs,
# counted"). Unlike timings on a shared machine, the counts do not depend on the
# host's load; they do not show cache misses or mispredicted branches.
#
# Usage: game/tools/caustic_instructions.sh [NAME...]
#   NAME: scenes in assets/ (default: the paper scenes, the terrain and the showcase).
# Needs valgrind and a release build (`cargo build --release -p game`), whose volumes
# are baked (the first `game render` of a scene bakes it, outside the count).
set -euo pipefail
cd "$(dirname "$0")/../.."
game=target/release/game
scenes=("$@")
if [ ${#scenes[@]} -eq 0 ]; then
  scenes=(sphere cube prism ring building bunny terrain showcase)
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# Instructions under the integrator's trace for one render; extra arguments go to it.
count() {
  local scene=$1
  shift
  RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$out/cg" \
    --toggle-collect='*trace_wavefront*' "$game" render "assets/$scene.glb" \
    --width 360 --height 360 --out "$out/image.png" "$@" > /dev/null 2>&1
  local total
  total=$(callgrind_annotate "$out/cg" 2> /dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  # Nothing is collected if the render failed or the trace was inlined away.
  if ! [[ "$total" =~ ^[0-9]+$ ]] || [ "$total" -eq 0 ]; then
    echo "error: no instructions counted under trace_wavefront for $scene ($*);" \
      "did the render fail, or is the function inlined now?" >&2
    exit 1
  fi
  echo "$total"
}

echo "| scene | caustics off | on | caustic overhead in instructions |"
echo "|---|---|---|---|"
for scene in "${scenes[@]}"; do
  # Bake (or load) the volumes first, so the count is the frame's alone.
  if ! "$game" render "assets/$scene.glb" --width 8 --height 8 --out "$out/image.png" > /dev/null 2>&1; then
    echo "error: $game render assets/$scene.glb failed (is the release build there?)" >&2
    exit 1
  fi
  off=$(count "$scene" --caustics off)
  on=$(count "$scene")
  awk -v s="$scene" -v off="$off" -v on="$on" \
    'BEGIN { printf "| %s | %.1fM | %.1fM | %+.1f%% |\n", s, off / 1e6, on / 1e6, (on / off - 1) * 100 }'
done
