"""Process settings of the tracking server, built once (by `serve_cmd` or a test) and passed down.

Nothing here reads the environment at import time; `default_data_dir()` reads
XDG_DATA_HOME only when called, from `serve_cmd`.
"""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass, field
from pathlib import Path

from .limits import MediaLimits

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent


def default_data_dir(environ: dict[str, str] | None = None) -> Path:
    """$XDG_DATA_HOME/psotrack, or ~/.local/share/psotrack."""
    env = os.environ if environ is None else environ
    base = env.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "psotrack"


def is_loopback(host: str) -> bool:
    """True for 'localhost' and loopback addresses (127.0.0.0/8, ::1)."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_engine(engine: str) -> str:
    """`engine` if it is 'local', 'dask' or tcp:// / tls:// HOST:PORT; else ValueError."""
    if engine in ("local", "dask"):
        return engine
    scheme, sep, rest = engine.partition("://")
    host, _, port = rest.rpartition(":")
    if not sep or scheme not in ("tcp", "tls") or not host or not port.isdigit():
        raise ValueError(
            f"engine must be 'local', 'dask' or tcp://HOST:PORT (or tls://), got {engine!r}"
        )
    return engine


@dataclass(frozen=True)
class Settings:
    """Everything the server process is configured with.

    max_upload_bytes: an upload larger than this is refused with 413 while it streams.
    max_video_width / max_video_height / max_video_pixels / max_video_frames /
    max_video_duration_s / max_video_bit_depth: larger claims are refused (422) before a frame
    is decoded.
    decode_memory_bytes: decoded bytes of the decodes running at once (503 beyond).
    default_sample: the sample tracked at start-up when `demo` is on.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    viewer_port: int = 8080
    data_dir: Path = field(default_factory=default_data_dir)
    workers: int = 2
    max_upload_bytes: int = 500 * 1024 * 1024
    token: str | None = None
    demo: bool = True
    viewer: bool = True
    samples_dir: Path = REPO_DIR / "samples"
    static_dir: Path = REPO_DIR / "static"
    default_sample: str = "three_movers"
    max_video_width: int = 4096
    max_video_height: int = 4096
    max_video_frames: int = 100_000
    # Pixels of one frame (width x height) and frames / fps of a clip; larger claims are refused
    # (422) from the container's header, before a frame is decoded.
    max_video_pixels: int = 4096 * 4096
    max_video_duration_s: float = 6 * 3600.0
    max_video_bit_depth: int = 10
    # Decoded bytes (width x height x 3 x frames in flight) of the decodes running at once; one
    # more is answered 503 with Retry-After: upload_retry_after_s.
    decode_memory_bytes: int = 512 * 1024 * 1024
    # RLIMIT_AS of each local job's process (`--job-memory-mb`): None derives it from the media
    # limits (`MediaLimits.job_address_space_bytes`), 0 sets none. A job over it fails alone.
    job_memory_bytes: int | None = None
    # An upload probe's child process is killed after this long (422).
    decode_timeout_s: float = 120.0
    # Test hook: while this file exists, decoding children abort (a decoder crash).
    decode_fault_file: Path | None = None
    upload_chunk_bytes: int = 1024 * 1024
    # Uploads received at once (each holds a connection and a file being written, then a
    # full decode); one more is answered 503 with Retry-After: upload_retry_after_s.
    max_concurrent_uploads: int = 4
    upload_retry_after_s: int = 5
    # uvicorn's limits (serve_cmd): connections at once (more are answered 503), seconds an
    # idle keep-alive connection stays open, largest request head in bytes (more: 400).
    max_connections: int = 256
    keep_alive_s: int = 5
    max_request_head_bytes: int = 64 * 1024
    # A connection that sends no complete request head for this long is closed (slowloris).
    request_head_timeout_s: float = 10.0
    # How often a running job's progress is written to SQLite (it is served live from memory).
    progress_flush_s: float = 1.0
    # How long DELETE waits for a running job to stop before answering.
    cancel_wait_s: float = 5.0
    # Where jobs run (see server/executor.py): 'local' (this machine), 'dask' (a Dask
    # LocalCluster on 127.0.0.1) or a Dask scheduler 'tcp://HOST:PORT' / 'tls://HOST:PORT'.
    engine: str = "local"
    # Live (queued or running) jobs at once; one more is refused with 429 naming this limit.
    # Every running local job is a child process (paused ones too); `workers` of them compute
    # at a time.
    max_live_jobs: int = 16
    # A folder every Dask worker can read at the same path (clips under it are sent by path).
    shared_dir: Path | None = None
    # Clips outside `shared_dir` up to this size are sent to remote workers with the job.
    inline_video_max_bytes: int = 64 * 1024 * 1024
    # Attempts a Dask job gets when its worker dies (1 = fail at the first loss). A local job's
    # process that dies fails its job at once (a native crash there would only repeat).
    max_attempts: int = 3
    # A job's detections file (MOTChallenge det.txt, uploaded with POST /api/jobs) larger
    # than this is refused with 413 while it streams. MOT17's largest det.txt is about 3 MiB.
    max_detections_bytes: int = 32 * 1024 * 1024
    # Live streams (server/streams): what POST /api/streams may open (host names, IP
    # addresses, CIDR networks, 'device', 'device:N', 'file:/folder'; empty: streams off),
    # frames of results each stream job keeps, and stream jobs at once (one more: 429).
    allow_stream_hosts: tuple[str, ...] = ()
    stream_window_frames: int = 3000
    max_streams: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "data_dir", Path(self.data_dir))
        object.__setattr__(self, "samples_dir", Path(self.samples_dir))
        object.__setattr__(self, "static_dir", Path(self.static_dir))
        if self.shared_dir is not None:
            object.__setattr__(self, "shared_dir", Path(self.shared_dir))
        if self.decode_fault_file is not None:
            object.__setattr__(self, "decode_fault_file", Path(self.decode_fault_file))
        check_engine(self.engine)
        from .streams.guard import StreamHosts

        object.__setattr__(self, "allow_stream_hosts", tuple(self.allow_stream_hosts))
        StreamHosts.parse(self.allow_stream_hosts)  # ValueError naming a bad entry
        for name in ("stream_window_frames", "max_streams"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.max_live_jobs < 1:
            raise ValueError(f"max_live_jobs must be at least 1, got {self.max_live_jobs}")
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be at least 1, got {self.max_attempts}")
        if self.workers < 1:
            raise ValueError(f"workers must be at least 1, got {self.workers}")
        for name in (
            "max_upload_bytes",
            "max_detections_bytes",
            "max_video_width",
            "max_video_height",
            "max_video_pixels",
            "max_video_frames",
            "max_video_duration_s",
            "max_video_bit_depth",
            "decode_memory_bytes",
            "decode_timeout_s",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.job_memory_bytes is not None and self.job_memory_bytes < 0:
            raise ValueError(
                f"job_memory_bytes must be 0 (no limit) or positive, got {self.job_memory_bytes}"
            )
        for name in ("port", "viewer_port"):
            value = getattr(self, name)
            if not 0 <= value <= 65535:
                raise ValueError(f"{name} must be in [0, 65535], got {value}")
        for name in (
            "max_concurrent_uploads",
            "upload_retry_after_s",
            "max_connections",
            "keep_alive_s",
            "max_request_head_bytes",
            "request_head_timeout_s",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")

    @property
    def media_limits(self) -> MediaLimits:
        return MediaLimits(
            max_width=self.max_video_width,
            max_height=self.max_video_height,
            max_pixels=self.max_video_pixels,
            max_frames=self.max_video_frames,
            max_duration_s=self.max_video_duration_s,
            max_bit_depth=self.max_video_bit_depth,
        )

    @property
    def job_address_space_bytes(self) -> int:
        """RLIMIT_AS of a local job's process in bytes; 0: no limit."""
        if self.job_memory_bytes is None:
            return self.media_limits.job_address_space_bytes
        return self.job_memory_bytes

    @property
    def videos_dir(self) -> Path:
        return self.data_dir / "videos"

    @property
    def detections_dir(self) -> Path:
        """Jobs' detection files, `<job_id>.det.txt`."""
        return self.data_dir / "detections"

    @property
    def results_dir(self) -> Path:
        return self.data_dir / "results"

    @property
    def db_path(self) -> Path:
        return self.data_dir / "psotrack.sqlite3"
