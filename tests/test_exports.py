"""Exports of the results document: each format parsed back by an independent reader
written here (xml.etree for CVAT, json for COCO, plain text for MOT and YOLO) and compared
with the document; the export endpoint and its errors through FastAPI's TestClient."""

from __future__ import annotations

import io
import json
import shutil
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fastapi.testclient import TestClient

from core.exports import merge_correction, to_coco, to_cvat_xml, to_mot, to_yolo_zip, track_spans
from core.synth import render_scene, tiny_scene, write_video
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
            tracks.append({"id": 1, "box": [10.0 + 3.3 * index, 20.25, 30.5, 40.0], "fitness": 2.0 + index / 10,
                           "state": state})
        if 2 <= index <= 4:
            tracks.append({"id": 2, "box": [150.0, 60.0, 80.0, 50.0], "fitness": 1.5, "state": "tracked"})
        frames.append({"frame": index, "tracks": tracks})
    return {"video": {"name": "clip.mp4", "frames": 10, "width": W, "height": H, "fps": 25.0},
            "params": {"fitness_threshold": 1.0}, "param_changes": [{"frame": 0, "params": {}}],
            "frames": frames, "tracks": track_spans(frames), "timing": {"frames_per_second": 1, "ms_per_frame": 1}}


def _tracked(doc: dict) -> dict[tuple[int, int], dict]:
    """(frame, id) -> track entry for every tracked box."""
    return {(f["frame"], t["id"]): t for f in doc["frames"] for t in f["tracks"] if t["state"] == "tracked"}


# MOT --------------------------------------------------------------------------------------


def test_mot_lines_are_the_tracked_boxes_with_frames_from_one() -> None:
    doc = _doc()
    rows = [line.split(",") for line in to_mot(doc).splitlines()]
    read = {(int(r[0]) - 1, int(r[1])): ([float(v) for v in r[2:6]], float(r[6])) for r in rows}
    assert all(r[7:] == ["-1", "-1", "-1"] for r in rows)
    expected = _tracked(doc)
    assert set(read) == set(expected)
    for key, track in expected.items():
        assert read[key][0] == pytest.approx(track["box"], abs=0.005)
        assert read[key][1] == pytest.approx(track["fitness"], abs=1e-4)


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
            boxes[int(box.get("frame"))] = ([xtl, ytl, xbr - xtl, ybr - ytl], box.get("outside") == "1")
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


# COCO -------------------------------------------------------------------------------------


def test_coco_round_trip() -> None:
    doc = _doc()
    coco = json.loads(json.dumps(to_coco(doc)))  # as a client receives it
    assert [c["name"] for c in coco["categories"]] == ["object"]
    images = {image["id"]: image for image in coco["images"]}
    assert sorted(image["frame"] for image in images.values()) == list(range(8))
    assert all(image["width"] == W and image["height"] == H for image in images.values())
    read = {}
    for ann in coco["annotations"]:
        assert ann["category_id"] == 1 and ann["iscrowd"] == 0
        assert ann["area"] == pytest.approx(ann["bbox"][2] * ann["bbox"][3], abs=0.05)
        read[(images[ann["image_id"]]["frame"], ann["attributes"]["track_id"])] = ann
    assert len({ann["id"] for ann in coco["annotations"]}) == len(coco["annotations"])
    expected = _tracked(doc)
    assert set(read) == set(expected)  # lost boxes are not annotations
    for key, track in expected.items():
        assert read[key]["bbox"] == pytest.approx(track["box"], abs=0.005)
        assert read[key]["score"] == pytest.approx(track["fitness"], abs=1e-4)


# YOLO -------------------------------------------------------------------------------------


