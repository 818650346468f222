"""The viser viewer without a browser: scene handles against a generated clip's exact
ground truth, controls driving a real JobRunner (by handle and over viser's own protocol),
fixed node names (memory flat), port clash and a clean stop."""

from __future__ import annotations

import dataclasses
import shutil
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from support import free_port, make_settings, wait_until
from viser_client import ViserProtocolClient

from core import Tracker, make_params
from core.params import PRESETS
from core.synth import render_scene, tiny_scene, write_video
from server.jobs import JobRunner
from server.library import Library
from server.settings import Settings
from server.store import Store
from server.viewer import Viewer, ViewerPortInUse, check_port_free
from server.viewer import geometry as geo
from server.viewer import scene as scene_mod

W, H, FRAMES, FPS = 320, 240, 40, 25.0


@pytest.fixture(scope="module")
def scene() -> Any:
    return render_scene(tiny_scene(W, H, FRAMES), seed=5)


@pytest.fixture(scope="module")
def samples_dir(tmp_path_factory: pytest.TempPathFactory, scene: Any) -> Path:
    root = tmp_path_factory.mktemp("samples")
    (root / "mover").mkdir()
    write_video(root / "mover" / "video.mp4", scene.frames, FPS)
    (root / "other").mkdir()
    shutil.copy(root / "mover" / "video.mp4", root / "other" / "video.mp4")
    return root


@pytest.fixture
def stack(
    tmp_path: Path, samples_dir: Path
) -> Iterator[tuple[Settings, Store, Library, JobRunner]]:
    settings = make_settings(tmp_path, samples_dir, viewer=True, viewer_port=0)
    settings.data_dir.mkdir(parents=True)
    store = Store(settings.db_path, settings.results_dir)
    library = Library(settings, store)
    runner = JobRunner(settings, store, library)
    runner.start()
    yield settings, store, library, runner
    runner.shutdown(timeout_s=5)
    store.close()


@pytest.fixture
def viewer(stack: tuple[Settings, Store, Library, JobRunner]) -> Iterator[Viewer]:
    _, _, library, runner = stack
    view = Viewer(runner, library, port=0).start()
    yield view
    view.stop()


def tracked_updates(scene: Any, **changes: Any) -> list[tuple[Any, np.ndarray]]:
    """core.Tracker on the clip, single target from the ground-truth first box."""
    x, y, w, h = scene.gt_at(0)[0, 2:6]
    tracker = Tracker(make_params(changes), frame_size=(W, H), init_xywh=(x, y, w, h))
    return [(tracker.update(frame), frame) for frame in scene.frames]


def segments_px(points: np.ndarray) -> np.ndarray:
    return geo.world_to_px(geo.live_segments(points), (W, H), scene_mod.PPU)


# Geometry ---------------------------------------------------------------------------------


def test_pixel_to_world_mapping_matches_the_image_plane() -> None:
    corners = geo.px_to_world(np.array([[0, 0], [640, 480], [320, 240]]), (640, 480), 100.0, -0.01)
    np.testing.assert_allclose(
        corners, [[-3.2, -2.4, -0.01], [3.2, 2.4, -0.01], [0, 0, -0.01]], atol=1e-6
    )
    np.testing.assert_allclose(
        geo.world_to_px(corners, (640, 480), 100.0), [[0, 0], [640, 480], [320, 240]], atol=1e-4
    )


def test_box_edges_dashes_and_fixed_capacity() -> None:
    edges = geo.box_edges_px(np.array([[10, 20, 30, 40]]))
    assert edges.shape == (4, 2, 2)
    assert {tuple(p) for p in edges.reshape(-1, 2)} == {(10, 20), (40, 20), (40, 60), (10, 60)}
    dashes = geo.dashed_edges_px(np.array([[0, 0, 100, 50]]), 5)
    assert dashes.shape == (20, 2, 2)
    lengths = np.linalg.norm(dashes[:, 1] - dashes[:, 0], axis=-1)
    np.testing.assert_allclose(lengths[:5], 10.0)  # top edge: 5 dashes of a tenth of 100 px
    assert (
        geo.capacity_for(0, 16) == 16
        and geo.capacity_for(17, 16) == 32
        and geo.capacity_for(96, 8) == 128
    )
    padded = geo.pad_segments(geo.boxes_segments(np.array([[0, 0, 5, 5]]), (10, 10), 1.0, 0.0), 16)
    assert padded.shape == (16, 2, 3) and len(geo.live_segments(padded)) == 4
    with pytest.raises(ValueError, match="capacity"):
        geo.pad_segments(np.zeros((5, 2, 3)), 4)


