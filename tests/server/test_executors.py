"""The executor contract, run against the local executor (a process per job) and Dask (a
LocalCluster of two worker processes on 127.0.0.1; skipped without the `dask` extra).

Jobs run in parallel, progress arrives, cancel stops a running job within a second, a live
retune lands in `param_changes`, a killed worker's job is retried with identical results
(or fails cleanly when out of attempts), and results equal the in-process run for the
same seed.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from support import results_equal

from core import ParamFeed, make_params, open_frames, track_frames
from core.synth import render_scene, three_movers_scene, write_video
from server.executor.local import LocalExecutor
from server.executor.spec import JobFailed, JobSpec, VideoRef

PARAMS = make_params({"seed": 7}).to_dict()


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """~1 s of tracking work: three movers, 320x240, 240 frames."""
    scene = render_scene(three_movers_scene(320, 240, 240), seed=5)
    return write_video(tmp_path_factory.mktemp("clips") / "movers.mp4", scene.frames, 25.0)


@pytest.fixture(scope="module")
def reference(clip: Path) -> dict[str, Any]:
    return track_frames(open_frames(clip), make_params(PARAMS))


def _make(kind: str, **options: Any) -> Any:
    if kind == "dask":
        pytest.importorskip("distributed")
        from server.executor.dask import DaskExecutor

        return DaskExecutor(None, workers=2, **options)
    return LocalExecutor(workers=2, **options)


@pytest.fixture(scope="module", params=["local", "dask"])
def executor(request: pytest.FixtureRequest) -> Iterator[Any]:
    ex = _make(request.param, max_attempts=3)
    ex.start()
    yield ex
    ex.close()


class Events:
    """Collects a job's events; `wait(pred)` until one satisfies `pred`."""

    def __init__(self) -> None:
        self.items: list[dict[str, Any]] = []
        self.cond = threading.Condition()

    def __call__(self, event: dict[str, Any]) -> None:
        with self.cond:
            self.items.append({**event, "at": time.monotonic()})
            self.cond.notify_all()

    def wait(
        self, pred: Callable[[dict[str, Any]], bool], timeout_s: float = 30.0
    ) -> dict[str, Any]:
        with self.cond:
            found: list[dict[str, Any]] = []
            ok = self.cond.wait_for(
                lambda: found.extend(e for e in self.items if pred(e)) or found, timeout_s
            )
            assert ok, f"no such event within {timeout_s} s; got {[e['type'] for e in self.items]}"
            return found[0]

    def of(self, kind: str) -> list[dict[str, Any]]:
        with self.cond:
            return [e for e in self.items if e["type"] == kind]


class Background:
    """`executor.run(spec)` on a thread: `.doc`, `.error`, `.ended_at`."""

    def __init__(self, executor: Any, spec: JobSpec, events: Events) -> None:
        self.doc: dict[str, Any] | None = None
        self.error: BaseException | None = None
        self.ended_at = 0.0
        self.thread = threading.Thread(target=self._run, args=(executor, spec, events), daemon=True)
        self.thread.start()

    def _run(self, executor: Any, spec: JobSpec, events: Events) -> None:
        try:
            self.doc = executor.run(spec, events)
        except BaseException as error:
            self.error = error
        self.ended_at = time.monotonic()

    def join(self, timeout_s: float = 60.0) -> None:
        self.thread.join(timeout_s)
        assert not self.thread.is_alive(), "the job did not end"


def spec_for(executor: Any, clip: Path, job_id: str, **params: Any) -> JobSpec:
    return JobSpec(
        job_id, executor.video_ref(clip, clip.name), {**PARAMS, **params}, progress_interval_s=0.2
    )


def replay_in_process(clip: Path, changes: list[dict[str, Any]]) -> dict[str, Any]:
    """The in-process run with `changes` ([{frame, params}], as recorded) applied at their
    frames."""
    at = {c["frame"]: c["params"] for c in changes[1:]}
    params = make_params(PARAMS)

    class Scheduled(ParamFeed):
        frame = 0

        def take(self) -> Any:
            frame, self.frame = self.frame, self.frame + 1
            if frame in at:
                self.post(at[frame])
                return super().take()
            return None

    return track_frames(open_frames(clip), params, feed=Scheduled(params))


def without_name(doc: dict[str, Any]) -> dict[str, Any]:
    return {**doc, "video": {k: v for k, v in doc["video"].items() if k != "name"}}


def test_results_equal_the_in_process_run_and_progress_arrives(
    executor: Any, clip: Path, reference: dict[str, Any]
) -> None:
    events = Events()
    doc = executor.run(spec_for(executor, clip, f"eq-{executor.name}"), events)
    assert doc["complete"] is True and doc["video"]["name"] == clip.name
    assert results_equal(without_name(doc), without_name(reference))
    assert [e["type"] for e in events.items][0] == "started"
    done = [e["frames_done"] for e in events.of("progress")]
    assert len(done) >= 2 and done == sorted(done) and done[-1] == reference["frames_done"]
    assert sum(len(e["frames"]) for e in events.of("progress")) == reference["frames_done"]


