"""core.frames.FrameReader: frames by index for playback give exactly what a seek gives,
in order, slightly out of order, backwards and far ahead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import mover_clip

from core.frames import FrameReader, VideoError, VideoFileSource


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return mover_clip(tmp_path_factory.mktemp("clip"), 160, 120, 60, seed=5)[0]


def test_reader_matches_seeking_in_any_order(clip: Path) -> None:
    source = VideoFileSource(clip)
    reader = FrameReader(clip, keep=4, max_forward=8)
    order = [0, 2, 1, 3, 5, 4, 6, 30, 31, 59, 10, 9, 58, 0]
    try:
        for index in order:
            assert np.array_equal(reader.read(index), source.read(index)), index
    finally:
        reader.close()
    with pytest.raises(VideoError, match="frame index"):
        reader.read(60)


def test_video_source_iterates_every_frame_each_time(clip: Path) -> None:
    """The first pass goes on from the capture that read the video's size; later passes (and
    one after `close`) open it again, and every pass gives the same 60 frames as seeking."""
    source = VideoFileSource(clip)
    first = list(source)
    second = list(source)
    assert len(first) == len(second) == 60
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    assert np.array_equal(first[0], source.read(0))
    assert np.array_equal(first[7], source.read(7))
    closed = VideoFileSource(clip)
    closed.close()
    assert len(list(closed)) == 60