def test_swarm_points_rise_with_window_scale() -> None:
    pos = np.array([[[0, 0, 10, 10], [0, 0, 12, 12], [0, 0, 2, 2]]], dtype=float)  # (1, 3, 4)
    pts = geo.swarm_points_3d(pos, 10.0, (100, 100), 10.0, 0.6, 2.0)
    np.testing.assert_allclose(pts[0, :, 2], [-0.6, -1.0, -0.05], atol=1e-6)  # the last: clamped
    np.testing.assert_allclose(pts[0, :, :2], [[-4.5, -4.5], [-4.4, -4.4], [-4.9, -4.9]], atol=1e-6)


# Scene handles ------------------------------------------------------------------------------


def test_chosen_window_lies_on_the_ground_truth_box(viewer: Viewer, scene: Any) -> None:
    updates = tracked_updates(scene)
    for update, frame in updates:
        viewer.push(update, frame)
    last, _ = updates[-1]
    (track,) = last.tracks
    assert track.state == "tracked"
    slot = next(s for s in viewer.scene.slots if s.track_id == track.track_id)
    box_px = segments_px(slot.box.handle.points)
    assert box_px.shape == (4, 2, 2)
    gt = scene.gt_at(FRAMES - 1)[0, 2:6]
    gt_corners = np.array(
        [
            [gt[0], gt[1]],
            [gt[0] + gt[2], gt[1]],
            [gt[0] + gt[2], gt[1] + gt[3]],
            [gt[0], gt[1] + gt[3]],
        ]
    )
    drawn = box_px[:, 0, :]  # each edge starts at one corner, in order
    assert np.abs(drawn - gt_corners).max() < 3.0, (drawn, gt_corners)
    np.testing.assert_allclose(
        slot.box.handle.colors.reshape(-1, 3)[0], scene_mod.track_colour(track.track_id)
    )
    # Every particle's window after the last iteration: 4 segments each.
    (swarm,) = last.swarms
    n = swarm.positions_xywh.shape[1]
    assert viewer.scene.particles.live == 4 * n
    assert len(geo.live_segments(viewer.scene.particles.handle.points)) == 4 * n
    np.testing.assert_allclose(
        segments_px(viewer.scene.particles.handle.points)[::4, 0],
        swarm.positions_xywh[-1][:, :2],
        atol=1e-3,
    )
    assert viewer.scene.candidates.live == 4 * len(swarm.candidates)
    assert slot.label.text.startswith(f"#{track.track_id} ") and slot.label.visible
    assert len(geo.live_segments(slot.trail.handle.points)) == scene_mod.TRAIL_LEN - 1
    assert viewer.scene.image.image.shape == (H, W, 3)


def test_lost_track_is_grey_and_dashed_and_ended_tracks_free_their_slot(
    viewer: Viewer, scene: Any
) -> None:
    updates = tracked_updates(scene)
    update, frame = updates[5]
    viewer.push(update, frame)
    lost = dataclasses.replace(
        update, tracks=tuple(dataclasses.replace(t, state="lost") for t in update.tracks)
    )
    viewer.push(lost, frame)
    slot = next(s for s in viewer.scene.slots if s.track_id is not None)
    assert len(geo.live_segments(slot.box.handle.points)) == 4 * scene_mod.DASHES_PER_EDGE
    np.testing.assert_allclose(slot.box.handle.colors.reshape(-1, 3)[0], scene_mod.LOST_RGB)
    assert slot.label.text.endswith("lost")
    viewer.push(dataclasses.replace(update, tracks=(), swarms=()), frame)
    assert all(s.track_id is None for s in viewer.scene.slots)
    assert not slot.box.visible and not slot.label.visible
    assert viewer.scene.particles.live == 0