def test_two_jobs_run_in_parallel(executor: Any, clip: Path) -> None:
    """Both jobs make progress while the other runs (the speed-up is measured by
    benchmarks/bench_scaleout.py: a shared 2-core CI box gives no stable ratio)."""
    events = [Events(), Events()]
    jobs = [
        Background(executor, spec_for(executor, clip, f"par{i}-{executor.name}"), events[i])
        for i in range(2)
    ]
    for job in jobs:
        job.join()
    assert all(job.doc is not None and job.doc["complete"] for job in jobs)
    first_progress = [e.of("progress")[0]["at"] for e in events]
    assert max(first_progress) < min(job.ended_at for job in jobs), (
        "one job ran only after the other"
    )
    pids = {e.of("started")[0]["pid"] for e in events}
    assert len(pids) == 2, "both jobs ran in the same process"


def test_cancel_stops_a_running_job_within_a_second(executor: Any, clip: Path) -> None:
    events = Events()
    job = Background(executor, spec_for(executor, clip, f"cancel-{executor.name}"), events)
    events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
    asked = time.monotonic()
    executor.cancel(f"cancel-{executor.name}")
    job.join()
    assert job.ended_at - asked < 1.0
    assert (
        job.doc is not None
        and job.doc["complete"] is False
        and job.doc["stopped_reason"] == "stopped"
    )
    assert 0 < job.doc["frames_done"] < 240
    # The slot is free again: the next job starts at once.
    asked = time.monotonic()
    nxt = Events()
    again = Background(executor, spec_for(executor, clip, f"after-cancel-{executor.name}"), nxt)
    nxt.wait(lambda e: e["type"] == "started", timeout_s=5)
    assert nxt.of("started")[0]["at"] - asked < 1.0
    executor.cancel(f"after-cancel-{executor.name}")
    again.join()


def test_a_live_retune_is_recorded_and_replays_identically(executor: Any, clip: Path) -> None:
    events = Events()
    job_id = f"retune-{executor.name}"
    job = Background(executor, spec_for(executor, clip, job_id), events)
    events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
    executor.retune(job_id, make_params({**PARAMS, "particles": 12, "iterations": 6}).to_dict())
    job.join()
    assert job.doc is not None and job.doc["complete"] is True
    changes = job.doc["param_changes"]
    assert len(changes) == 2 and changes[1]["params"] == {"particles": 12, "iterations": 6}
    assert 0 < changes[1]["frame"] < 240
    # Each change is reported as it takes effect: its frame and what changed.
    assert [{"frame": e["frame"], "params": e["changed"]} for e in events.of("params")] == (
        changes[1:]
    )
    assert results_equal(without_name(job.doc), without_name(replay_in_process(clip, changes)))


def test_a_killed_worker_is_retried_with_identical_results(executor: Any, clip: Path) -> None:
    events = Events()
    job_id = f"kill-{executor.name}"
    job = Background(executor, spec_for(executor, clip, job_id), events)
    beside_events = Events()
    beside = Background(
        executor, spec_for(executor, clip, f"beside-{executor.name}"), beside_events
    )
    started = events.wait(lambda e: e["type"] == "started")
    events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
    executor.retune(job_id, make_params({**PARAMS, "particles": 16}).to_dict())
    events.wait(lambda e: e["type"] == "params")
    beside_pid = beside_events.wait(lambda e: e["type"] == "started")["pid"]
    os.kill(started["pid"], signal.SIGKILL)
    job.join()
    beside.join()
    assert job.error is None, job.error
    assert job.doc is not None and job.doc["complete"] is True
    assert len(events.of("started")) >= 2  # attempt 2 (Dask may also rerun the job beside it)
    assert results_equal(
        without_name(job.doc), without_name(replay_in_process(clip, job.doc["param_changes"]))
    )
    assert len(job.doc["param_changes"]) == 2
    if beside_pid != started["pid"]:
        assert beside.doc is not None and beside.doc["complete"] is True
    _wait_for_workers(executor)
    assert executor.run(spec_for(executor, clip, f"after-kill-{executor.name}"), Events())[
        "complete"
    ]


def _wait_for_workers(executor: Any) -> None:
    if executor.name == "dask":
        executor.client.wait_for_workers(2, timeout=30)


@pytest.mark.parametrize("kind", ["local", "dask"])
def test_out_of_attempts_a_killed_job_fails_with_the_reason(kind: str, clip: Path) -> None:
    ex = _make(kind, max_attempts=1)
    ex.start()
    try:
        events = Events()
        job = Background(ex, spec_for(ex, clip, f"lost-{kind}"), events)
        pid = events.wait(lambda e: e["type"] == "started")["pid"]
        events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
        killed = time.monotonic()
        os.kill(pid, signal.SIGKILL)
        job.join()
        assert isinstance(job.error, JobFailed) and job.error.worker_lost, job.error
        assert "died" in str(job.error) and job.ended_at - killed < 10
        _wait_for_workers(ex)
        assert ex.run(spec_for(ex, clip, f"lost-after-{kind}"), Events())[
            "complete"
        ]  # still usable
    finally:
        ex.close()


