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