def test_yolo_zip_normalised_lines_per_frame() -> None:
    doc = _doc()
    data = to_yolo_zip(doc)
    assert data == to_yolo_zip(doc)  # deterministic
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        names = archive.namelist()
        assert "data.yaml" in names and "object" in archive.read("data.yaml").decode()
        labels = sorted(n for n in names if n.startswith("labels/"))
        assert labels == [f"labels/frame_{i:06d}.txt" for i in range(8)]
        read = {}
        for name in labels:
            frame = int(name[len("labels/frame_"):-4])
            for line in archive.read(name).decode().splitlines():
                cls, cx, cy, w, h, track_id = line.split()
                assert cls == "0"
                read[(frame, int(track_id))] = [float(v) for v in (cx, cy, w, h)]
        assert archive.read("labels/frame_000005.txt") == b""  # nothing tracked there
    expected = _tracked(doc)
    assert set(read) == set(expected)
    for key, track in expected.items():
        x, y, w, h = track["box"]
        x2, y2 = min(x + w, W), min(y + h, H)  # track 2 sticks out of the image: clipped
        want = [(x + x2) / 2 / W, (y + y2) / 2 / H, (x2 - x) / W, (y2 - y) / H]
        assert read[key] == pytest.approx(want, abs=1e-6)
        assert all(0 <= v <= 1 for v in read[key])


# Corrections ------------------------------------------------------------------------------


def test_merge_correction_takes_the_new_track_from_the_frame_on() -> None:
    old = _doc()
    new_frames = [{"frame": i, "tracks": [{"id": 1, "box": [1.0, 2.0, 3.0, 4.0], "fitness": 9.0, "state": "tracked"}]}
                  for i in range(3, 10)]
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
    scene = render_scene(tiny_scene(160, 120, 12), seed=5)
    root = tmp_path_factory.mktemp("samples")
    (root / "mover").mkdir()
    write_video(root / "mover" / "video.mp4", scene.frames, 25.0)
    return root


@pytest.fixture
def client(tmp_path: Path, samples_dir: Path) -> Iterator[TestClient]:
    settings = Settings(data_dir=tmp_path / "data", samples_dir=samples_dir, static_dir=tmp_path / "none",
                        demo=False, viewer=False, workers=1, default_sample="mover")
    with TestClient(create_app(settings)) as test_client:
        yield test_client
    shutil.rmtree(tmp_path / "data", ignore_errors=True)


def _done_job(client: TestClient) -> str:
    job_id = client.post("/api/jobs", json={"sample": "mover", "init": [40, 40, 24, 16]}).json()["job_id"]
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
    assert mot.headers["content-disposition"] == f'attachment; filename="psotrack-{job_id[:8]}.mot.txt"'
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


def test_export_endpoint_errors(client: TestClient) -> None:
    missing = client.get("/api/jobs/nope/export?format=coco")
    assert missing.status_code == 404 and "nope" in missing.json()["detail"]
    # A job still queued behind a slow one (one worker, held to 1 frame per second).
    slow = client.post("/api/jobs", json={"sample": "mover", "init": [40, 40, 24, 16], "pace_fps": 1})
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
    job_id = client.post("/api/jobs", json={"sample": "mover", "init": box, "start_frame": 7}).json()["job_id"]
    _wait(client, job_id, lambda j: j["status"] == "done")
    doc = client.get(f"/api/jobs/{job_id}/results").json()
    assert doc["start_frame"] == 7 and doc["complete"] is True
    assert [f["frame"] for f in doc["frames"]] == list(range(7, 12))
    assert doc["frames"][0]["tracks"][0]["box"] == box
    assert doc["tracks"][0]["first_frame"] == 7 and doc["param_changes"][0]["frame"] == 7
    assert client.get(f"/api/jobs/{job_id}/export?format=mot").text.startswith("8,1,52.00,49.00")
    bad = client.post("/api/jobs", json={"sample": "mover", "init": box, "start_frame": 12})
    assert bad.status_code == 422 and "start_frame" in bad.json()["detail"]


def test_replay_is_exact_and_pauses_at_the_frame(client: TestClient) -> None:
    runner = client.app.state.runner
    library = client.app.state.library
    from core.params import make_params

    # The original: tracked from frame 2 with a parameter change applying from frame 6.
    original = runner.submit(library.sample("mover"), make_params({"seed": 3}), init_xywh=(44, 46, 24, 16),
                             start_frame=2, schedule={6: {"particles": 7}}).job_id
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
