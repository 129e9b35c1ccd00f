"""Benchmark of the HTML viewer: page size, time to write it, and time until the page is
ready in headless Chromium (navigation to the viewer's first rendered frame), median of 3
loads, for pairs of about 10 k and 100 k faces with 30 frames, with one method
(intrinsic) and two (intrinsic, linear).

Pairs: the cheburashka rest pose → pose 01 (13 k faces), and spot Loop-subdivided twice
(94 k faces) → the same mesh twisted by 90° about its vertical axis from bottom to top.

Usage: python benchmarks/bench_viewer.py [--json PATH]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from common import DATA, json_option, write_results


def twisted(im: Any, mesh: Any) -> Any:
    import numpy as np

    p = mesh.positions
    height = (p[:, 1] - p[:, 1].min()) / np.ptp(p[:, 1])
    angle = 0.5 * np.pi * height
    c, s = np.cos(angle), np.sin(angle)
    x, z = p[:, 0] - p[:, 0].mean(), p[:, 2] - p[:, 2].mean()
    moved = np.column_stack([c * x + s * z, p[:, 1], -s * x + c * z])
    return mesh.with_positions(moved, name=f"{mesh.name} twisted")


def pairs(im: Any) -> dict[str, tuple[Any, Any]]:
    import numpy as np
    import trimesh

    rest = im.load(DATA / "cheburashka-poses" / "cheburashka.obj")
    pose = im.load(DATA / "cheburashka-poses" / "cheburashka__cheburashka-01.obj")
    spot = im.load(DATA / "spot" / "spot_triangulated.obj")
    vertices, faces = np.asarray(spot.positions), spot.face_vertices.reshape(-1, 3)
    vertices, faces = trimesh.remesh.subdivide_loop(vertices, faces, iterations=2)
    dense = im.Mesh.from_faces(vertices, faces, name="spot-loop2")
    return {"cheburashka 00→01": (rest, pose), "spot-loop2 twist": (dense, twisted(im, dense))}


def load_seconds(page_path: Path) -> float:
    from playwright.sync_api import sync_playwright

    from intrimorph.viewer import CHROMIUM_FLAGS, chromium_path

    executable = chromium_path()
    if executable is None:
        raise SystemExit("needs a Chromium (Debian's chromium, or INTRIMORPH_CHROMIUM)")
    times = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)
        for _ in range(3):
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            start = time.perf_counter()
            page.goto(page_path.as_uri(), timeout=120_000)
            page.wait_for_function("document.body.dataset.ready === '1'", timeout=120_000)
            times.append(time.perf_counter() - start)
            page.close()
        browser.close()
    return statistics.median(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    json_option(parser, "viewer")
    args = parser.parse_args()
    import intrimorph as im

    rows = []
    print(f"{'pair':>20} {'faces':>7} {'methods':>18} {'MB':>7} {'write s':>8} {'load s':>7}")
    with tempfile.TemporaryDirectory() as folder:
        for name, (a, b) in pairs(im).items():
            for methods in (["intrinsic"], ["intrinsic", "linear"]):
                morphs = [im.Morph(a, b, method=m) for m in methods]
                page = Path(folder) / "page.html"
                start = time.perf_counter()
                im.write_viewer(page, morphs, 30, title=name)
                written = time.perf_counter() - start
                row = {
                    "pair": name,
                    "faces": a.face_count,
                    "methods": methods,
                    "frames": 30,
                    "megabytes": page.stat().st_size / 1e6,
                    "write_s": written,
                    "load_s": load_seconds(page),
                }
                rows.append(row)
                print(
                    f"{name:>20} {a.face_count:>7} {','.join(methods):>18} "
                    f"{row['megabytes']:>7.2f} {written:>8.2f} {row['load_s']:>7.2f}"
                )
    write_results(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
