"""Exports of the results document, each opened with the tool its users open it with:
motmetrics' `loadtxt` for MOT, pycocotools (with a COCOeval self-check at AP 1.0) for COCO,
an XML parse against the CVAT for video 1.1 layout, and Ultralytics' dataset rules (checked
here by hand: the package is too heavy to install for a test) for YOLO; compared with the
document. The export endpoint and its errors through FastAPI's TestClient, with an upload
whose file name every export must carry."""

from __future__ import annotations

import io
import json
import os
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import cv2
import motmetrics as mm
import numpy as np
import pytest
import yaml
from fastapi.testclient import TestClient
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval
from support import make_settings, mover_clip

from core.exports import merge_correction, to_coco, to_cvat_xml, to_mot, to_yolo_zip, track_spans
from server.app import create_app
from server.settings import Settings

W, H = 200, 100


def _doc() -> dict:
    """Two tracks over 8 frames of a 10-frame clip: track 1 lost on frames 3-4 and absent
    on 5 (not in the frame's list), tracked again 6-7; track 2 born at 2, ends at 4."""
    frames = []
    for index in range(8):
        tracks = []
        if index != 5:
            state = "lost" if index in (3, 4) else "tracked"
            tracks.append(
                {
                    "id": 1,
                    "box": [10.0 + 3.3 * index, 20.25, 30.5, 40.0],
                    "fitness": 2.0 + index / 10,
                    "state": state,
                }
            )
        if 2 <= index <= 4:
            tracks.append(
                {"id": 2, "box": [150.0, 60.0, 80.0, 50.0], "fitness": 1.5, "state": "tracked"}
            )
        frames.append({"frame": index, "tracks": tracks})
    return {
        "video": {"name": "clip.mp4", "frames": 10, "width": W, "height": H, "fps": 25.0},
        "params": {"fitness_threshold": 1.0},
        "param_changes": [{"frame": 0, "params": {}}],
        "frames": frames,
        "tracks": track_spans(frames),
        "timing": {"frames_per_second": 1, "ms_per_frame": 1},
    }


def _tracked(doc: dict) -> dict[tuple[int, int], dict]:
    """(frame, id) -> track entry for every tracked box."""
    return {
        (f["frame"], t["id"]): t
        for f in doc["frames"]
        for t in f["tracks"]
        if t["state"] == "tracked"
    }


# MOT --------------------------------------------------------------------------------------


def test_mot_lines_are_the_tracked_boxes_with_frames_and_corners_from_one() -> None:
    doc = _doc()
    rows = [line.split(",") for line in to_mot(doc).splitlines()]
    read = {(int(r[0]) - 1, int(r[1])): ([float(v) for v in r[2:6]], float(r[6])) for r in rows}
    assert all(r[7:] == ["-1", "-1", "-1"] for r in rows)
    expected = _tracked(doc)
    assert set(read) == set(expected)
    for key, track in expected.items():
        x, y, w, h = track["box"]
        assert read[key][0] == pytest.approx(
            [x + 1, y + 1, w, h], abs=0.005
        )  # MOT's pixel (1, 1) is our (0, 0)
        assert read[key][1] == 1.0  # every row, each track's first included


def test_mot_opens_with_motmetrics(tmp_path: Path) -> None:
    doc = _doc()
    path = tmp_path / "mot.txt"
    path.write_text(to_mot(doc))
    table = mm.io.loadtxt(str(path), fmt="mot15-2D")
    expected = _tracked(doc)
    assert len(table) == len(expected)
    for (frame, track_id), track in expected.items():
        row = table.loc[(frame + 1, track_id)]
        # motmetrics takes MOT's x, y as 1-based and subtracts 1: the document's box comes back.
        assert [row["X"], row["Y"], row["Width"], row["Height"]] == pytest.approx(
            track["box"], abs=0.005
        )
    assert table["Confidence"].between(0, 1).all() and (table["Confidence"] == 1).all()


# CVAT -------------------------------------------------------------------------------------


