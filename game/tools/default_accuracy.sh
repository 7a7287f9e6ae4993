#!/usr/bin/env bash
# The caustic error of the engine's default bake settings on scenes it did not write
# (game/tools/accuracy_scenes.py, numpy alone), against the photon map with 32M
# photons and a 0.02 m gather radius, as docs/accuracy.md states it: each image's
# caustic (caustics on minus off) after a 3x3 box blur, compared where either exceeds
# 10% of the median direct light (`game compare --mask`, its last line).
#
# Usage: [SCENES="ball ring"] [IMAGES=docs/images] game/tools/default_accuracy.sh [OUT_DIR]
# (OUT_DIR defaults to target/default-accuracy; IMAGES, when set, receives each scene's
# render and photon map as default_SCENE.png and default_SCENE_photonmap.png.)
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
    ringtilt) echo -1,0.8,0.2 ;;
    cube) echo 0.4,1,0.5 ;;
  esac
}
echo "| scene | light toward | symmetry found | light samples | bake s | kB per sample | MB per object | largest decoded sample kB | relative L1 | energy |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for scene in ${SCENES:-ball ballfocus ring ringtilt cube}; do
  common=(--light-dir "$(light $scene)" --light-irradiance 1 --width 360 --height 360)
  file="$out/$scene.glb"
  "$game" -q render "$file" "${common[@]}" --caustics off --out "$out/$scene-off.exr" >/dev/null
  "$game" -q render "$file" "${common[@]}" --integrator photonmap --photons 32000000 --photon-radius 0.02 \
    --out "$out/$scene-ref.png" --hdr "$out/$scene-ref.exr" >/dev/null
  symmetry=$("$game" inspect "$file" | sed -n 's/.*(symmetry: \(.*\))$/\1/p')
  read -r samples seconds kb mb decoded < <("$game" -q bake "$file" --force --json |
    python3 -c 'import json,sys; v=json.load(sys.stdin)["volumes"][0]; print(v["light_samples"], "%.1f" % v["seconds"], "%.0f" % v["kb_per_sample"], "%.1f" % (v["kb_per_sample"] * v["light_samples"] / 1e3), "%.0f" % (v["decoded_kb_per_sample"] or 0))')
  "$game" -q render "$file" "${common[@]}" --out "$out/$scene.png" --hdr "$out/$scene.exr" >/dev/null
  if [ -n "${IMAGES:-}" ]; then
    cp "$out/$scene.png" "$IMAGES/default_$scene.png"
    cp "$out/$scene-ref.png" "$IMAGES/default_${scene}_photonmap.png"
  fi
  read -r l1 energy < <("$game" compare "$out/$scene.exr" "$out/$scene-ref.exr" --mask "$out/$scene-off.exr" --json |
    python3 -c 'import json,sys; b=json.load(sys.stdin)["caustic_blurred"]; print("%.3f %.3f" % (b["relative_l1"], b["energy_ratio"]))')
  printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$scene" "$(light $scene)" "$symmetry" "$samples" \
    "$seconds" "$kb" "$mb" "$decoded" "$l1" "$energy"
done
