"""Tracking jobs: the job model (`model`), the runner with its queue, slots and one finish
path (`runner`), the backends jobs run on (`backends`: a local child process per job, or
Dask), the playback gate (`gate`: pause, step, pace) and the event bus (`events`).

Imports: model <- gate, events <- backends <- runner; none imports this package's `__init__`.
"""

from .events import EventBus, JobEvent
from .model import DetectionsFile, Job, LiveState, check_detections, check_init
from .runner import SERVER_STOPPED, JobRunner

__all__ = [
    "SERVER_STOPPED",
    "DetectionsFile",
    "EventBus",
    "Job",
    "JobEvent",
    "JobRunner",
    "LiveState",
    "check_detections",
    "check_init",
]
