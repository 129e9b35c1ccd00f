"""The interactive morph viewer and video export.

:func:`write_viewer` writes one self-contained HTML file: the bundled viewer (three.js,
built from the ``viewer/`` sub-project into ``intrimorph/_viewer/viewer.js``) and the
morph's data, so that it opens from disk with no network. One WebGL pane per method on
one orbit camera, a time slider with play/pause, the frame's metrics and a plot of each
metric against t.

The data is compact: one triangle index array (uint32), and per method its positions
quantised to uint16 per coordinate over the bounding box of every frame of every method
(a step of 1/65535 of the box, far below a pixel), base64-encoded in script tags. Only
positions change between frames.

:func:`write_video` renders the same page offscreen in headless Chromium (through
Playwright, which drives a Chromium that is already installed: Debian's ``chromium``, or
the one named by ``INTRIMORPH_CHROMIUM``) and encodes the frames with imageio (MP4
through imageio-ffmpeg's ffmpeg, GIF through Pillow): the video looks exactly like the
page.
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .computed import METRIC, TIME_KEY, ComputedMorph, Progress, check_frame_rate, jsonable
from .errors import VideoError, ViewerNotBuiltError
from .outputs import atomic_file

if TYPE_CHECKING:
    from .morph import Morph

#: The metrics each frame shows (and the page plots), in this order; the page takes them
#: with their descriptions from its data, so the viewer's script names none.
SHOWN_METRICS = ("volume_ratio", "mean_edge_error", "self_intersections")

_BUILD_HINT = (
    "build it with Node.js: `npm ci && npm run build` in the viewer/ folder of the source "
    "tree, then reinstall (`pip install .`)"
)

_NO_CHROMIUM = (
    "video export needs a Chromium: install Debian's chromium (apt-get install chromium) "
    "or set INTRIMORPH_CHROMIUM to a Chromium or Chrome executable"
)

#: How Chromium runs headless here: software WebGL (SwiftShader), no background traffic.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def viewer_bundle() -> str:
    """The bundled viewer's JavaScript; :class:`ViewerNotBuiltError` when it was not built."""
    asset = resources.files("intrimorph").joinpath("_viewer").joinpath("viewer.js")
    if not asset.is_file():
        raise ViewerNotBuiltError(
            f"the HTML viewer is not built in this installation: {_BUILD_HINT}"
        )
    return asset.read_text(encoding="utf-8")


def render_triangles(morph: Morph) -> npt.NDArray[np.uint32]:
    """(T, 3) uint32: the morph's faces split into triangles for drawing (polygons by the
    engine's triangulation of A; the split is for display only)."""
    return np.ascontiguousarray(morph.a.triangles, dtype=np.uint32)


def quantisation_box(frames: Sequence[npt.NDArray[np.float64]]) -> tuple[np.ndarray, np.ndarray]:
    """The origin and (3,) step of the uint16 grid over every position of ``frames``."""
    lo = np.min([f.reshape(-1, 3).min(axis=0) for f in frames], axis=0)
    hi = np.max([f.reshape(-1, 3).max(axis=0) for f in frames], axis=0)
    extent = np.maximum(hi - lo, 1e-12 * max(1.0, float(np.abs(hi).max())))
    return lo, extent / 65535.0


def quantise(
    positions: npt.NDArray[np.float64], origin: np.ndarray, step: np.ndarray
) -> npt.NDArray[np.uint16]:
    """(N, V, 3) positions as uint16 on the grid ``origin + step · k``."""
    grid = np.rint((positions - origin) / step)
    quantised: npt.NDArray[np.uint16] = np.clip(grid, 0, 65535).astype("<u2")
    return quantised