def test_node_names_are_fixed_so_memory_stays_flat(viewer: Viewer, scene: Any) -> None:
    updates = tracked_updates(scene)
    viewer.scene.set_history_visible(True)
    viewer.scene.set_swarm3d_visible(True)
    # Private viser state, read only: the messages replayed to new clients, and the node names.
    buffer = viewer.server._websock_server._broadcast_buffer
    nodes = viewer.server.scene._handle_from_node_name
    for update, frame in updates:
        viewer.push(update, frame)
    after_one_pass, names = len(buffer.message_from_id), set(nodes)
    for _ in range(4):
        for update, frame in updates:
            viewer.push(update, frame)
    assert len(buffer.message_from_id) <= after_one_pass
    assert set(nodes) == names
    assert viewer.scene.history.live > 0 and viewer.scene.paths3d.live > 0


def test_swarm_3d_points_and_paths(viewer: Viewer, scene: Any) -> None:
    updates = tracked_updates(scene)
    viewer.set_swarm3d_visible(True)
    update, frame = updates[10]
    viewer.push(update, frame)
    (swarm,) = update.swarms
    t_plus_1, n, _ = swarm.positions_xywh.shape
    assert viewer.scene.points3d.visible and viewer.scene.paths3d.visible
    assert viewer.scene.paths3d.live == (t_plus_1 - 1) * n
    points = viewer.scene.points3d.points[:n]
    width = update.tracks[0].box_xywh[2]
    lift = scene_mod.SWARM_Z_BASE + scene_mod.SWARM_Z_GAIN * (
        swarm.positions_xywh[-1][:, 2] / width - 1
    )
    np.testing.assert_allclose(points[:, 2], -np.maximum(lift, 0.05), rtol=1e-5)
    assert np.all(viewer.scene.points3d.points[n:, 2] == geo.PARKED_Z)
    viewer.set_swarm3d_visible(False)
    assert not viewer.scene.points3d.visible and not viewer.scene.paths3d.visible


# Controls drive the runner -----------------------------------------------------------------


def start_job(
    stack: tuple,
    viewer: Viewer,
    *,
    pace_fps: float = 20.0,
    sample: str = "mover",
    loop: bool = False,
) -> tuple[str, list]:
    _, _, library, runner = stack
    job = runner.submit(library.sample(sample), make_params({}), pace_fps=pace_fps, loop=loop)
    seen: list = []
    wait_until(lambda: runner.get(job.job_id).status == "running", what="job running")
    runner.subscribe(job.job_id, lambda update, frame: seen.append(update))
    wait_until(
        lambda: viewer.current_job == job.job_id and viewer.last_pushed is not None,
        what="the viewer to show the job",
    )
    wait_until(lambda: seen, what="a frame seen by the test's own subscriber")
    return job.job_id, seen


def test_slider_retunes_the_job_from_the_next_frame(stack: tuple, viewer: Viewer) -> None:
    runner = stack[3]
    job_id, seen = start_job(stack, viewer)
    wait_until(lambda: len(seen) >= 3, what="frames")
    moved_at = seen[-1].index
    viewer.controls.params["shift_px"].value = 42.0  # as a user's slider move ends up
    assert runner.get(job_id).params["shift_px"] == 42.0
    wait_until(lambda: seen[-1].params.shift_px == 42.0, what="a frame tracked with the new value")
    wait_until(lambda: viewer.last_pushed.params.shift_px == 42.0, what="the viewer to show it")
    runner.cancel(job_id)
    change = next(
        c for c in runner.results(job_id)["param_changes"] if c["params"].get("shift_px") == 42.0
    )
    assert change["frame"] > moved_at
    assert all(u.params.shift_px == 15.0 for u in seen if u.index < change["frame"])
    assert all(u.params.shift_px == 42.0 for u in seen if u.index >= change["frame"])


def test_particles_on_a_log_slider_and_a_typed_field_that_says_why_it_refused(
    stack: tuple, viewer: Viewer
) -> None:
    runner = stack[3]
    job_id, _ = start_job(stack, viewer, pace_fps=15.0, loop=True)
    controls = viewer.controls
    log_slider = controls.log_sliders["particles"]
    assert (log_slider.min, log_slider.max) == (0.0, 2.7)  # log10(1), log10(500) rounded
    log_slider.value = 1.6  # 10 ** 1.6 = 39.8
    wait_until(lambda: runner.get(job_id).params["particles"] == 40, what="40 particles")
    # A typed value out of range reaches the runner; its refusal names the range, and the
    # field goes back to the value in force.
    controls.params["particles"].value = 900
    assert "particles" in controls.refusal.content and "[1, 500]" in controls.refusal.content
    assert "900" in controls.refusal.content
    assert controls.params["particles"].value == 40
    assert runner.get(job_id).params["particles"] == 40
    controls.params["particles"].value = 100  # typed in range: applied, and the slider follows
    wait_until(lambda: runner.get(job_id).params["particles"] == 100, what="100 particles")
    controls.mirror_params(runner.get(job_id).params)
    assert log_slider.value == 2.0
    runner.cancel(job_id)


