"""The HTML viewer and the video export: the page's data is the morph, the page renders
in headless Chromium from file:// with every method's pane and reacts to the slider, and
the videos read back with their frames and size and show A first and B last."""

from __future__ import annotations

import base64
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import intrimorph as im
from intrimorph.errors import VideoError, ViewerNotBuiltError

from conftest import ARTIFACTS, CUBE_FACES, CUBE_POSITIONS, browser_page, chromium_or_skip


def boxes() -> tuple[im.Mesh, im.Mesh]:
    """A box standing tall (along y) and the same box lying wide (along x)."""
    centred = CUBE_POSITIONS - 0.5
    tall = im.Mesh.from_faces(centred * [1.0, 3.0, 1.0], CUBE_FACES, name="tall")
    wide = im.Mesh.from_faces(centred * [3.0, 1.0, 1.0], CUBE_FACES, name="wide")
    return tall, wide


def read_page(path: Path) -> tuple[dict, dict[str, bytes]]:
    text = path.read_text(encoding="utf-8")
    meta = json.loads(
        re.search(
            r'<script id="intrimorph-meta" type="application/json">(.*?)</script>', text, re.S
        )
        .group(1)  # type: ignore[union-attr]
        .replace("<\\/", "</")
    )
    blobs = {
        name: base64.b64decode(data)
        for name, data in re.findall(
            r'<script class="intrimorph-blob" data-name="([^"]+)"[^>]*>([^<]*)</script>', text
        )
    }
    return meta, blobs


def test_the_page_carries_every_frame_within_its_quantisation_step(tmp_path: Path) -> None:
    example = im.load_example("figure")
    morphs = [im.Morph(example.a, example.b, method=m) for m in ("intrinsic", "linear")]
    page = im.viewer.write_viewer(tmp_path / "figure.html", morphs, 7, up="z")
    meta, blobs = read_page(page)
    assert [m["name"] for m in meta["methods"]] == ["intrinsic", "linear"]
    assert meta["times"][0] == 0.0 and meta["times"][-1] == 1.0 and len(meta["times"]) == 7
    triangles = np.frombuffer(blobs["triangles"], dtype="<u4").reshape(-1, 3)
    assert triangles.max() < example.a.vertex_count
    origin, step = np.array(meta["box"]["origin"]), np.array(meta["box"]["step"])
    for morph, method in zip(morphs, meta["methods"], strict=True):
        stored = np.frombuffer(blobs[method["positions"]], dtype="<u2").reshape(7, -1, 3)
        decoded = origin + step * stored
        expected = morph.frames(meta["times"])
        assert np.abs(decoded - expected).max() <= 0.5 * step.max() * (1 + 1e-9)
        assert len(method["metrics"]) == 7
        assert method["metrics"][0]["volume_ratio"] == pytest.approx(1.0)
    # The ends are A and B.
    first = origin + step * np.frombuffer(blobs["positions-linear"], dtype="<u2").reshape(7, -1, 3)
    assert np.abs(first[0] - example.a.positions).max() <= step.max()
    assert np.abs(first[-1] - example.b.positions).max() <= step.max()


def test_polygon_meshes_are_drawn_as_triangles_of_their_faces(tmp_path: Path) -> None:
    tall, wide = boxes()
    page = im.viewer.write_viewer(tmp_path / "boxes.html", [im.Morph(tall, wide)], 3)
    _, blobs = read_page(page)
    triangles = np.frombuffer(blobs["triangles"], dtype="<u4").reshape(-1, 3)
    assert len(triangles) == 12  # six quads
    assert set(np.unique(triangles)) == set(range(8))


def non_white_fraction(png: bytes) -> float:
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return float((np.abs(pixels - 255).sum(axis=2) > 30).mean())


def test_the_page_renders_from_file_with_every_pane_and_follows_the_slider(
    tmp_path: Path,
) -> None:
    example = im.load_example("figure")
    methods = ["intrinsic", "linear", "two-phase", "dg-blend"]
    morphs = [im.Morph(example.a, example.b, method=m) for m in methods]
    page_path = im.viewer.write_viewer(tmp_path / "figure.html", morphs, 11, up="z")
    with browser_page(page_path, 1400, 900) as (page, errors):
        assert page.url.startswith("file://")
        page.wait_for_function("document.body.dataset.ready !== undefined")
        assert page.evaluate("document.body.dataset.ready") == "1", page.inner_text("#app")
        panes = page.locator(".pane")
        assert panes.count() == len(methods)
        assert [panes.nth(k).get_attribute("data-method") for k in range(len(methods))] == methods
        before = [panes.nth(k).locator("canvas").screenshot() for k in range(len(methods))]
        assert all(non_white_fraction(png) > 0.01 for png in before)
        page.screenshot(path=str(ARTIFACTS / "viewer-t0.png"))
        label = page.inner_text("#time-label")
        # Move the slider as a user does: focus it and step with the keyboard.
        page.focus("#time")
        for _ in range(5):
            page.keyboard.press("ArrowRight")
        assert page.input_value("#time") == "5"
        assert page.inner_text("#time-label") != label and "0.500" in page.inner_text("#time-label")
        after = [panes.nth(k).locator("canvas").screenshot() for k in range(len(methods))]
        assert all(a != b for a, b in zip(after, before, strict=True))
        cells = page.eval_on_selector_all(
            "#frame-metrics tbody tr", "rows => rows.map(r => r.dataset.method)"
        )
        assert cells == methods
        assert page.locator(".plot canvas").count() == 3
        page.screenshot(path=str(ARTIFACTS / "viewer-t05.png"))
        # Play runs to the end.
        page.click("#play")
        page.wait_for_function("document.getElementById('time').value === '10'", timeout=10000)
    assert not errors, errors