def viewer_document(
    computed: Sequence[ComputedMorph],
    *,
    title: str,
    up: str = "y",
    frames_per_second: float = 10.0,
) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The page's metadata and binary blobs for ``computed`` (one evaluated morph per
    method, all on the same connectivity and times)."""
    if not computed:
        raise ValueError("the viewer needs at least one morph")
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    at = computed[0].times
    origin, step = quantisation_box([c.positions for c in computed])
    blobs = {"triangles": render_triangles(computed[0].morph).tobytes()}
    methods = []
    for result in computed:
        name = f"positions-{result.method}"
        blobs[name] = quantise(result.positions, origin, step).tobytes()
        rows = [{key: row.get(key) for key in (TIME_KEY, *SHOWN_METRICS)} for row in result.metrics]
        methods.append({"name": result.method, "positions": name, "metrics": rows})
    meta = {
        "format": "intrimorph-viewer",
        "version": 1,
        "title": title,
        "up": up,
        "times": [float(t) for t in at],
        "vertex_count": computed[0].morph.a.vertex_count,
        "frames_per_second": frames_per_second,
        "box": {"origin": origin.tolist(), "step": step.tolist()},
        "methods": methods,
        "plotted": [[key, METRIC[key].description] for key in SHOWN_METRICS],
    }
    return meta, blobs


def computed_for(
    morphs: Sequence[Morph],
    frames: int,
    times: Sequence[float] | None,
    computed: Sequence[ComputedMorph] | None,
    *,
    self_intersections: bool,
    progress: Progress | None = None,
) -> list[ComputedMorph]:
    """``computed`` when given, else ``morphs`` evaluated and measured once each at
    ``times`` (or ``frames`` evenly spaced t)."""
    from .computed import compute_morph
    from .morph import frame_times

    if computed is not None:
        return list(computed)
    at = frame_times(frames) if times is None else np.asarray(times, dtype=np.float64)
    results = []
    for k, morph in enumerate(morphs):
        results.append(compute_morph(morph, at, self_intersections=self_intersections))
        if progress:
            progress("methods", k + 1, len(morphs))
    return results


def page_html(meta: dict[str, Any], blobs: dict[str, bytes], bundle: str) -> str:
    """The self-contained page."""
    # "</" must not appear inside a script element; JSON allows escaping the slash.
    meta_json = json.dumps(jsonable(meta), allow_nan=False).replace("</", "<\\/")
    blob_tags = "\n".join(
        f'<script class="intrimorph-blob" data-name="{html.escape(name)}" '
        f'type="application/octet-stream">{base64.b64encode(data).decode("ascii")}</script>'
        for name, data in blobs.items()
    )
    return f"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(meta["title"])}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 12px; color: #222; background: #fafafa; }}
h1 {{ font-size: 1.1rem; margin: 0 0 8px; }}
#panes {{ display: flex; gap: 8px; width: 100%; }}
.pane {{ position: relative; background: #fff; border: 1px solid #ddd; }}
.pane canvas {{ display: block; }}
.pane-label {{ position: absolute; left: 6px; top: 4px; font-weight: 600; font-size: 0.85rem;
  pointer-events: none; }}
#controls {{ display: flex; align-items: center; gap: 10px; margin: 10px 0; }}
#time {{ flex: 1; }}
#time-label {{ font-variant-numeric: tabular-nums; min-width: 15em; }}
#frame-metrics {{ border-collapse: collapse; font-size: 0.85rem; margin-bottom: 10px; }}
#frame-metrics td, #frame-metrics th {{ border: 1px solid #ddd; padding: 2px 8px;
  text-align: right; font-variant-numeric: tabular-nums; }}
#plots {{ display: flex; flex-wrap: wrap; gap: 12px; }}
.plot {{ margin: 0; }} .plot figcaption {{ font-size: 0.8rem; }}
.viewer-error {{ color: #b00; font-weight: 600; }}
</style>
<script id="intrimorph-meta" type="application/json">{meta_json}</script>
{blob_tags}
</head>
<body>
<div id="app"></div>
<script>{bundle}</script>
</body>
</html>
"""


def write_viewer(
    path: str | os.PathLike[str],
    morphs: Sequence[Morph],
    frames: int = 30,
    *,
    title: str | None = None,
    up: str = "y",
    frames_per_second: float = 10.0,
    progress: Progress | None = None,
    times: Sequence[float] | None = None,
    computed: Sequence[ComputedMorph] | None = None,
    inputs: Sequence[str | os.PathLike[str]] = (),
) -> Path:
    """Writes the viewer page for ``morphs`` (one per method, same connectivity) with
    ``frames`` frames at t = k / (frames − 1), or at ``times``, atomically, never over
    one of ``inputs``. Returns the path. ``computed``: the morphs already evaluated and
    measured (:func:`intrimorph.export.compute_morph`, with ``self_intersections``)."""
    from .outputs import check_output_file, input_paths

    sources = input_paths(inputs)
    check_output_file(path, sources)
    bundle = viewer_bundle()  # fail before any work when it is missing
    results = computed_for(
        morphs, frames, times, computed, self_intersections=True, progress=progress
    )
    meta, blobs = viewer_document(
        results,
        title=title or " vs ".join(r.method for r in results),
        up=up,
        frames_per_second=frames_per_second,
    )
    target = Path(path)
    with atomic_file(target, inputs=sources) as temporary:
        temporary.write_text(page_html(meta, blobs, bundle), encoding="utf-8")
    return target


def chromium_path() -> str | None:
    """The Chromium to drive: ``INTRIMORPH_CHROMIUM``, else the first of chromium,
    chromium-browser, google-chrome on the PATH; None when there is none."""
    named = os.environ.get("INTRIMORPH_CHROMIUM")
    if named:
        return named
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


@contextmanager
def open_page(page_path: Path, size: tuple[int, int]) -> Iterator[Any]:
    """A headless Chromium page showing the viewer page at ``page_path``, ready."""
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError as error:
        raise VideoError(
            "video export needs Playwright: pip install 'intrimorph[video]'"
        ) from error
    executable = chromium_path()
    if executable is None:
        raise VideoError(_NO_CHROMIUM)
    width, height = size
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                page.goto(page_path.resolve().as_uri())
                page.wait_for_function("document.body.dataset.ready !== undefined")
                if page.evaluate("document.body.dataset.ready") != "1":
                    raise VideoError(f"the viewer did not start: {page.inner_text('#app')}")
                yield page
            finally:
                browser.close()
    except PlaywrightError as error:
        raise VideoError(f"headless Chromium failed: {error}") from error