def _read_cvat(text: str) -> dict[int, dict[int, tuple[list[float], bool]]]:
    root = ET.fromstring(text)
    assert root.tag == "annotations" and root.findtext("version") == "1.1"
    tracks = {}
    for track in root.findall("track"):
        assert track.get("label") == "object"
        boxes = {}
        for box in track.findall("box"):
            xtl, ytl, xbr, ybr = (float(box.get(k)) for k in ("xtl", "ytl", "xbr", "ybr"))
            assert box.get("keyframe") == "1" and box.get("occluded") == "0"
            boxes[int(box.get("frame"))] = (
                [xtl, ytl, xbr - xtl, ybr - ytl],
                box.get("outside") == "1",
            )
        tracks[int(track.get("id"))] = boxes
    return tracks


def test_cvat_boxes_ids_and_outside_flags() -> None:
    doc = _doc()
    text = to_cvat_xml(doc)
    root = ET.fromstring(text)
    assert root.findtext("meta/task/size") == "10"
    assert root.findtext("meta/task/original_size/width") == str(W)
    assert [n.text for n in root.findall("meta/task/labels/label/name")] == ["object"]
    tracks = _read_cvat(text)
    assert sorted(tracks) == [1, 2]
    # Track 1: frames 0..7 and the frame after its last; outside where lost (3, 4), absent
    # (5: the last box seen is repeated) and after the end (8).
    assert sorted(tracks[1]) == list(range(9))
    assert [f for f, (_, outside) in sorted(tracks[1].items()) if outside] == [3, 4, 5, 8]
    assert tracks[1][5][0] == pytest.approx(doc["frames"][4]["tracks"][0]["box"], abs=0.005)
    # Track 2: 2..4 tracked, 5 outside.
    assert sorted(tracks[2]) == [2, 3, 4, 5]
    assert [f for f, (_, outside) in sorted(tracks[2].items()) if outside] == [5]
    for (frame, track_id), track in _tracked(doc).items():
        box, outside = tracks[track_id][frame]
        assert not outside
        assert box == pytest.approx(track["box"], abs=0.011)


def test_cvat_track_ending_on_the_last_frame_has_no_box_past_the_clip() -> None:
    doc = _doc()
    doc["video"]["frames"] = 8
    tracks = _read_cvat(to_cvat_xml(doc))
    assert max(tracks[1]) == 7 and not tracks[1][7][1]


def test_cvat_xml_has_the_cvat_1_1_layout_and_the_clip_name() -> None:
    root = ET.fromstring(to_cvat_xml(_doc()))
    assert [child.tag for child in root][:2] == ["version", "meta"]
    assert all(child.tag == "track" for child in list(root)[2:])
    task = root.find("meta/task")
    assert task is not None
    for tag in (
        "name",
        "size",
        "mode",
        "overlap",
        "start_frame",
        "stop_frame",
        "labels",
        "original_size",
    ):
        assert task.find(tag) is not None, tag
    assert task.findtext("name") == "clip.mp4" and task.findtext("mode") == "interpolation"
    assert (task.findtext("start_frame"), task.findtext("stop_frame")) == ("0", "7")
    label = task.find("labels/label")
    assert (
        label is not None
        and label.findtext("name") == "object"
        and label.findtext("type") == "rectangle"
    )
    size = int(task.findtext("size") or 0)
    for track in root.findall("track"):
        assert set(track.attrib) == {"id", "label", "source"}
        frames = [int(box.get("frame") or -1) for box in track.findall("box")]
        assert frames == sorted(frames) and all(0 <= f < size for f in frames)
        for box in track.findall("box"):
            assert set(box.attrib) == {
                "frame",
                "keyframe",
                "outside",
                "occluded",
                "xtl",
                "ytl",
                "xbr",
                "ybr",
                "z_order",
            }
            assert box.get("outside") in ("0", "1") and box.get("keyframe") in ("0", "1")
            xtl, ytl, xbr, ybr = (float(box.get(k) or "nan") for k in ("xtl", "ytl", "xbr", "ybr"))
            assert xbr > xtl and ybr > ytl  # no degenerate box


# COCO -------------------------------------------------------------------------------------


