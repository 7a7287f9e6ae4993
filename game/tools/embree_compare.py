#!/usr/bin/env python3
"""Casts the same rays with Embree (embreex, single-ray queries, one thread) and with
our tracer (`game bench rays` with RAYON_NUM_THREADS=1) in one run, and prints
Mrays/s side by side: our rays as the pixel loop traces them (primary rays in 4x4
packets, shadow rays in packets of 16) and one by one, and the pixel loop's whole camera
stage (tiles, first hits, a shade that reads the hit), with the first hits traced and
with them rasterized (the same hits). Dev-only: `pip install numpy embreex`.

    python3 game/tools/embree_compare.py assets/bunny.glb assets/sphere.glb

Builds the release binary first if needed (cargo build --release -p game)."""

import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

RUNS = 7


def median_seconds(function):
    times = []
    for _ in range(RUNS):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return sorted(times)[len(times) // 2]


def main(scenes):
    game = os.path.join("target", "release", "game")
    subprocess.run(["cargo", "build", "--release", "-p", "game"], check=True)
    with tempfile.TemporaryDirectory() as dump:
        ours = subprocess.run(
            [game, "bench", "rays", *scenes, "--runs", str(RUNS), "--dump", dump],
            env={**os.environ, "RAYON_NUM_THREADS": "1"},
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        rows = {}
        for line in ours.splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            if len(cells) == 10 and cells[0].endswith(".glb"):
                rows[os.path.splitext(os.path.basename(cells[0]))[0]] = tuple(
                    float(cells[column]) for column in (3, 4, 6, 7, 8, 9)
                )
        print(f"one thread each, median of {RUNS} runs, the same rays and triangles")
        print("| scene | triangles | primary rays | Embree primary Mrays/s | ours, 4x4 packets | ours / Embree | "
              "ours, one by one | ours / Embree | shadow rays | Embree shadow Mrays/s | ours, packets of 16 | "
              "ours / Embree | ours, one by one | ours / Embree | camera stage, traced | ours / Embree | "
              "camera stage, rasterized | ours / Embree |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for scene in scenes:
            stem = os.path.splitext(os.path.basename(scene))[0]
            folder = os.path.join(dump, stem)
            triangles = np.fromfile(os.path.join(folder, "triangles.f32"), dtype="<f4").reshape(-1, 3, 3)
            primary = np.fromfile(os.path.join(folder, "primary.f32"), dtype="<f4").reshape(-1, 6)
            shadow = np.fromfile(os.path.join(folder, "shadow.f32"), dtype="<f4").reshape(-1, 6)
            embree = rtcore_scene.EmbreeScene()
            TriangleMesh(embree, triangles)
            origins, directions = np.ascontiguousarray(primary[:, :3]), np.ascontiguousarray(primary[:, 3:])
            shadow_origins, shadow_directions = np.ascontiguousarray(shadow[:, :3]), np.ascontiguousarray(shadow[:, 3:])
            embree.run(origins, directions)  # warm-up (and the build)
            primary_s = median_seconds(lambda: embree.run(origins, directions))
            shadow_s = median_seconds(lambda: embree.run(shadow_origins, shadow_directions, query="OCCLUDED"))
            embree_primary = len(primary) / primary_s / 1e6
            embree_shadow = len(shadow) / shadow_s / 1e6
            our_packets, our_primary, our_shadow_packets, our_shadow, stage_traced, stage_rasterized = rows[stem]
            print(f"| {stem} | {len(triangles)} | {len(primary)} | {embree_primary:.2f} | {our_packets:.2f} | "
                  f"{our_packets / embree_primary:.2f} | {our_primary:.2f} | {our_primary / embree_primary:.2f} | "
                  f"{len(shadow)} | {embree_shadow:.2f} | {our_shadow_packets:.2f} | "
                  f"{our_shadow_packets / embree_shadow:.2f} | {our_shadow:.2f} | {our_shadow / embree_shadow:.2f} | "
                  f"{stage_traced:.2f} | {stage_traced / embree_primary:.2f} | "
                  f"{stage_rasterized:.2f} | {stage_rasterized / embree_primary:.2f} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
