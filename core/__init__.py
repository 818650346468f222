"""psotrack's tracking core: Bayes-based object tracking boosted by particle swarm optimisation.

A plain library (no web or UI code): frame sources, motion detection, hue-histogram
appearance, PSO, the Bayes filter, the tracker and the results document.
"""

from .detection_file import DetectionTable, parse_detections, read_detections
from .frames import (
    ArraySource,
    FrameSource,
    ImageFolderSource,
    VideoError,
    VideoFileSource,
    VideoInfo,
    open_frames,
)
from .motion import MotionDetector
from .params import (
    PARAM_SPECS,
    PRESETS,
    ParamError,
    ParamFeed,
    ParamSpec,
    TrackerParams,
    make_params,
    parse_assignment,
    preset_params,
)
from .results import ResultsBuilder, TrackingError, results_to_mot, track_frames
from .tracker import Tracker
from .types import Detections, FrameUpdate, SwarmTrace, TrackOutput

__all__ = [
    "PARAM_SPECS",
    "PRESETS",
    "ArraySource",
    "DetectionTable",
    "Detections",
    "FrameSource",
    "FrameUpdate",
    "ImageFolderSource",
    "MotionDetector",
    "ParamError",
    "ParamFeed",
    "ParamSpec",
    "ResultsBuilder",
    "SwarmTrace",
    "TrackOutput",
    "TrackingError",
    "Tracker",
    "TrackerParams",
    "VideoError",
    "VideoFileSource",
    "VideoInfo",
    "make_params",
    "open_frames",
    "parse_assignment",
    "parse_detections",
    "preset_params",
    "read_detections",
    "results_to_mot",
    "track_frames",
]
