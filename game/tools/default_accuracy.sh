#!/usr/bin/env bash
# The caustic error of the engine's default bake settings on scenes it did not write
# (game/tools/accuracy_scenes.py, numpy alone), against the photon map with 32M
# photons and a 0.02 m gather radius, as docs/accuracy.md states it: each image's
# caustic (caustics on minus off) after a 3x3 box blur, compared where either exceeds
# 10% of the median direct light (`game compare --mask`, its last line).
#
# Usage: game/tools/default_accuracy.sh [OUT_DIR]   (default: target/default-accuracy)
set -euo pipefail
out=${1:-target/default-accuracy}
game=${GAME:-target/release/game}
[ -x "$game" ] || cargo build --release -p game
python3 game/tools/accuracy_scenes.py "$out"
light() {
  case $1 in
    ball) echo 0.6,1,0.3 ;;
    ballfocus) echo 0,1,0 ;;
    ring) echo 1,0.35,0.2 ;;
    cube) echo 0.4,1,0.5 ;;
  esac
}
echo "| scene | light toward | symmetry found | light samples | bake + first frame s | relative L1 | energy |"
echo "|---|---|---|---|---|---|---|"
for scene in ball ballfocus ring cube; do
  common=(--light-dir "$(light $scene)" --light-irradiance 1 --width 360 --height 360)
  file="$out/$scene.glb"
  "$game" -q render "$file" "${common[@]}" --caustics off --out "$out/$scene-off.exr"
  "$game" -q render "$file" "${common[@]}" --integrator photonmap --photons 32000000 --photon-radius 0.02 \
    --out "$out/$scene-ref.exr"
  start=$(date +%s.%N)
  "$game" -q render "$file" "${common[@]}" --out "$out/$scene.exr"
  seconds=$(echo "$(date +%s.%N) - $start" | bc)
  symmetry=$("$game" inspect "$file" | sed -n 's/.*(symmetry: \(.*\))$/\1/p')
  samples=$("$game" -q bake "$file" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["volumes"][0]["light_samples"])')
  read -r l1 energy < <("$game" compare "$out/$scene.exr" "$out/$scene-ref.exr" --mask "$out/$scene-off.exr" --json |
    python3 -c 'import json,sys; b=json.load(sys.stdin)["caustic_blurred"]; print(f"{b[\"relative_l1\"]:.3f} {b[\"energy_ratio\"]:.3f}")')
  printf '| %s | %s | %s | %s | %.1f | %s | %s |\n' "$scene" "$(light $scene)" "$symmetry" "$samples" "$seconds" "$l1" "$energy"
done