def test_coco_round_trip_with_video_and_instance_fields() -> None:
    doc = _doc()
    coco = json.loads(json.dumps(to_coco(doc)))  # as a client receives it
    assert [c["name"] for c in coco["categories"]] == ["object"]
    assert coco["videos"] == [
        {"id": 1, "name": "clip.mp4", "width": W, "height": H, "fps": 25.0, "frames": 10}
    ]
    assert "clip.mp4" in coco["info"]["description"] and coco["info"]["video_name"] == "clip.mp4"
    images = {image["id"]: image for image in coco["images"]}
    assert sorted(image["frame_id"] for image in images.values()) == list(range(8))
    assert all(
        image["frame"] == image["frame_id"] and image["video_id"] == 1 for image in images.values()
    )
    assert all(image["width"] == W and image["height"] == H for image in images.values())
    read = {}
    for ann in coco["annotations"]:
        assert ann["category_id"] == 1 and ann["iscrowd"] == 0 and ann["video_id"] == 1
        assert ann["instance_id"] == ann["track_id"] == ann["attributes"]["track_id"]
        assert ann["area"] == pytest.approx(ann["bbox"][2] * ann["bbox"][3], abs=0.05)
        read[(images[ann["image_id"]]["frame_id"], ann["instance_id"])] = ann
    assert len({ann["id"] for ann in coco["annotations"]}) == len(coco["annotations"])
    assert coco["tracks"] == [
        {"id": 1, "category_id": 1, "video_id": 1},
        {"id": 2, "category_id": 1, "video_id": 1},
    ]
    expected = _tracked(doc)
    assert set(read) == set(expected)  # lost boxes are not annotations
    for key, track in expected.items():
        assert read[key]["bbox"] == pytest.approx(track["box"], abs=0.005)
        assert read[key]["score"] == pytest.approx(track["fitness"], abs=1e-4)


def _coco_self_ap(coco_dict: dict, tmp_path: Path) -> float:
    """COCOeval of an export against itself: its annotations as ground truth and as results."""
    path = tmp_path / "coco.json"
    path.write_text(json.dumps(coco_dict))
    truth = COCO(str(path))
    results = truth.loadRes(json.loads(path.read_text())["annotations"])
    evaluation = COCOeval(truth, results, "bbox")
    evaluation.evaluate()
    evaluation.accumulate()
    evaluation.summarize()
    return float(evaluation.stats[0])


def test_coco_opens_with_pycocotools_and_scores_ap_1_against_itself(tmp_path: Path) -> None:
    coco = to_coco(_doc())
    (tmp_path / "a.json").write_text(json.dumps(coco))
    truth = COCO(str(tmp_path / "a.json"))
    assert len(truth.getImgIds()) == 8 and truth.getCatIds() == [1]
    assert len(truth.getAnnIds()) == len(_tracked(_doc()))
    assert _coco_self_ap(coco, tmp_path) == 1.0


def test_coco_self_check_on_a_tracker_run_whose_target_leaves_the_frame(tmp_path: Path) -> None:
    # The AP 0.959 came from tracked boxes of zero width at the frame's edge.
    from core import ArraySource, preset_params, track_frames

    background = np.random.default_rng(0).integers(60, 200, (120, 160, 3), dtype=np.uint8)
    clip = np.repeat(background[None], 30, axis=0)
    for index in range(30):
        clip[index, 50:74, min(100 + 3 * index, 160) : min(120 + 3 * index, 160)] = (30, 40, 220)
    doc = track_frames(ArraySource(clip), preset_params("paper"), init_xywh=(100, 50, 20, 24))
    tracked = [t for f in doc["frames"] for t in f["tracks"] if t["state"] == "tracked"]
    assert tracked and all(min(t["box"][2:]) >= 2 for t in tracked)
    assert _coco_self_ap(to_coco(doc), tmp_path) == 1.0


# YOLO -------------------------------------------------------------------------------------