def silhouette_aspect(frame: np.ndarray) -> float:
    """Height over width of the region the (blue) shape covers in an RGB frame; the
    pane's label is grey, so it does not count."""
    rgb = frame.astype(int)
    ink = rgb[..., 2] - rgb[..., 0] > 25
    rows, columns = np.nonzero(ink.any(axis=1))[0], np.nonzero(ink.any(axis=0))[0]
    return (rows[-1] - rows[0] + 1) / (columns[-1] - columns[0] + 1)


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_videos_read_back_with_their_frames_and_show_a_then_b(tmp_path: Path, suffix: str) -> None:
    import imageio.v3 as iio

    chromium_or_skip()
    tall, wide = boxes()
    target = tmp_path / f"boxes{suffix}"
    im.viewer.write_video(target, [im.Morph(tall, wide)], 12, size=(320, 240))
    frames = iio.imread(target, index=None)
    assert frames.shape[:3] == (12, 240, 320)
    for k in range(11):
        assert np.abs(frames[k + 1].astype(int) - frames[k].astype(int)).mean() > 0.05, k
    assert silhouette_aspect(frames[0]) > 1.3  # standing tall: A
    assert silhouette_aspect(frames[-1]) < 0.8  # lying wide: B
    ARTIFACTS.mkdir(exist_ok=True)
    iio.imwrite(ARTIFACTS / f"video-first{suffix}.png", frames[0])
    assert not list(tmp_path.glob(".*"))  # nothing temporary left


def test_cli_view_and_morph_html_write_pages(tmp_path: Path) -> None:
    tall, wide = boxes()
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(tall, a)
    im.save(wide, b)
    cli = [sys.executable, "-m", "intrimorph.cli"]
    view = subprocess.run(
        [*cli, "view", str(a), str(b), "-o", str(tmp_path / "v.html"), "--frames", "4", "-q",
         "--methods", "intrinsic,linear,two-phase"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert view.returncode == 0, view.stderr
    meta, _ = read_page(tmp_path / "v.html")
    assert [m["name"] for m in meta["methods"]] == ["intrinsic", "linear", "two-phase"]
    morph = subprocess.run(
        [*cli, "morph", str(a), str(b), "-o", str(tmp_path / "out"), "--frames", "3", "-q",
         "--html"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert morph.returncode == 0, morph.stderr
    meta, _ = read_page(tmp_path / "out" / "morph.html")
    assert len(meta["times"]) == 3


def test_bad_video_requests_exit_2_and_write_nothing(tmp_path: Path) -> None:
    tall, wide = boxes()
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    im.save(tall, a)
    im.save(wide, b)
    cli = [sys.executable, "-m", "intrimorph.cli", "view", str(a), str(b)]
    wrong = subprocess.run(
        [*cli, "-o", str(tmp_path / "v.html"), "--video", str(tmp_path / "v.avi"), "-q"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert wrong.returncode == 2 and "a video is .mp4 or .gif" in wrong.stderr
    assert "Traceback" not in wrong.stderr and not (tmp_path / "v.avi").exists()
    size = subprocess.run(
        [*cli, "-o", str(tmp_path / "w.html"), "--size", "10x10"], capture_output=True, text=True
    )
    assert size.returncode == 2 and "WIDTHxHEIGHT" in size.stderr
    assert not (tmp_path / "v.html").exists()  # refused before any work


def test_a_machine_without_chromium_is_told_what_to_install(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(im.viewer, "chromium_path", lambda: None)
    tall, wide = boxes()
    with pytest.raises(VideoError, match="needs a Chromium: install Debian's chromium"):
        im.viewer.write_video(tmp_path / "x.mp4", [im.Morph(tall, wide)], 3)
    assert not (tmp_path / "x.mp4").exists()


def test_an_install_without_the_bundle_says_how_to_build_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from importlib import resources

    monkeypatch.setattr(resources, "files", lambda package: tmp_path)
    tall, wide = boxes()
    with pytest.raises(ViewerNotBuiltError, match="npm ci && npm run build"):
        im.viewer.write_viewer(tmp_path / "v.html", [im.Morph(tall, wide)], 3)
    assert not (tmp_path / "v.html").exists()
