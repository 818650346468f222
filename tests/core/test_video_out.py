"""Annotated video out: `psotrack track --video`, the drawing (core/annotate.py) and the H.264
writer (core/video_out.py).

The videos are written with PyAV's libx264 and read back with OpenCV's VideoCapture (its own
FFmpeg build), checked against the results document's boxes and the original clip's frames.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest
from support import REPO

from core.annotate import (
    LOST_ALPHA,
    SWARM_ALPHA,
    TRACK_COLOURS_HEX,
    AnnotateOptions,
    Annotator,
    line_width_px,
    track_colour_bgr,
)
from core.frames import open_frames
from core.types import SwarmTrace
from core.video_out import H264Writer, frame_rate, render_results_video

CLIP = REPO / "samples" / "three_movers" / "video.mp4"
COLOUR_TOLERANCE = 60.0  # BGR distance an H.264 (crf 20, 4:2:0) line pixel stays within
# Mean absolute difference of an undrawn patch to the original frame. H.264's ringing beside a
# line reaches 12.5 on a saturated red body (three_movers frame 100, 115 patches: median 3.3,
# the next worst 9.7); a line or label through the patch differs by tens.
PATCH_TOLERANCE = 16.0


def _fourcc(value: float) -> str:
    code = int(value)
    return "".join(chr((code >> 8 * i) & 0xFF) for i in range(4))


def _decode(path: Path) -> tuple[list[np.ndarray], cv2.VideoCapture]:
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened(), f"OpenCV cannot open {path}"
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    return frames, capture


def _top_level_boxes(path: Path) -> list[str]:
    """The MP4's top-level box types in file order."""
    data = path.read_bytes()
    boxes, at = [], 0
    while at + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[at : at + 8])
        if size == 1:
            size = struct.unpack(">Q", data[at + 8 : at + 16])[0]
        boxes.append(kind.decode("latin-1"))
        if size < 8:
            break
        at += size
    return boxes


def _distance(a: np.ndarray, b: tuple[int, int, int]) -> float:
    return float(np.linalg.norm(a.astype(float) - np.array(b, float)))


def _trail(doc: dict, track_id: int, index: int, frames: int = 40) -> list[np.ndarray]:
    """The centres the track's trail joins on frame `index` (its tracked frames in the last
    `frames`), as the results give them."""
    points = []
    for frame in doc["frames"][max(0, index - frames + 1) : index + 1]:
        for t in frame["tracks"]:
            if t["id"] == track_id and t["state"] == "tracked":
                x, y, w, h = t["box"]
                points.append(np.array([x + w / 2, y + h / 2]))
    return points


def _near_trail(points: list[np.ndarray], x: float, y: float, radius: float) -> bool:
    here = np.array([x, y])
    for a, b in zip(points, points[1:], strict=False):
        span = b - a
        t = np.clip(np.dot(here - a, span) / max(np.dot(span, span), 1e-9), 0, 1)
        if np.linalg.norm(here - (a + t * span)) < radius:
            return True
    return bool(points) and np.linalg.norm(here - points[-1]) < radius


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """`psotrack track samples/three_movers/video.mp4 --video out.mp4 --json out.json`."""
    out = tmp_path_factory.mktemp("cli")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "track",
            str(CLIP),
            "--video",
            str(out / "out.mp4"),
            "--json",
            str(out / "out.json"),
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "out.mp4: 150 frames at 25 fps" in result.stdout
    return out / "out.mp4", json.loads((out / "out.json").read_text())


def test_cli_video_is_h264_yuv420p_mp4_with_every_frame_at_the_clips_rate(tracked) -> None:
    path, doc = tracked
    frames, capture = _decode(path)
    original = cv2.VideoCapture(str(CLIP))
    assert len(frames) == len(doc["frames"]) == 150
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == 150
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(original.get(cv2.CAP_PROP_FPS)) == 25.0
    assert _fourcc(capture.get(cv2.CAP_PROP_FOURCC)) in ("h264", "avc1")
    assert _fourcc(capture.get(cv2.CAP_PROP_CODEC_PIXEL_FORMAT)) == "I420"  # yuv420p
    assert frames[0].shape == (480, 640, 3)
    boxes = _top_level_boxes(path)
    assert boxes.index("moov") < boxes.index("mdat"), f"not faststart: {boxes}"