def _check_ultralytics_dataset(root: Path, *, images: bool) -> dict[tuple[int, int], list[float]]:
    """Ultralytics' rules for a detection dataset, checked by hand; returns (frame, track id)
    -> [cx, cy, w, h] read from labels/ paired with ids/."""
    data = yaml.safe_load((root / "data.yaml").read_text())
    for key in ("path", "train", "val", "names"):
        assert key in data, f"data.yaml has no {key}:"
    # An empty `path` is the folder holding data.yaml (a relative one would be taken from
    # Ultralytics' datasets folder, not from here).
    assert data["path"] is None or Path(data["path"]).is_absolute()
    base = Path(data["path"] or root)
    names = data["names"]
    assert names == {0: "object"}
    labels = sorted((root / "labels").glob("*.txt"))
    read: dict[tuple[int, int], list[float]] = {}
    for split in {data["train"], data["val"]}:
        folder = base / split
        found = sorted(folder.glob("*.jpg")) if folder.is_dir() else []
        if not images:
            assert not found
            continue
        assert found and len(found) == len(labels)
        for image_path in found:
            # Ultralytics' img2label_paths: /images/ -> /labels/, the suffix -> .txt.
            label_path = Path(
                str(image_path).replace(f"{os.sep}images{os.sep}", f"{os.sep}labels{os.sep}")
            ).with_suffix(".txt")
            assert label_path.is_file(), label_path
            image = cv2.imread(str(image_path))
            assert image is not None and image.shape[0] > 9 and image.shape[1] > 9
            assert image.shape[:2] == (H, W)
    for label_path in labels:
        frame = int(label_path.stem[len("frame_") :])
        rows = [line.split() for line in label_path.read_text().splitlines()]
        ids = (root / "ids" / label_path.name).read_text().split()
        assert len(ids) == len(rows)
        assert len({tuple(row) for row in rows}) == len(rows)  # Ultralytics drops duplicate rows
        for row, track_id in zip(rows, ids, strict=True):
            assert len(row) == 5, "labels require 5 columns"
            assert int(row[0]) in names
            cx, cy, w, h = (float(v) for v in row[1:])
            assert all(0 <= v <= 1 for v in (cx, cy, w, h)) and w > 0 and h > 0
            read[(frame, int(track_id))] = [cx, cy, w, h]
    return read


def _yolo_frames(count: int) -> list[tuple[int, np.ndarray]]:
    return [(i, np.full((H, W, 3), 20 * i, np.uint8)) for i in range(count)]


@pytest.mark.parametrize("with_images", [True, False])
def test_yolo_zip_is_an_ultralytics_dataset(tmp_path: Path, with_images: bool) -> None:
    doc = _doc()
    images = _yolo_frames(10) if with_images else None
    data = to_yolo_zip(doc, images=images)
    assert data == to_yolo_zip(doc, images=images)  # deterministic
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        names = archive.namelist()
        assert sorted(n for n in names if n.startswith("labels/")) == [
            f"labels/frame_{i:06d}.txt" for i in range(8)
        ]
        assert sorted(n for n in names if n.startswith("images/")) == (
            [f"images/frame_{i:06d}.jpg" for i in range(8)] if with_images else []
        )  # the document's frames
        assert archive.read("labels/frame_000005.txt") == b""  # nothing tracked there
        assert archive.read("mot.txt").decode() == to_mot(doc)
        assert '"clip.mp4"' in archive.read("data.yaml").decode()
        archive.extractall(tmp_path)
    read = _check_ultralytics_dataset(tmp_path, images=with_images)
    expected = _tracked(doc)
    assert set(read) == set(expected)
    for key, track in expected.items():
        x, y, w, h = track["box"]
        x2, y2 = min(x + w, W), min(y + h, H)  # track 2 sticks out of the image: clipped
        want = [(x + x2) / 2 / W, (y + y2) / 2 / H, (x2 - x) / W, (y2 - y) / H]
        assert read[key] == pytest.approx(want, abs=1e-6)
    if with_images:
        frame3 = cv2.imread(str(tmp_path / "images" / "frame_000003.jpg"))
        assert abs(float(frame3.mean()) - 60) < 2  # the frame given for index 3


# Corrections ------------------------------------------------------------------------------


