#!/usr/bin/env python3
"""Casts the same rays with Embree (embreex, single-ray queries, one thread) and with
our tracer (`game bench rays` with RAYON_NUM_THREADS=1) in one run, and prints
Mrays/s side by side: our rays as the pixel loop traces them (primary rays in 4x4
packets, shadow rays in packets of 16) and one by one, and the pixel loop's whole camera
stage (tiles, first hits, a shade that reads the hit), with the first hits traced and
with them rasterized (the same hits). A second table gives the incoherent rays: the
glass and metal paths the integrator traces after the camera rays (in its packets and
one by one, against the whole scene) and one light sample's photon rays of a bake
(in the bake's packets of 16 and one by one, against the photons' mesh alone). A
third table adds up what one frame's rays (camera, shadow, glass and metal paths)
cost as Embree single-ray queries and sets our whole frame beside it (`game bench
frame`, one thread, caustics off and on): a frame that traced every ray at Embree's
single-ray rate could take no less than that sum, before any shading.
Dev-only: `pip install numpy embreex`.

    python3 game/tools/embree_compare.py assets/bunny.glb assets/sphere.glb
    python3 game/tools/embree_compare.py --width 640 --height 480 assets/showcase.glb

Builds the release binary first if needed (cargo build --release -p game)."""

import argparse
import os
import re
import subprocess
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


def main(scenes, size):
    game = os.path.join("target", "release", "game")
    subprocess.run(["cargo", "build", "--release", "-p", "game"], check=True)
    size_flags = ["--width", str(size[0]), "--height", str(size[1])]

    def one_thread(*arguments):
        """What `game ARGUMENTS` prints when run on one thread."""
        return subprocess.run(
            [game, *arguments, *size_flags, "--runs", str(RUNS)],
            env={**os.environ, "RAYON_NUM_THREADS": "1"},
            check=True,
            capture_output=True,
            text=True,
        ).stdout

    with tempfile.TemporaryDirectory() as dump:
        ours = one_thread("bench", "rays", *scenes, "--dump", dump)
        frames = frame_milliseconds(one_thread("bench", "frame", *scenes))
        rows, incoherent = {}, {}
        for line in ours.splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            if len(cells) == 18 and cells[0].endswith(".glb"):
                rows[os.path.splitext(os.path.basename(cells[0]))[0]] = tuple(
                    float(cells[column]) for column in (3, 4, 6, 7, 8, 9)
                )
                incoherent[os.path.splitext(os.path.basename(cells[0]))[0]] = (
                    cells[14], *(rate(cells[column]) for column in (11, 12, 13, 16, 17))
                )
        coherent_rows, incoherent_rows, frame_rows = [], [], []
        for scene in scenes:
            stem = os.path.splitext(os.path.basename(scene))[0]
            folder = os.path.join(dump, stem)
            triangles = load(folder, "triangles.f32", (3, 3))
            primary = load(folder, "primary.f32", 6)
            shadow = load(folder, "shadow.f32", 6)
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
            coherent_rows.append(
                f"| {stem} | {len(triangles)} | {len(primary)} | {embree_primary:.2f} | {our_packets:.2f} | "
                f"{our_packets / embree_primary:.2f} | {our_primary:.2f} | {our_primary / embree_primary:.2f} | "
                f"{len(shadow)} | {embree_shadow:.2f} | {our_shadow_packets:.2f} | "
                f"{our_shadow_packets / embree_shadow:.2f} | {our_shadow:.2f} | {our_shadow / embree_shadow:.2f} | "
                f"{stage_traced:.2f} | {stage_traced / embree_primary:.2f} | "
                f"{stage_rasterized:.2f} | {stage_rasterized / embree_primary:.2f} |")

            object_name, path_integrator, path_packets, path_single, photon_packets, photon_single = incoherent[stem]
            paths = load(folder, "paths.f32", 6)
            embree_paths = embree_rate(embree, paths)
            if os.path.exists(os.path.join(folder, "photons.f32")):
                photon_triangles = load(folder, "photon_triangles.f32", (3, 3))
                photons = load(folder, "photons.f32", 6)
                photon_scene = rtcore_scene.EmbreeScene()
                TriangleMesh(photon_scene, photon_triangles)
                embree_photons = embree_rate(photon_scene, photons)
                photon_cells = (f"{object_name} | {len(photon_triangles)} | {len(photons)} | "
                                f"{number(embree_photons)} | {number(photon_packets)} | "
                                f"{ratio(photon_packets, embree_photons)} | {number(photon_single)} | "
                                f"{ratio(photon_single, embree_photons)}")
            else:
                photon_cells = "none | | 0 | n/a | n/a | n/a | n/a | n/a"
            incoherent_rows.append(
                f"| {stem} | {len(paths)} | {number(embree_paths)} | {number(path_integrator)} | "
                f"{ratio(path_integrator, embree_paths)} | {number(path_packets)} | "
                f"{ratio(path_packets, embree_paths)} | {number(path_single)} | "
                f"{ratio(path_single, embree_paths)} | {photon_cells} |")

            # Milliseconds of Embree single-ray queries for each kind of the frame's rays.
            embree_ms = [len(rays) / (rate_m * 1e3) if rate_m else 0.0
                         for rays, rate_m in ((primary, embree_primary), (shadow, embree_shadow),
                                              (paths, embree_paths))]
            rays_ms = sum(embree_ms)
            off_ms, on_ms = frames[stem]
            frame_rows.append(
                f"| {stem} | {size[0]}x{size[1]} | " + " | ".join(f"{ms:.1f}" for ms in embree_ms) +
                f" | {rays_ms:.1f} | {number(1e3 / rays_ms if rays_ms else None)} | {off_ms:.1f} | "
                f"{on_ms:.1f} | {ratio(off_ms, rays_ms or None)} | {ratio(on_ms, rays_ms or None)} |")
        print(f"one thread each, median of {RUNS} runs, the same rays and triangles")
        print_table(
            ["scene", "triangles", "primary rays", "Embree primary Mrays/s", "ours, 4x4 packets", "ours / Embree",
             "ours, one by one", "ours / Embree", "shadow rays", "Embree shadow Mrays/s", "ours, packets of 16",
             "ours / Embree", "ours, one by one", "ours / Embree", "camera stage, traced", "ours / Embree",
             "camera stage, rasterized", "ours / Embree"],
            coherent_rows)
        print()
        print("incoherent rays: the integrator's glass and metal paths against the whole scene, "
              "a bake's photon rays against the photons' mesh")
        print_table(
            ["scene", "path rays", "Embree path Mrays/s", "ours, as the integrator traces them", "ours / Embree",
             "ours, closest-hit packets", "ours / Embree", "ours, one by one", "ours / Embree", "photons shot at",
             "triangles", "photon rays", "Embree photon Mrays/s", "ours, the bake's packets of 16", "ours / Embree",
             "ours, one by one", "ours / Embree"],
            incoherent_rows)
        print()
        print("one frame's rays as Embree single-ray queries against our whole frame (one thread, "
              "`game bench frame`, camera rays rasterized)")
        print_table(
            ["scene", "size", "Embree ms, camera rays", "Embree ms, shadow rays", "Embree ms, path rays",
             "Embree ms, the frame's rays", "fps those rays allow", "our frame ms, caustics off",
             "our frame ms, caustics on", "ours off / Embree's rays", "ours on / Embree's rays"],
            frame_rows)