def test_fitness_plot_is_clamped_below_a_spike(viewer: Viewer) -> None:
    from server.viewer.controls import plot_top

    controls = viewer.controls
    controls.clear_plot()
    rng = np.random.default_rng(0)
    values = list(1.0 + 0.2 * rng.random(60))
    values[30] = 1000.0  # 1/D as D -> 0
    for frame, value in enumerate(values):
        controls.add_plot_point(frame, value, value * 0.9)
    controls.flush_plot()
    _, best, chosen = controls.plot.data
    top = 1.5 * float(np.percentile([*values, *(v * 0.9 for v in values)], 90))
    assert top < 2.0 and plot_top(values) < 2.0
    assert float(best.max()) == pytest.approx(top) and float(chosen.max()) == pytest.approx(top)
    # The ordinary values are drawn as they are.
    assert float(best[-1]) == pytest.approx(values[-1])
    assert plot_top([]) == 1.0 and plot_top([0.1, 0.2]) == 1.0


def test_readout_numbers_frames_from_zero_like_the_web_page(stack: tuple, viewer: Viewer) -> None:
    runner = stack[3]
    job_id, _ = start_job(stack, viewer, pace_fps=15.0, loop=True)
    wait_until(lambda: f" / {FRAMES - 1} ·" in viewer.controls.readout.content, what="the readout")
    index = viewer.last_pushed.index
    assert 0 <= index <= FRAMES - 1
    runner.cancel(job_id)


def test_controls_over_the_protocol_retune_pause_step_and_resume(
    stack: tuple, viewer: Viewer
) -> None:
    runner = stack[3]
    job_id, seen = start_job(stack, viewer, pace_fps=15.0, loop=True)
    client = ViserProtocolClient(f"ws://127.0.0.1:{viewer.port}/")
    try:
        assert client.replay_done.wait(10)
        client.set_value("iterations", 5)
        wait_until(lambda: runner.get(job_id).params["iterations"] == 5, what="iterations posted")
        wait_until(
            lambda: seen[-1].swarms and seen[-1].swarms[0].positions_xywh.shape[0] == 6,
            what="a frame searched with 5 iterations",
        )
        client.set_value("Preset", "paper")  # a button group sends the clicked option
        paper = PRESETS["paper"]
        wait_until(
            lambda: (
                runner.get(job_id).params["particles"] == paper.particles
                and runner.get(job_id).params["fitness"] == paper.fitness
            ),
            what="the paper preset",
        )
        client.click("Pause")
        wait_until(lambda: runner.get(job_id).paused, what="paused")
        held = len(seen)
        time.sleep(0.3)
        assert len(seen) == held
        client.click("Step one frame")
        wait_until(lambda: len(seen) == held + 1, what="one stepped frame")
        wait_until(lambda: viewer.last_pushed is seen[-1], what="the stepped frame shown")
        time.sleep(0.3)
        assert len(seen) == held + 1
        client.click("Play")
        wait_until(lambda: len(seen) > held + 3, what="playing again")
        # A refused value is reported, not half-applied.
        before = runner.get(job_id).params
        client.set_value("fitness_threshold", 5000.0)
        time.sleep(0.5)  # the panel's own posts are not mirrored back: only the refusal reverts it
        assert viewer.controls.params["fitness_threshold"].value == before["fitness_threshold"]
        notice = wait_until(lambda: client.notifications, what="a notification to the sender")[-1]
        assert "fitness_threshold" in notice["body"] and "1000" in notice["body"]
        assert runner.get(job_id).params["fitness_threshold"] == before["fitness_threshold"]
    finally:
        client.close()