def test_merge_correction_takes_the_new_track_from_the_frame_on() -> None:
    old = _doc()
    new_frames = [
        {
            "frame": i,
            "tracks": [{"id": 1, "box": [1.0, 2.0, 3.0, 4.0], "fitness": 9.0, "state": "tracked"}],
        }
        for i in range(3, 10)
    ]
    new = {**old, "frames": new_frames}
    merged = merge_correction(old, new, track_id=1, from_frame=3)
    assert old["frames"][3]["tracks"][0]["state"] == "lost"  # the input is unchanged
    boxes = {(f["frame"], t["id"]): t for f in merged["frames"] for t in f["tracks"]}
    assert boxes[(2, 1)] == old["frames"][2]["tracks"][0]
    for index in range(3, 10):
        assert boxes[(index, 1)]["box"] == [1.0, 2.0, 3.0, 4.0]
    assert boxes[(3, 2)]["box"] == [150.0, 60.0, 80.0, 50.0]  # the other track is kept
    assert [f["frame"] for f in merged["frames"]] == list(range(10))
    assert {"id": 1, "first_frame": 0, "last_frame": 9} in merged["tracks"]
    assert merged["corrections"] == [{"track_id": 1, "from_frame": 3}]
    # A new id for a new track.
    added = merge_correction(old, new, track_id=7, from_frame=3)
    assert {"id": 7, "first_frame": 3, "last_frame": 9} in added["tracks"]


# The endpoint -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("samples")
    mover_clip(root / "mover", 160, 120, 12, seed=5, name="video.mp4")
    return root


@pytest.fixture
def settings(tmp_path: Path, samples_dir: Path) -> Settings:
    return make_settings(tmp_path, samples_dir, workers=1)


def _done_job(client: TestClient) -> str:
    job_id = client.post("/api/jobs", json={"sample": "mover", "init": [40, 40, 24, 16]}).json()[
        "job_id"
    ]
    deadline = time.monotonic() + 30
    while client.get(f"/api/jobs/{job_id}").json()["status"] != "done":
        assert time.monotonic() < deadline, "the job did not finish"
        time.sleep(0.05)
    return job_id


def test_export_endpoint_every_format(client: TestClient) -> None:
    job_id = _done_job(client)
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    expected = _tracked(doc)
    assert expected

    mot = client.get(f"/api/jobs/{job_id}/export", params={"format": "mot"})
    assert mot.status_code == 200 and mot.headers["content-type"].startswith("text/plain")
    assert (
        mot.headers["content-disposition"]
        == f'attachment; filename="psotrack-{job_id[:8]}.mot.txt"'
    )
    assert len(mot.text.splitlines()) == len(expected)

    cvat = client.get(f"/api/jobs/{job_id}/export?format=cvat")
    assert cvat.headers["content-type"].startswith("application/xml")
    assert cvat.headers["content-disposition"].endswith('.cvat.xml"')
    tracks = _read_cvat(cvat.text)
    for (frame, track_id), track in expected.items():
        assert tracks[track_id][frame][0] == pytest.approx(track["box"], abs=0.011)

    coco = client.get(f"/api/jobs/{job_id}/export?format=coco")
    assert coco.headers["content-type"] == "application/json"
    assert coco.headers["content-disposition"].endswith('.coco.json"')
    assert len(coco.json()["annotations"]) == len(expected)

    yolo = client.get(f"/api/jobs/{job_id}/export?format=yolo")
    assert yolo.headers["content-type"] == "application/zip"
    assert yolo.headers["content-disposition"].endswith('.yolo.zip"')
    with zipfile.ZipFile(io.BytesIO(yolo.content)) as archive:
        assert len([n for n in archive.namelist() if n.startswith("labels/")]) == len(doc["frames"])
        jpegs = sorted(n for n in archive.namelist() if n.startswith("images/"))
        assert jpegs == [f"images/frame_{f['frame']:06d}.jpg" for f in doc["frames"]]
        first = cv2.imdecode(np.frombuffer(archive.read(jpegs[0]), np.uint8), cv2.IMREAD_COLOR)
        assert first.shape == (doc["video"]["height"], doc["video"]["width"], 3)
    bare = client.get(f"/api/jobs/{job_id}/export?format=yolo&images=false")
    with zipfile.ZipFile(io.BytesIO(bare.content)) as archive:
        assert not [n for n in archive.namelist() if n.startswith("images/")]
        assert "ffmpeg" in archive.read("data.yaml").decode()  # how to add them