def render_frames(page_path: Path, size: tuple[int, int]) -> list[npt.NDArray[np.uint8]]:
    """Every frame of the viewer page as an RGB image of the panes (H, W, 3) uint8."""
    import io

    from PIL import Image

    images = []
    with open_page(page_path, size) as page:
        count = int(page.evaluate("window.intrimorphViewer.frameCount"))
        # The panes alone, side by side: the video shows the shapes, not the controls.
        page.add_style_tag(
            content="h1, #controls, #frame-metrics, #plots { display: none !important; }"
            " body { margin: 0; background: #fff; } .pane { border: none; }"
        )
        page.evaluate("document.body.classList.add('video-mode'); window.intrimorphViewer.layout()")
        panes = page.locator("#panes")
        for k in range(count):
            page.evaluate(f"window.intrimorphViewer.setFrame({k})")
            png = panes.screenshot(type="png")
            images.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB")))
    return images


def video_suffix(path: Path) -> str:
    """``.mp4`` or ``.gif``, from the name; :class:`VideoError` for anything else."""
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise VideoError(f"{path}: a video is .mp4 or .gif, not {suffix or 'no extension'}")
    return suffix


def check_video(path: str | os.PathLike[str], inputs: Sequence[Path] = ()) -> None:
    """Refuses, before any work, a video that cannot be made: not .mp4 or .gif, the
    video packages or Chromium missing, the path an input, a folder, or in a folder that
    cannot be written. Nothing is created."""
    from importlib.util import find_spec

    from .outputs import check_output_file

    video_suffix(Path(path))
    check_output_file(path, inputs)
    missing = [name for name in ("playwright", "imageio", "imageio_ffmpeg") if not find_spec(name)]
    if missing:
        raise VideoError(
            f"{path}: video export needs {', '.join(missing)}: pip install 'intrimorph[video]'"
        )
    if chromium_path() is None:
        raise VideoError(f"{path}: {_NO_CHROMIUM}")


def write_video(
    path: str | os.PathLike[str],
    morphs: Sequence[Morph],
    frames: int = 30,
    *,
    size: tuple[int, int] = (640, 480),
    frames_per_second: float = 10.0,
    up: str = "y",
    title: str | None = None,
    progress: Progress | None = None,
    times: Sequence[float] | None = None,
    computed: Sequence[ComputedMorph] | None = None,
    inputs: Sequence[str | os.PathLike[str]] = (),
) -> Path:
    """Writes an MP4 (``.mp4``) or GIF (``.gif``) of ``morphs`` side by side, ``frames``
    frames (or ``times``) at ``frames_per_second``, rendered by the viewer in headless
    Chromium in a window of ``size`` (width, height) pixels; atomically, never over one
    of ``inputs``. ``computed``: the morphs already evaluated. Returns the path."""
    import tempfile

    from .outputs import input_paths

    sources = input_paths(inputs)
    check_video(path, sources)  # refused before any work
    check_frame_rate(frames_per_second)
    bundle = viewer_bundle()
    results = computed_for(
        morphs, frames, times, computed, self_intersections=False, progress=progress
    )
    meta, blobs = viewer_document(
        results, title=title or " vs ".join(r.method for r in results), up=up,
        frames_per_second=frames_per_second,
    )  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="intrimorph-video-") as folder:
        page = Path(folder) / "page.html"
        page.write_text(page_html(meta, blobs, bundle), encoding="utf-8")
        return render_video(page, path, size=size, frames_per_second=frames_per_second,
                            progress=progress, inputs=sources)  # fmt: skip


def render_video(
    page: Path,
    path: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (640, 480),
    frames_per_second: float = 10.0,
    progress: Progress | None = None,
    inputs: Sequence[Path] = (),
) -> Path:
    """Writes the MP4 or GIF of a viewer ``page`` written by :func:`write_viewer`, every
    frame it holds, atomically. Returns the path."""
    target = Path(path)
    check_video(target, inputs)
    check_frame_rate(frames_per_second)
    suffix = video_suffix(target)
    import imageio.v3 as iio

    images = render_frames(page, size)
    if progress:
        progress("render", len(images), len(images))
    # Codecs want even sizes; the panes' box can be odd.
    height, width = (d - d % 2 for d in images[0].shape[:2])
    stack = np.stack([image[:height, :width] for image in images])
    with atomic_file(target, inputs=inputs) as temporary:
        if suffix == ".mp4":
            try:
                iio.imwrite(
                    temporary, stack, extension=".mp4", plugin="FFMPEG",
                    fps=frames_per_second, codec="libx264", macro_block_size=1,
                    ffmpeg_log_level="error",
                )  # fmt: skip
            except (ImportError, RuntimeError) as error:
                raise VideoError(f"{target}: MP4 encoding failed: {error}") from error
        else:
            iio.imwrite(
                temporary, stack, extension=".gif", plugin="pillow",
                duration=1000.0 / frames_per_second, loop=0,
            )  # fmt: skip
    return target
