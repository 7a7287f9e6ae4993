#!/usr/bin/env bash
# Counts the instructions one thread spends tracing each scene at 360x360, with the
# caustics off and on, under callgrind, and prints the caustic overhead in
# instructions as a Markdown table (docs/performance.md). Unlike timings on a shared machine, the counts do not depend on the
# host's load; they do not show cache misses or mispredicted branches.
#
# The frame's count is the integrator's (everything under `trace_wavefront`) with
# the camera rays traced. With them rasterized (the default), the
# rasterizer works outside the integrator, so its frame is that count less what the
# whole run saves: the same render's whole-program counts with the camera hits traced
# and rasterized differ by that alone.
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

# Instructions of one render, under the integrator's trace when the first argument
# is `trace`, else of the whole program; the other arguments go to the render.
count() {
  local what=$1 scene=$2
  shift 2
  local toggle=()
  if [ "$what" = trace ]; then
    toggle=(--toggle-collect='*trace_wavefront*')
  fi
  RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$out/cg" "${toggle[@]}" \
    "$game" render "assets/$scene.glb" --width 360 --height 360 --out "$out/image.png" "$@" > /dev/null 2>&1
  local total
  total=$(callgrind_annotate "$out/cg" 2> /dev/null | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  # Nothing is collected if the render failed or the trace was inlined away.
  if ! [[ "$total" =~ ^[0-9]+$ ]] || [ "$total" -eq 0 ]; then
    echo "error: no instructions counted ($what) for $scene ($*);" \
      "did the render fail, or is trace_wavefront inlined now?" >&2
    exit 1
  fi
  echo "$total"
}

# The frame's instructions with the camera hits traced and rasterized: "traced rasterized".
frame() {
  local scene=$1
  shift
  local traced whole_traced whole_rasterized
  traced=$(count trace "$scene" --camera-hits traced "$@")
  whole_traced=$(count whole "$scene" --camera-hits traced "$@")
  whole_rasterized=$(count whole "$scene" --camera-hits rasterized "$@")
  echo "$traced $((traced - whole_traced + whole_rasterized))"
}

echo "| scene | caustics off, camera rays traced | on, traced | caustic overhead, traced | off, camera rays rasterized | on, rasterized | caustic overhead, rasterized |"
echo "|---|---|---|---|---|---|---|"
for scene in "${scenes[@]}"; do
  # Bake (or load) the volumes first, so the count is the frame's alone.
  if ! "$game" render "assets/$scene.glb" --width 8 --height 8 --out "$out/image.png" > /dev/null 2>&1; then
    echo "error: $game render assets/$scene.glb failed (is the release build there?)" >&2
    exit 1
  fi
  read -r off_traced off_rasterized < <(frame "$scene" --caustics off)
  read -r on_traced on_rasterized < <(frame "$scene")
  awk -v s="$scene" -v a="$off_traced" -v b="$on_traced" -v c="$off_rasterized" -v d="$on_rasterized" \
    'BEGIN { printf "| %s | %.1fM | %.1fM | %+.1f%% | %.1fM | %.1fM | %+.1f%% |\n", s, a / 1e6, b / 1e6, (b / a - 1) * 100, c / 1e6, d / 1e6, (d / c - 1) * 100 }'
done