def test_export_endpoint_errors(client: TestClient) -> None:
    missing = client.get("/api/jobs/nope/export?format=coco")
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]
    # A job still queued behind a slow one (one worker, held to 1 frame per second).
    slow = client.post(
        "/api/jobs", json={"sample": "mover", "init": [40, 40, 24, 16], "pace_fps": 1}
    )
    queued = client.post("/api/jobs", json={"sample": "mover"}).json()["job_id"]
    conflict = client.get(f"/api/jobs/{queued}/export?format=mot")
    assert conflict.status_code == 409 and "no results yet" in conflict.json()["detail"]
    client.delete(f"/api/jobs/{queued}")
    client.delete(f"/api/jobs/{slow.json()['job_id']}")
    bad = client.get(f"/api/jobs/{queued}/export?format=pascal")
    assert bad.status_code == 422
    detail = bad.json()["detail"]
    assert "pascal" in detail and all(name in detail for name in ("mot", "cvat", "coco", "yolo"))


def _wait(client: TestClient, job_id: str, until) -> dict:
    deadline = time.monotonic() + 30
    while True:
        job = client.get(f"/api/jobs/{job_id}").json()
        if until(job):
            return job
        assert time.monotonic() < deadline, f"job {job_id} stuck: {job}"
        time.sleep(0.05)


def test_start_frame_tracks_the_box_from_that_frame(client: TestClient) -> None:
    box = [52.0, 49.0, 24.0, 16.0]
    job_id = client.post(
        "/api/jobs", json={"sample": "mover", "init": box, "start_frame": 7}
    ).json()["job_id"]
    _wait(client, job_id, lambda j: j["status"] == "done")
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["start_frame"] == 7 and doc["complete"] is True
    assert [f["frame"] for f in doc["frames"]] == list(range(7, 12))
    assert doc["frames"][0]["tracks"][0]["box"] == box
    assert doc["tracks"][0]["first_frame"] == 7 and doc["param_changes"][0]["frame"] == 7
    assert client.get(f"/api/jobs/{job_id}/export?format=mot").text.startswith(
        "8,1,53.00,50.00"
    )  # x, y from 1
    bad = client.post("/api/jobs", json={"sample": "mover", "init": box, "start_frame": 12})
    assert bad.status_code == 422 and "start_frame" in bad.json()["detail"]


def test_replay_is_exact_and_pauses_at_the_frame(client: TestClient) -> None:
    runner = client.app.state.runner
    library = client.app.state.library
    from core.params import make_params

    # The original: tracked from frame 2 with a parameter change applying from frame 6.
    original = runner.submit(
        library.sample("mover"),
        make_params({"seed": 3}),
        init_xywh=(44, 46, 24, 16),
        start_frame=2,
        schedule={6: {"particles": 7}},
    ).job_id
    _wait(client, original, lambda j: j["status"] == "done")
    doc = client.get(f"/api/jobs/{original}/results").json()
    assert [c["frame"] for c in doc["param_changes"]] == [2, 6]
    answer = client.post(f"/api/jobs/{original}/replay", json={"frame": 8})
    assert answer.status_code == 201, answer.text
    assert answer.json()["viewer"] is False and answer.json()["frame"] == 8
    replay = answer.json()["job"]["job_id"]
    _wait(client, replay, lambda j: j["paused"] and j["frames_done"] == 9)
    time.sleep(0.2)
    assert client.get(f"/api/jobs/{replay}").json()["frames_done"] == 9  # it stays at frame 8
    so_far = client.get(f"/api/jobs/{replay}/results").json()
    assert so_far["frames"] == doc["frames"][:7]  # frames 2..8, box for box
    assert so_far["param_changes"] == doc["param_changes"]
    client.delete(f"/api/jobs/{replay}")
    outside = client.post(f"/api/jobs/{original}/replay", json={"frame": 1})
    assert outside.status_code == 422 and "[2, 11]" in outside.json()["detail"]
    assert client.post("/api/jobs/nope/replay", json={"frame": 1}).status_code == 404


