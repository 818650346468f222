"""Running the tracker over a live source: frames as the stream delivers them, results into
a rolling window, until the job is stopped or the stream ends for good."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .params import ParamFeed, TrackerParams
from .rolling import RollingResults
from .streams import LiveSource
from .tracker import Tracker
from .types import FrameUpdate

OnFrame = Callable[[FrameUpdate, np.ndarray], None]
# (frame, the parameters that changed from it on, the full set now in force)
OnChange = Callable[[int, dict[str, Any], TrackerParams], None]


def track_stream(
    source: LiveSource,
    params: TrackerParams,
    results: RollingResults,
    *,
    init_xywh: tuple[float, float, float, float] | None = None,
    feed: ParamFeed | None = None,
    on_frame: OnFrame | None = None,
    on_change: OnChange | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> str | None:
    """Track `source` (opened) into `results` until `should_stop()`, the end of a `file://`
    clip, or a failure reconnecting cannot mend (StreamError, raised). Returns why it
    stopped ('stopped', 'ended'), for the job's record.

    Each frame keeps the number the stream gave it (frames dropped for pacing, and gaps,
    leave numbers out); parameter changes posted to `feed` apply from the next frame, and
    `on_change` hears of each as it applies. `on_frame` is called after each frame; while it
    blocks (a paused job), the source goes on reading and drops what waits (counted).
    """
    info = source.info
    tracker = Tracker(params, frame_size=(info.width, info.height), init_xywh=init_xywh)
    for item in source.frames(should_stop):
        for gap in source.take_gaps():
            results.add_gap(gap)
        if feed is not None:
            new = feed.take()
            if new is not None:
                changed = results.record_change(item.index, tracker.params, new)
                tracker.set_params(new)
                if changed and on_change is not None:
                    on_change(item.index, changed, new)
        tracker.frame_index = item.index
        started = time.perf_counter()
        update = tracker.update(item.image)
        results.add(update, seconds=time.perf_counter() - started)
        results.set_stream(source.stats, url=source.url.display)
        if on_frame is not None:
            on_frame(update, item.image)
    for gap in source.take_gaps():
        results.add_gap(gap)
    results.set_stream(source.stats, url=source.url.display)
    return "stopped" if should_stop is not None and should_stop() else "ended"
