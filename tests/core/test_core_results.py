"""The results document as a core value: one builder, a snapshot that later frames do not
change, a round trip through its JSON form that keeps fields beyond SPEC's, a clear error
for a dict that is not one, and the one correction merge."""

from __future__ import annotations

import json

import pytest

from core.params import make_params
from core.results import ResultsBuilder, ResultsDocument


def track(tid: int, x: float, state: str = "tracked") -> dict:
    return {"id": tid, "box": [x, 10.0, 4.0, 4.0], "fitness": 0.5, "state": state}


def built() -> ResultsBuilder:
    builder = ResultsBuilder({"name": "clip", "frames": 5}, make_params({}), None, start_frame=2)
    builder.add_record({"frame": 2, "tracks": [track(1, 0.0)]})
    builder.add_record({"frame": 3, "tracks": [track(1, 1.0), track(2, 5.0, "lost")]})
    builder.add_change(3, {"particles": 9})
    return builder


def test_a_snapshot_is_not_changed_by_later_frames() -> None:
    builder = built()
    snapshot = builder.snapshot(stopped_reason="stopped")
    builder.add_record({"frame": 4, "tracks": [track(2, 6.0)]})
    doc = snapshot.to_dict()
    assert doc["complete"] is False and doc["stopped_reason"] == "stopped"
    assert [f["frame"] for f in doc["frames"]] == [2, 3] and doc["frames_done"] == 2
    assert doc["tracks"] == [{"id": 1, "first_frame": 2, "last_frame": 3}]  # lost: not a span
    assert doc["start_frame"] == 2 and doc["param_changes"][-1] == {
        "frame": 3,
        "params": {"particles": 9},
    }
    final = builder.document(complete=True)
    assert final["tracks"][-1] == {"id": 2, "first_frame": 4, "last_frame": 4}


def test_the_json_form_round_trips_with_extra_fields() -> None:
    doc = {**built().document(complete=True), "passes": 3, "corrections": []}
    again = ResultsDocument.from_dict(json.loads(json.dumps(doc))).to_dict()
    assert again == doc


def test_a_dict_that_is_not_a_document_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="'frames'"):
        ResultsDocument.from_dict({"video": {}, "params": {}, "param_changes": []})


def test_a_correction_replaces_one_track_from_its_frame() -> None:
    old = built().build(complete=True)
    new = ResultsBuilder({"name": "clip"}, make_params({}), (1, 10, 4, 4), start_frame=3)
    new.add_record({"frame": 3, "tracks": [track(1, 9.0)]})
    merged = old.with_correction(new.build(complete=True), track_id=1, from_frame=3).to_dict()
    assert merged["frames"][0]["tracks"] == [track(1, 0.0)]  # before the frame: as it was
    assert {t["id"]: t["box"][0] for t in merged["frames"][1]["tracks"]} == {2: 5.0, 1: 9.0}
    assert merged["corrections"] == [{"track_id": 1, "from_frame": 3}]
    assert old.to_dict()["frames"][1]["tracks"][0]["box"][0] == 1.0  # the input is unchanged