def test_start_frame_is_stored_with_the_job_and_replays_after_a_restart(
    tmp_path: Path, samples_dir: Path
) -> None:
    settings = make_settings(tmp_path, samples_dir)
    box = [52.0, 49.0, 24.0, 16.0]
    with TestClient(create_app(settings)) as client:
        done = client.post(
            "/api/jobs", json={"sample": "mover", "init": box, "start_frame": 7}
        ).json()["job_id"]
        _wait(client, done, lambda j: j["status"] == "done")
        doc = client.get(f"/api/jobs/{done}/results").json()
        # Still running when the server stops: it has no complete results to read it from.
        cut = client.post(
            "/api/jobs", json={"sample": "mover", "start_frame": 3, "pace_fps": 2}
        ).json()["job_id"]
        _wait(client, cut, lambda j: j["status"] == "running")
    with TestClient(create_app(settings)) as client:
        jobs = {j["job_id"]: j for j in client.get("/api/jobs").json()}
        assert jobs[done]["start_frame"] == 7 and jobs[cut]["start_frame"] == 3
        assert jobs[cut]["status"] == "failed"
        answer = client.post(f"/api/jobs/{done}/replay", json={"frame": 9})
        assert answer.status_code == 201, answer.text
        replay = answer.json()["job"]
        assert replay["start_frame"] == 7
        _wait(client, replay["job_id"], lambda j: j["paused"] and j["frames_done"] == 10)
        so_far = client.get(f"/api/jobs/{replay['job_id']}/results").json()
        assert so_far["start_frame"] == 7 and so_far["frames"] == doc["frames"][:3]  # 7, 8, 9
        client.delete(f"/api/jobs/{replay['job_id']}")


def test_export_of_a_posted_document(client: TestClient) -> None:
    doc = _doc()
    answer = client.post("/api/exports?format=cvat&name=clip-corrected", json=doc)
    assert answer.status_code == 200, answer.text
    assert answer.headers["content-disposition"] == 'attachment; filename="clip-corrected.cvat.xml"'
    assert sorted(_read_cvat(answer.text)) == [1, 2]
    yolo = client.post("/api/exports?format=yolo", json=doc)
    assert yolo.headers["content-type"] == "application/zip"
    bad = client.post("/api/exports?format=coco", json={"frames": "nope"})
    assert bad.status_code == 422 and "frames" in bad.json()["detail"]
    unknown = client.post("/api/exports?format=voc", json=doc)
    assert unknown.status_code == 422 and "voc" in unknown.json()["detail"]
    assert client.post("/api/exports?format=mot&name=../x", json=doc).status_code == 422


def test_every_export_names_the_uploaded_file(
    client: TestClient, samples_dir: Path, tmp_path: Path
) -> None:
    with open(samples_dir / "mover" / "video.mp4", "rb") as handle:
        video = client.post(
            "/api/videos", files={"file": ("TUD-Stadtmitte.mp4", handle, "video/mp4")}
        ).json()
    job_id = client.post(
        "/api/jobs", json={"video_id": video["video_id"], "init": [40, 40, 24, 16]}
    ).json()["job_id"]
    _wait(client, job_id, lambda j: j["status"] == "done")
    name = "TUD-Stadtmitte.mp4"
    assert client.get(f"/api/jobs/{job_id}/results").json()["video"]["name"] == name
    cvat = ET.fromstring(client.get(f"/api/jobs/{job_id}/export?format=cvat").text)
    assert cvat.findtext("meta/task/name") == name
    coco = client.get(f"/api/jobs/{job_id}/export?format=coco").json()
    assert coco["info"]["video_name"] == name and name in coco["info"]["description"]
    assert coco["videos"][0]["name"] == name
    yolo = client.get(f"/api/jobs/{job_id}/export?format=yolo")
    with zipfile.ZipFile(io.BytesIO(yolo.content)) as archive:
        assert f'"{name}"' in archive.read("data.yaml").decode()
        archive.extractall(tmp_path)
    assert (tmp_path / "images" / "frame_000000.jpg").is_file()
    # A posted document (e.g. a corrected one) gets the frames when it names its video.
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    posted = client.post(f"/api/exports?format=yolo&video_id={video['video_id']}", json=doc)
    assert posted.status_code == 200 and posted.content == yolo.content
    assert client.post("/api/exports?format=yolo&video_id=nope", json=doc).status_code == 404
    # The video deleted: the labels alone, and a 409 saying so when the frames are asked for.
    assert client.delete(f"/api/videos/{video['video_id']}").status_code in (200, 204)
    gone = client.get(f"/api/jobs/{job_id}/export?format=yolo")
    assert gone.status_code == 409 and "images=false" in gone.json()["detail"]
    assert client.get(f"/api/jobs/{job_id}/export?format=yolo&images=false").status_code == 200