def test_an_unreadable_clip_fails_with_a_clear_reason_and_disturbs_no_other_job(
    executor: Any, clip: Path, tmp_path: Path
) -> None:
    other_events = Events()
    other = Background(executor, spec_for(executor, clip, f"other-{executor.name}"), other_events)
    missing = JobSpec(
        f"missing-{executor.name}", VideoRef("gone.mp4", path=str(tmp_path / "gone.mp4")), PARAMS
    )
    with pytest.raises(JobFailed, match="cannot read gone.mp4 .*shared storage"):
        executor.run(missing, Events())
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a video" * 100)
    with pytest.raises(JobFailed):
        executor.run(
            JobSpec(f"garbage-{executor.name}", VideoRef("garbage.mp4", path=str(garbage)), PARAMS),
            Events(),
        )
    other.join()
    assert other.error is None and other.doc is not None and other.doc["complete"] is True


def test_orphans_of_a_previous_server_are_stopped(executor: Any, clip: Path) -> None:
    """A restarted server calls cancel_orphans(ids of jobs left running); on Dask that sets
    the job's cancel flag, which the orphaned attempt reads within a poll interval."""
    if executor.name != "dask":
        pytest.skip("local children die with their server")
    events = Events()
    job_id = "orphan-dask"
    job = Background(executor, spec_for(executor, clip, job_id), events)
    events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
    asked = time.monotonic()
    executor.cancel_orphans([job_id])
    job.join()
    assert job.ended_at - asked < 1.0 and job.doc is not None and job.doc["complete"] is False


def test_a_job_whose_server_went_away_stops_on_the_worker(executor: Any, clip: Path) -> None:
    """Dask lets a task compute on after its client is gone; the worker loop notices that
    the scheduler released it and stops (measured: 0.2 s after a SIGKILLed server)."""
    if executor.name != "dask":
        pytest.skip("Dask only")
    from server.executor.dask import TOPIC, DaskExecutor

    server = DaskExecutor(executor.cluster.scheduler_address)
    server.start()
    events = Events()
    job = Background(server, spec_for(server, clip, "gone-dask"), events)
    events.wait(lambda e: e["type"] == "progress" and e["frames_done"] > 0)
    server.client.close()  # the server's connection ends (as when its process dies)
    gone = time.time()
    job.join()
    time.sleep(1.5)
    mine = [(t, m) for t, m in executor.client.get_events(TOPIC) if m.get("job_id") == "gone-dask"]
    assert mine and mine[-1][0] - gone < 1.0, (
        f"progress {mine[-1][0] - gone:.2f} s after the server left"
    )
    assert mine[-1][1]["frames_done"] < 240
    server.close()


def test_dask_workers_run_without_the_malloc_trim_trap(
    executor: Any, clip: Path, reference: dict[str, Any]
) -> None:
    """The nanny's MALLOC_TRIM_THRESHOLD_=65536 made this per-frame numpy work 2x slower."""
    if executor.name != "dask":
        pytest.skip("Dask only")
    env = executor.client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_"))
    assert set(env.values()) == {None}, env
    in_process, on_worker = [], []
    for i in range(2):  # interleaved, best of two: the CI box is shared
        in_process.append(
            track_frames(open_frames(clip), make_params(PARAMS))["timing"]["ms_per_frame"]
        )
        on_worker.append(
            executor.run(spec_for(executor, clip, f"speed{i}"), Events())["timing"]["ms_per_frame"]
        )
    assert min(on_worker) <= 1.3 * min(in_process), (
        f"{on_worker} ms/frame on a worker, {in_process} in-process"
    )


def test_the_local_cluster_listens_on_loopback_only(executor: Any) -> None:
    if executor.name != "dask":
        pytest.skip("Dask only")
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    listening = {
        (c.laddr.ip, c.laddr.port)
        for p in [me, *me.children(recursive=True)]
        for c in p.net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    }
    assert listening and {ip for ip, _ in listening} == {"127.0.0.1"}, listening


def test_remote_dask_sends_small_clips_with_the_job_and_refuses_large_ones(
    executor: Any, clip: Path, reference: dict[str, Any]
) -> None:
    if executor.name != "dask":
        pytest.skip("Dask only")
    from server.executor.dask import DaskExecutor

    remote = DaskExecutor(
        executor.cluster.scheduler_address, max_attempts=3, inline_max_bytes=clip.stat().st_size
    )
    remote.start()
    try:
        ref = remote.video_ref(clip, clip.name)
        assert ref.path is None and ref.data == clip.read_bytes()
        doc = remote.run(JobSpec("inline-dask", ref, PARAMS), Events())
        assert results_equal(without_name(doc), without_name(reference))
        small = DaskExecutor(executor.cluster.scheduler_address, inline_max_bytes=1024)
        with pytest.raises(JobFailed, match="--shared-dir"):
            small.video_ref(clip, clip.name)
        shared = DaskExecutor(
            executor.cluster.scheduler_address, shared_dir=clip.parent, inline_max_bytes=1024
        )
        assert shared.video_ref(clip, clip.name).path == str(clip.resolve())
    finally:
        remote.close()