def test_stream_is_paced_and_the_newest_frame_wins(stack: tuple, viewer: Viewer) -> None:
    job_id, seen = start_job(stack, viewer, pace_fps=40.0, loop=True)
    viewer.controls.stream_fps.value = 5.0  # runs its callback: the viewer's stream rate
    time.sleep(0.5)
    pushed: list[int] = []
    original = viewer.push

    def spy(update: Any, frame: np.ndarray) -> None:
        pushed.append(update.index)
        original(update, frame)

    viewer.push = spy  # type: ignore[method-assign]
    start = len(seen)
    time.sleep(2.0)
    tracked = len(seen) - start
    assert 7 <= len(pushed) <= 12, pushed  # ~5 per second
    assert tracked > 3 * len(pushed)  # the job is not held back by the stream
    assert max(np.diff(pushed) % 40) > 1  # older frames were dropped, not queued


def first_iteration_spread(updates: list) -> float:
    spreads = []
    for update in updates:
        for swarm in update.swarms:
            first = swarm.positions_xywh[0]
            centres = first[:, :2] + first[:, 2:] / 2
            spreads.append(float(np.linalg.norm(centres - centres.mean(axis=0), axis=1).mean()))
    return float(np.median(spreads))


def test_scatter_widens_with_shift_px(stack: tuple, viewer: Viewer) -> None:
    job_id, seen = start_job(stack, viewer, pace_fps=40.0, loop=True)
    shown: list = []

    def collect(n: int) -> list:
        shown.clear()
        last = None
        while len(shown) < n:
            wait_until(lambda last=last: viewer.last_pushed is not last, what="a shown frame")
            last = viewer.last_pushed
            shown.append(last)
        return list(shown)

    viewer.controls.params["shift_px"].value = 2.0
    wait_until(lambda: viewer.last_pushed.params.shift_px == 2.0, what="shift 2 shown")
    narrow = first_iteration_spread(collect(5))
    viewer.controls.params["shift_px"].value = 60.0
    wait_until(lambda: viewer.last_pushed.params.shift_px == 60.0, what="shift 60 shown")
    wide = first_iteration_spread([u for u in collect(5) if u.params.shift_px == 60.0])
    assert wide > 4 * narrow, (narrow, wide)


def test_clip_and_job_choice(stack: tuple, viewer: Viewer) -> None:
    runner = stack[3]
    job_id, _ = start_job(stack, viewer, loop=True)
    client = ViserProtocolClient(f"ws://127.0.0.1:{viewer.port}/")
    try:
        assert client.replay_done.wait(10)
        wait_until(lambda: "other (sample)" in viewer.controls._clip_ids, what="clip list")
        client.set_value("Clip", "other (sample)")
        new = wait_until(
            lambda: viewer.current_job if viewer.current_job != job_id else None,
            what="the viewer to follow the new job",
        )
        snapshot = runner.get(new)
        assert snapshot.video_name == "other" and snapshot.status in ("queued", "running")
        wait_until(lambda: len(viewer.controls._job_ids) == 2, what="both jobs listed")
        old_label = next(label for label, jid in viewer.controls._job_ids.items() if jid == job_id)
        client.set_value("Running job", old_label)
        wait_until(lambda: viewer.current_job == job_id, what="back to the first job")
    finally:
        client.close()


def test_restart_starts_the_clip_again_with_the_same_settings(stack: tuple, viewer: Viewer) -> None:
    runner = stack[3]
    job_id, _ = start_job(stack, viewer, loop=True)
    viewer.controls.params["particles"].value = 9
    viewer.restart()
    assert viewer.current_job != job_id
    assert runner.get(job_id).status == "cancelled"
    assert runner.get(viewer.current_job).params["particles"] == 9


# Hardening and lifecycle -------------------------------------------------------------------


def test_port_clash_raises_a_clear_error(stack: tuple) -> None:
    _, _, library, runner = stack
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen(1)
        port = blocker.getsockname()[1]
        with pytest.raises(
            ViewerPortInUse, match=rf"viewer port {port} .*already in use.*--viewer-port"
        ):
            Viewer(runner, library, port=port).start()
        with pytest.raises(ViewerPortInUse):
            check_port_free("127.0.0.1", port)


def test_stop_frees_the_port_and_ends_the_producer(stack: tuple) -> None:
    _, _, library, runner = stack
    port = free_port()
    view = Viewer(runner, library, port=port).start()
    assert view.port == port and view.url == f"http://127.0.0.1:{port}/"
    thread = view._thread
    assert thread is not None and thread.is_alive()
    view.stop()
    assert not thread.is_alive()
    check_port_free("127.0.0.1", port)  # no error: the port is free again
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