def frame_milliseconds(table):
    """Per scene stem, the median frame ms with caustics off and on, from the table
    `game bench frame` prints."""
    frames = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) >= 5 and cells[0].endswith(".glb") and cells[2] in ("off", "on"):
            stem = os.path.splitext(os.path.basename(cells[0]))[0]
            frames.setdefault(stem, {})[cells[2]] = float(cells[4])
    return {stem: (ms["off"], ms["on"]) for stem, ms in frames.items()}


def load(folder, name, shape):
    """A raw little-endian f32 file of `game bench rays --dump`, as rows of `shape`."""
    rows = (-1, *shape) if isinstance(shape, tuple) else (-1, shape)
    return np.fromfile(os.path.join(folder, name), dtype="<f4").reshape(rows)


def print_table(columns, rows):
    """A Markdown table: the header of `columns`, then `rows` (already formatted)."""
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    for row in rows:
        print(row)


def rate(cell):
    """A Mrays/s cell of `game bench rays`, or None for "n/a"."""
    return None if cell == "n/a" else float(cell)


def embree_rate(embree, rays):
    """Embree's closest-hit Mrays/s on `rays` (rows of origin, direction), or None."""
    if len(rays) == 0:
        return None
    origins, directions = np.ascontiguousarray(rays[:, :3]), np.ascontiguousarray(rays[:, 3:])
    embree.run(origins, directions)  # warm-up (and the build)
    return len(rays) / median_seconds(lambda: embree.run(origins, directions)) / 1e6


def number(value):
    return "n/a" if value is None else f"{value:.2f}"


def ratio(ours, embree):
    return "n/a" if ours is None or embree is None else f"{ours / embree:.2f}"


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenes", nargs="+", help="the .glb files to measure")
    parser.add_argument("--width", type=int, default=360, help="image width in pixels (default 360)")
    parser.add_argument("--height", type=int, default=360, help="image height in pixels (default 360)")
    arguments = parser.parse_args()
    main(arguments.scenes, (arguments.width, arguments.height))