def test_cli_video_draws_each_tracked_box_in_its_colour_where_the_results_put_it(tracked) -> None:
    path, doc = tracked
    annotated, _ = _decode(path)
    original, _ = _decode(CLIP)
    lw = line_width_px(640, 480)
    reach = lw // 2 + 1 + 3  # first pixel past the line on either side, plus margin
    checked = 0
    for frame in doc["frames"][40::10]:
        index = frame["frame"]
        for track in frame["tracks"]:
            if track["state"] != "tracked":
                continue
            x, y, w, h = track["box"]
            x0, y0, x1, y1 = round(x), round(y), round(x + w) - 1, round(y + h) - 1
            if x0 < 12 or y0 < 12 or x1 > 640 - 12 or y1 > 480 - 12:
                continue
            others = [t["box"] for t in frame["tracks"] if t is not track]
            if any(
                ox < x1 + 30 and ox + ow > x0 - 30 and oy < y1 + 30 and oy + oh > y0 - 30
                for ox, oy, ow, oh in others
            ):
                continue  # another box or its label nearby
            colour = track_colour_bgr(track["id"])
            image, source = annotated[index], original[index]
            ym = (y0 + y1) // 2
            trail = _trail(doc, track["id"], index)
            for px, py in ((x0, ym), (x1, ym), ((x0 + x1) // 2, y0), ((x0 + x1) // 2, y1)):
                assert _distance(image[py, px], colour) < COLOUR_TOLERANCE, (
                    f"frame {index} track {track['id']}: pixel ({px}, {py}) on the box edge is "
                    f"{image[py, px]}, not the track colour {colour}"
                )
            for edge, side in ((x0, -1), (x0, 1), (x1, -1), (x1, 1)):
                lo = edge + side * reach
                cols = slice(min(lo, lo + side * 3), max(lo, lo + side * 3) + 1)
                # A row of the patch clear of the track's trail (it runs through old centres).
                rows = [y0 + (y1 - y0) * k // 8 for k in range(2, 7)]
                clear = [r for r in rows if not _near_trail(trail, lo + side * 1.5, r, 8)]
                if not clear:
                    continue
                patch = (slice(clear[0] - 2, clear[0] + 3), cols)
                diff = np.abs(image[patch].astype(float) - source[patch].astype(float)).mean()
                assert diff < PATCH_TOLERANCE, (
                    f"frame {index} track {track['id']}: {diff:.1f} off the clip beside the edge "
                    f"at x {edge} ({'outside' if (side < 0) == (edge == x0) else 'inside'})"
                )
            checked += 1
    assert checked >= 15, f"only {checked} boxes were clear of the others to check"


def test_track_colours_are_the_web_uis() -> None:
    js = (REPO / "static" / "js" / "util.js").read_text()
    palette = re.search(r"PALETTE\s*=\s*\[([^\]]*)\]", js)
    assert palette is not None
    assert tuple(re.findall(r'"(#[0-9a-fA-F]{6})"', palette.group(1))) == TRACK_COLOURS_HEX
    assert track_colour_bgr(1) == (0x14, 0xFF, 0x39)  # "#39ff14" as BGR
    assert track_colour_bgr(11) == track_colour_bgr(1)


# Drawing, on plain frames (no codec) --------------------------------------------------


def _black() -> np.ndarray:
    return np.zeros((240, 320, 3), np.uint8)


def test_tracked_boxes_are_solid_and_lost_ones_dashed_and_faint() -> None:
    annotator = Annotator(AnnotateOptions(trail_frames=0, ids=False), (320, 240))
    tracks = [
        {"id": 1, "box": [20, 30, 100, 60], "state": "tracked"},
        {"id": 2, "box": [180, 100, 100, 80], "state": "lost"},
    ]
    image = annotator.draw(_black(), 0, tracks)
    solid = image[60, 20 - 1 : 20 + 2]  # the left edge, 3 px wide, centred on x 20
    assert (solid == track_colour_bgr(1)).all()
    top = image[100, 185:275]  # along the lost box's top edge
    faint = np.round(np.array(track_colour_bgr(2)) * LOST_ALPHA)
    lit = np.abs(top.astype(float) - faint).max(axis=1) <= 1
    dark = top.max(axis=1) == 0
    assert (lit | dark).all(), "a lost box is drawn in its faint colour only"
    assert 0.4 < lit.mean() < 0.8, f"dashes cover {lit.mean():.2f} of the edge"
    assert image[140, 230].max() == 0 and image[60, 70].max() == 0  # outlines, not filled
    hidden = Annotator(AnnotateOptions(trail_frames=0, ids=False, lost=False), (320, 240))
    assert hidden.draw(_black(), 0, tracks)[100, 185:275].max() == 0


def test_ids_label_boxes_and_the_input_frame_is_left_alone() -> None:
    frame = _black()
    box = {"id": 3, "box": [100, 100, 60, 40], "state": "tracked"}
    with_ids = Annotator(AnnotateOptions(trail_frames=0), (320, 240)).draw(frame, 0, [box])
    without = Annotator(AnnotateOptions(trail_frames=0, ids=False), (320, 240)).draw(
        frame, 0, [box]
    )
    assert frame.max() == 0
    tag = with_ids[80:98, 99:115]  # above the box's top-left corner
    assert (tag == track_colour_bgr(3)).all(axis=2).mean() > 0.5  # a filled tag in its colour
    assert (tag == 0).all(axis=2).any()  # with black text in it
    assert without[80:98, 99:115].max() == 0


def test_trails_join_the_centres_of_consecutive_tracked_frames() -> None:
    annotator = Annotator(AnnotateOptions(trail_frames=5, ids=False), (320, 240))
    image = None
    for index in range(4):  # the centre moves 20 px right per frame: (50, 100) -> (110, 100)
        box = {"id": 1, "box": [30 + 20 * index, 80, 40, 40], "state": "tracked"}
        image = annotator.draw(_black(), index, [box])
    assert image is not None
    colour = np.array(track_colour_bgr(1))
    assert np.abs(image[100, 55:65].astype(int) - colour).max() < 60  # inside the old boxes
    no_trail = Annotator(AnnotateOptions(trail_frames=0, ids=False), (320, 240))
    last = no_trail.draw(_black(), 3, [{"id": 1, "box": [90, 80, 40, 40], "state": "tracked"}])
    assert last[100, 55:65].max() == 0
    # Older than trail_frames: gone.
    for index in range(4, 12):
        image = annotator.draw(_black(), index, [])
    assert image is not None and image.max() == 0


def test_swarm_overlay_draws_every_particle_window_faintly() -> None:
    windows = np.array([[40.0, 40, 30, 20], [150, 120, 50, 40]])
    trace = SwarmTrace(
        track_id=2,
        positions_xywh=np.stack([windows - 5, windows]),  # last iteration = `windows`
        fitness=np.zeros((2, 2)),
        best_xywh=windows,
        best_fitness=np.zeros(2),
        candidates=np.array([0]),
        chosen=0,
        search_xywh=(0, 0, 320, 240),
    )
    on = Annotator(AnnotateOptions(trail_frames=0, swarm=True), (320, 240))
    image = on.draw(_black(), 0, [], [trace])
    faint = np.round(np.array(track_colour_bgr(2)) * SWARM_ALPHA)
    for x, y, w, h in windows.astype(int):
        assert np.abs(image[y + h // 2, x].astype(float) - faint).max() <= 1
        assert image[y + h // 2, x + w // 2].max() == 0
    off = Annotator(AnnotateOptions(trail_frames=0), (320, 240))
    assert off.draw(_black(), 0, [], [trace]).max() == 0


def test_options_are_checked() -> None:
    with pytest.raises(ValueError, match="trail_frames"):
        AnnotateOptions(trail_frames=-1)
    assert AnnotateOptions().cache_key() == "t40-i1-l1-s0"


# The writer -----------------------------------------------------------------------------


def test_writer_keeps_a_fractional_rate_and_pads_odd_sizes(tmp_path: Path) -> None:
    assert frame_rate(30000 / 1001) == Fraction(30000, 1001) and frame_rate(25.0) == 25
    path = tmp_path / "odd.mp4"
    with H264Writer(path, 101, 75, 30000 / 1001) as writer:
        for value in range(0, 250, 10):
            writer.write(np.full((75, 101, 3), value, np.uint8))
    frames, capture = _decode(path)
    assert len(frames) == 25
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(29.97, abs=0.01)
    assert frames[0].shape == (76, 102, 3)
    assert abs(int(frames[12][40, 50, 0]) - 120) <= 6  # grey through limited-range YUV
    with (
        pytest.raises(ValueError, match="frame must be 75x101x3"),
        H264Writer(tmp_path / "bad.mp4", 101, 75, 25) as writer,
    ):
        writer.write(np.zeros((10, 10, 3), np.uint8))


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--video", "{tmp}/o.avi"], "ending in .mp4"),
        (["--video", "{tmp}/missing/o.mp4"], "cannot write it"),
        (["--video", "{tmp}/o.mp4", "--trails", "-3"], "--trails must be in [0, 1000]"),
    ],
)
def test_cli_refuses_bad_video_options_with_exit_2(
    tmp_path: Path, extra: list[str], message: str
) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "track",
            str(CLIP),
            *[a.format(tmp=tmp_path) for a in extra],
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "o.avi").exists()


# Rendering a results document -----------------------------------------------------------


def test_rendered_results_equal_the_live_video_swarm_included(tmp_path: Path, tracked) -> None:
    """The server's render of stored results (the swarm from a deterministic re-run) shows
    what `psotrack track --swarm` drew live."""
    live_path = tmp_path / "live.mp4"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "track",
            str(CLIP),
            "--video",
            str(live_path),
            "--swarm",
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    _, doc = tracked
    rendered_path = tmp_path / "rendered.mp4"
    progress: list[int] = []
    summary = render_results_video(
        open_frames(CLIP),
        doc,
        rendered_path,
        AnnotateOptions(swarm=True),
        on_progress=lambda done, total: progress.append(done),
    )
    assert summary.frames == summary.swarm_frames == 150 and summary.swarm_note is None
    assert progress == list(range(1, 151))
    live, _ = _decode(live_path)
    rendered, _ = _decode(rendered_path)
    assert len(live) == len(rendered) == 150
    worst = max(
        np.abs(a.astype(int) - b.astype(int)).mean() for a, b in zip(live, rendered, strict=True)
    )
    assert worst < 0.5, f"frames differ by {worst:.2f} on average"
    plain, _ = _decode(tracked[0])
    assert np.abs(plain[60].astype(int) - live[60].astype(int)).mean() > 0.5  # the swarm shows


def test_swarm_overlay_stops_where_stored_results_differ_from_the_rerun(
    tmp_path: Path, tracked
) -> None:
    _, doc = tracked
    changed = json.loads(json.dumps(doc))
    changed["frames"][30]["tracks"][0]["box"][0] += 7
    summary = render_results_video(
        open_frames(CLIP), changed, tmp_path / "v.mp4", AnnotateOptions(swarm=True)
    )
    assert summary.frames == 150 and summary.swarm_frames == 30
    assert summary.swarm_note is not None and "frame 30" in summary.swarm_note


def test_a_partial_result_renders_only_its_frames(tmp_path: Path, tracked) -> None:
    _, doc = tracked
    partial = {**doc, "frames": doc["frames"][10:40], "start_frame": 10}
    summary = render_results_video(
        open_frames(CLIP), partial, tmp_path / "p.mp4", AnnotateOptions()
    )
    frames, _ = _decode(tmp_path / "p.mp4")
    assert summary.frames == len(frames) == 30
    with pytest.raises(ValueError, match="no frames"):
        render_results_video(
            open_frames(CLIP), {**doc, "frames": []}, tmp_path / "e.mp4", AnnotateOptions()
        )