def test_share_is_disabled_and_nothing_leaves_loopback(viewer: Viewer) -> None:
    assert viewer.server.request_share_url() is None
    themes: list[dict] = []
    client = ViserProtocolClient(
        f"ws://127.0.0.1:{viewer.port}/",
        on_message=lambda m: (
            themes.append(m) if m.get("type") == "ThemeConfigurationMessage" else None
        ),
    )
    try:
        assert client.replay_done.wait(10)
        wait_until(lambda: themes, what="the theme")
        assert themes[-1]["show_share_button"] is False
        time.sleep(0.3)  # let the on-connect camera fit reach this client before it leaves
    finally:
        client.close()


def test_app_lifespan_runs_the_viewer_on_the_demo_and_reports_its_port(
    tmp_path: Path, samples_dir: Path
) -> None:
    from fastapi.testclient import TestClient

    from server.app import create_app

    port = free_port()
    settings = make_settings(tmp_path, samples_dir, demo=True, viewer=True, viewer_port=port)
    with TestClient(create_app(settings)) as client:
        info = client.get("/api/viewer").json()
        assert info["enabled"] is True and info["port"] == port
        view = client.app.state.viewer
        wait_until(lambda: view.current_job is not None and view.pushed > 0, what="the demo shown")
    check_port_free("127.0.0.1", port)


def test_single_port_relay_serves_the_client_and_relays_the_websocket(
    tmp_path: Path, samples_dir: Path
) -> None:
    import msgspec
    import viser
    from fastapi.testclient import TestClient
    from viser_client import decode_window

    from server.app import create_app

    settings = make_settings(tmp_path, samples_dir, demo=True, viewer=True, viewer_port=0)
    with TestClient(create_app(settings)) as client:
        page = client.get("/viser/")
        assert page.status_code == 200 and "<html" in page.text.lower()
        view = client.app.state.viewer
        runner = client.app.state.runner
        job_id = wait_until(lambda: view.current_job, what="the demo followed")
        with client.websocket_connect("/viser", subprotocols=[f"viser-v{viser.__version__}"]) as ws:
            ws.send_bytes(
                msgspec.msgpack.encode(
                    {
                        "type": "ViewerCameraMessage",
                        "wxyz": (1.0, 0.0, 0.0, 0.0),
                        "position": (0.0, 0.0, -6.0),
                        "fov": 0.7,
                        "near": 0.01,
                        "far": 100.0,
                        "image_height": 480,
                        "image_width": 640,
                        "look_at": (0.0, 0.0, 0.0),
                        "up_direction": (0.0, -1.0, 0.0),
                    }
                )
            )
            uuids: dict[str, str] = {}
            images = 0
            while images < 2 or "shift_px" not in uuids:
                for message in decode_window(ws.receive_bytes()):
                    props = message.get("props")
                    if isinstance(props, dict) and props.get("label"):
                        uuids[props["label"]] = message["uuid"]
                    if message.get("name") == "/video/frame":
                        images += 1
            ws.send_bytes(
                msgspec.msgpack.encode(
                    {
                        "type": "GuiUpdateMessage",
                        "uuid": uuids["shift_px"],
                        "updates": {"value": 33.0},
                    }
                )
            )
            wait_until(
                lambda: runner.get(job_id).params["shift_px"] == 33.0, what="the relayed slider"
            )


def test_relay_needs_the_token_when_one_is_set(tmp_path: Path, samples_dir: Path) -> None:
    from fastapi.testclient import TestClient
    from starlette.websockets import WebSocketDisconnect

    from server.app import create_app

    settings = make_settings(
        tmp_path,
        samples_dir,
        viewer=True,
        viewer_port=0,
        token="s3cret",
        default_sample="three_movers",
    )
    with TestClient(create_app(settings)) as client:
        assert client.get("/viser/").status_code == 401
        with pytest.raises(WebSocketDisconnect), client.websocket_connect("/viser") as ws:
            ws.receive_bytes()
        page = client.get("/viser/?token=s3cret")
        assert page.status_code == 200 and "psotrack_viewer_token" in page.headers.get(
            "set-cookie", ""
        )
