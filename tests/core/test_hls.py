"""HLS sources (core/hls.py): the playlist reader on RFC 8216's examples, the variant choice,
and `LiveSource` against the HLS fixture server (VOD, fMP4, live, a stall, a restart, a
jump past the window, refused segment hosts)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
from hls_server import HlsServer, clip_frames
from support import wait_until

from core.hls import (
    MasterPlaylist,
    MediaPlaylist,
    Variant,
    choose_variant,
    parse_attributes,
    parse_playlist,
    start_sequence,
)
from core.streams import LiveSource, StreamError, StreamOptions, StreamRefused
from server.streams.guard import StreamHosts

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "samples" / "three_movers" / "video.mp4"
FAST = StreamOptions(buffer_frames=2, backoff_initial_s=0.1, backoff_max_s=0.4, read_timeout_s=3.0)
# The fixture by name only: 127.0.0.1 and 127.0.0.2 spelled out are not on the list.
LOCAL_ONLY = StreamHosts.parse("localhost")


@pytest.fixture(scope="module")
def hls() -> Iterator[HlsServer]:
    server = HlsServer(CLIP, max_frames=50).start()  # two segments of a second
    yield server
    server.stop()


@pytest.fixture(scope="module")
def elsewhere() -> Iterator[HlsServer]:
    """A second server, on 127.0.0.2: a host the allow list does not name."""
    server = HlsServer(CLIP, max_frames=25, host="127.0.0.2").start()
    yield server
    server.stop()


def by_name(server: HlsServer, name: str) -> str:
    return server.url(name, host="localhost")


# The playlist ------------------------------------------------------------------------------

MEDIA = """#EXTM3U
#EXT-X-VERSION:7
#EXT-X-TARGETDURATION:10
#EXT-X-MEDIA-SEQUENCE:2680
# a comment
#EXT-X-MAP:URI="init.mp4",BYTERANGE="720@0"

#EXTINF:9.009,first title
https://priv.example.com/fileSequence2680.ts
#EXT-X-DISCONTINUITY
#EXTINF:9.009,
../other/fileSequence2681.ts
#EXT-X-GAP
#EXTINF:9.009,
fileSequence2682.ts
#EXTINF:5.0,
#EXT-X-BYTERANGE:1000@500
big.ts
#EXTINF:5.0,
#EXT-X-BYTERANGE:700
big.ts
"""


def test_a_media_playlist_reads_as_rfc_8216_says() -> None:
    playlist = parse_playlist(MEDIA, "http://cam.example/live/index.m3u8")
    assert isinstance(playlist, MediaPlaylist)
    assert playlist.target_duration_s == 10 and playlist.media_sequence == 2680
    assert not playlist.ended and playlist.last_sequence == 2684
    urls = [s.url for s in playlist.segments]
    assert urls == [
        "https://priv.example.com/fileSequence2680.ts",
        "http://cam.example/other/fileSequence2681.ts",
        "http://cam.example/live/fileSequence2682.ts",
        "http://cam.example/live/big.ts",
        "http://cam.example/live/big.ts",
    ]
    assert [s.sequence for s in playlist.segments] == [2680, 2681, 2682, 2683, 2684]
    assert [s.discontinuity for s in playlist.segments] == [False, True, False, False, False]
    assert [s.gap for s in playlist.segments] == [False, False, True, False, False]
    assert playlist.segments[0].duration_s == pytest.approx(9.009)
    # A range without an offset starts where the last range of the same resource ended.
    ranges = [s.byterange for s in playlist.segments[3:]]
    assert [(r.offset, r.length) for r in ranges if r] == [(500, 1000), (1500, 700)]
    assert ranges[1] is not None and ranges[1].header == "bytes=1500-2199"
    init = playlist.segments[0].init
    assert init is not None and init.url == "http://cam.example/live/init.mp4"
    assert init.byterange is not None and (init.byterange.offset, init.byterange.length) == (0, 720)
    ended = parse_playlist(MEDIA + "#EXT-X-ENDLIST\n", "http://cam.example/x.m3u8")
    assert isinstance(ended, MediaPlaylist) and ended.ended


def test_attribute_lists_keep_commas_inside_quotes() -> None:
    text = 'BANDWIDTH=1280000,CODECS="avc1.4d401f,mp4a.40.2",RESOLUTION=640x360,NAME="a b"'
    assert parse_attributes(text) == {
        "BANDWIDTH": "1280000",
        "CODECS": "avc1.4d401f,mp4a.40.2",
        "RESOLUTION": "640x360",
        "NAME": "a b",
    }
    with pytest.raises(ValueError, match="does not parse"):
        parse_attributes('BANDWIDTH=1,CODECS="unterminated')


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("#EXTM3X\n", ["not an HLS playlist", "#EXTM3U"]),
        ("#EXTM3U\n#EXT-X-TARGETDURATION:2\nseg.ts\n", ["line 3", "without an EXTINF"]),
        ("#EXTM3U\n#EXTINF:1,\nseg.ts\n", ["EXT-X-TARGETDURATION"]),
        ("#EXTM3U\n#EXT-X-TARGETDURATION:two\n", ["line 2", "TARGETDURATION"]),
        (
            '#EXTM3U\n#EXT-X-TARGETDURATION:2\n#EXT-X-KEY:METHOD=AES-128,URI="k"\n',
            ["line 3", "encrypted", "AES-128"],
        ),
        ("#EXTM3U\n#EXT-X-I-FRAMES-ONLY\n", ["I-frame-only"]),
        ("#EXTM3U\n#EXT-X-TARGETDURATION:2\n#EXT-X-BYTERANGE:10\n#EXTINF:1,\na.ts\n", ["offset"]),
    ],
)
def test_malformed_or_unsupported_playlists_are_named(text: str, words: list[str]) -> None:
    with pytest.raises(StreamError) as caught:
        parse_playlist(text, "http://cam.example/p.m3u8")
    for word in words:
        assert word in str(caught.value), str(caught.value)


MASTER = """#EXTM3U
#EXT-X-STREAM-INF:BANDWIDTH=64000,CODECS="mp4a.40.2"
audio/index.m3u8
#EXT-X-STREAM-INF:BANDWIDTH=900000,RESOLUTION=640x360,CODECS="avc1.4d401e,mp4a.40.2"
mid-b/index.m3u8
#EXT-X-STREAM-INF:BANDWIDTH=800000,RESOLUTION=640x360
mid/index.m3u8
#EXT-X-STREAM-INF:BANDWIDTH=250000,RESOLUTION=320x180
low/index.m3u8
#EXT-X-STREAM-INF:BANDWIDTH=7000000,RESOLUTION=1920x1080
high/index.m3u8
#EXT-X-STREAM-INF:BANDWIDTH=30000000,RESOLUTION=7680x4320
huge/index.m3u8
"""


def test_the_variant_is_the_largest_within_the_cap_else_the_smallest() -> None:
    master = parse_playlist(MASTER, "http://cam.example/master.m3u8")
    assert isinstance(master, MasterPlaylist) and len(master.variants) == 6
    assert not master.variants[0].has_video and master.variants[1].has_video

    def chosen(**options: int) -> str:
        variant = choose_variant(master.variants, StreamOptions(**options))
        return variant.url.removeprefix("http://cam.example/")

    # 1920x1080 is over the 1280x720 default; of the two 640x360, the lower bandwidth.
    assert chosen() == "mid/index.m3u8"
    assert chosen(hls_variant_pixels=1920 * 1080) == "high/index.m3u8"
    assert chosen(hls_variant_pixels=100 * 100) == "low/index.m3u8"  # none fits: the smallest
    # 7680x4320 is past the frame limit, never chosen even with no cap.
    assert chosen(hls_variant_pixels=10**9) == "high/index.m3u8"
    unsized = [Variant("http://x/a", 900), Variant("http://x/b", 300), Variant("http://x/c", 600)]
    assert choose_variant(unsized, StreamOptions()).url == "http://x/b"
    with pytest.raises(StreamError, match="no variant with video"):
        choose_variant([master.variants[0]], StreamOptions())


def test_live_playlists_start_three_target_durations_before_their_end() -> None:
    lines = ["#EXTM3U", "#EXT-X-TARGETDURATION:2", "#EXT-X-MEDIA-SEQUENCE:40"]
    for n in range(6):
        lines += ["#EXTINF:2.0,", f"s{n}.ts"]
    live = parse_playlist("\n".join(lines), "http://x/l.m3u8")
    assert isinstance(live, MediaPlaylist)
    assert start_sequence(live) == 43  # 43, 44, 45: 6 s = three target durations
    vod = parse_playlist("\n".join(lines + ["#EXT-X-ENDLIST"]), "http://x/l.m3u8")
    assert isinstance(vod, MediaPlaylist) and start_sequence(vod) == 40


# Against the fixture -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["vod.m3u8", "fmp4.m3u8", "master.m3u8", "playlist.txt"])
def test_a_finished_playlist_plays_the_clip_at_its_rate_and_ends(hls: HlsServer, name: str) -> None:
    originals, _ = clip_frames(CLIP, 50)
    started = time.monotonic()
    source = LiveSource(by_name(hls, name), check=LOCAL_ONLY.check, options=FAST).open()
    frames = list(source.frames())
    took = time.monotonic() - started
    assert [f.index for f in frames] == list(range(50))
    assert source.info.width == 640 and source.info.height == 480 and source.info.fps == 25
    # The decoded frames are the clip's (decoded by OpenCV from the original), within the
    # loss of the fixture's H.264 encoding.
    for item in frames[::7]:
        error = np.abs(item.image.astype(np.int16) - originals[item.index]).mean()
        assert error < 6, (item.index, error)
    # Paced at the timestamps: 50 frames at 25 fps take 2 s, not a burst.
    assert 1.6 < took < 6, took
    assert source.gaps == [] and source.stats.dropped == 0


def test_byte_ranges_are_fetched_and_a_gap_segment_is_a_gap(hls: HlsServer) -> None:
    originals, _ = clip_frames(CLIP, 50)
    before = len(hls.fetched)
    source = LiveSource(by_name(hls, "ranges.m3u8"), check=LOCAL_ONLY.check, options=FAST).open()
    frames = list(source.frames())
    assert [f.index for f in frames] == list(range(50))
    first, second = len(hls.segments[0]), len(hls.segments[1])
    assert hls.ranges[-2:] == [(0, first - 1), (first, first + second - 1)]
    for item in frames[::12]:
        assert np.abs(item.image.astype(np.int16) - originals[item.index]).mean() < 6
    # The EXT-X-GAP segment is not fetched; its second is 25 frame numbers.
    assert len(hls.fetched) == before
    assert [g.to_dict() for g in source.gaps] == [
        {"from_frame": 50, "to_frame": 74, "reason": "segment 2 is an EXT-X-GAP"}
    ]


def test_a_live_playlist_is_followed_by_media_sequence_and_its_loop_is_a_gap(
    hls: HlsServer,
) -> None:
    before = len(hls.fetched)
    first, last = hls.live_window()
    with LiveSource(by_name(hls, "live.m3u8"), check=LOCAL_ONLY.check, options=FAST) as source:
        items = []
        for item in source.frames():
            items.append(item)
            if len(items) >= 90:
                break
        gaps = source.gaps
    fetched = hls.fetched[before:]
    # Started near the live edge, then each segment once, in order, none skipped.
    assert fetched[0] >= last - 2 and fetched == list(range(fetched[0], fetched[0] + len(fetched)))
    numbers = [i.index for i in items]
    assert numbers == sorted(set(numbers))
    # The fixture's 2-segment clip loops with an EXT-X-DISCONTINUITY: one frame number each.
    assert gaps and all("DISCONTINUITY" in g.reason for g in gaps)
    assert all(g.to_frame == g.from_frame for g in gaps)
    assert not {n for g in gaps for n in range(g.from_frame, g.to_frame + 1)} & set(numbers)


def test_a_stalled_playlist_reconnects_and_records_the_gap(hls: HlsServer) -> None:
    with LiveSource(by_name(hls, "live.m3u8"), check=LOCAL_ONLY.check, options=FAST) as source:
        stream = source.frames()
        next(stream)
        hls.freeze()  # the playlist stops updating; its segments still serve
        try:
            wait_until(lambda: not source.stats.connected, "the stall to be noticed", 15)
            time.sleep(0.5)
        finally:
            hls.thaw()
        frames_after: list[int] = []
        for item in stream:
            gaps = [g for g in source.gaps if "not updated" in g.reason]
            if gaps and item.index > gaps[0].to_frame:
                frames_after.append(item.index)
                if len(frames_after) >= 5:
                    break
        assert source.stats.reconnects == 1
        gap = gaps[0]
        # About the frames of the 3.5 s or more the playlist stood still.
        assert gap.to_frame - gap.from_frame + 1 >= 0.5 * 25, gap


def test_a_server_restart_reconnects_with_back_off(hls: HlsServer) -> None:
    with LiveSource(by_name(hls, "live.m3u8"), check=LOCAL_ONLY.check, options=FAST) as source:
        stream = source.frames()
        next(stream)
        hls.stop()
        time.sleep(1.5)
        hls.start()
        for item in stream:
            if source.stats.reconnects and item.index > source.gaps[-1].to_frame:
                break
        reconnect = [g for g in source.gaps if "DISCONTINUITY" not in g.reason]
        assert len(reconnect) == 1 and source.stats.reconnects == 1
        assert reconnect[0].to_frame - reconnect[0].from_frame + 1 >= 10  # 0.4 s or more away


def test_segments_that_leave_the_window_unfetched_are_a_gap(hls: HlsServer) -> None:
    before = len(hls.fetched)
    with LiveSource(by_name(hls, "live.m3u8"), check=LOCAL_ONLY.check, options=FAST) as source:
        stream = source.frames()
        next(stream)
        hls.jump(10)  # ten segments appear and go while the source plays the current one
        for item in stream:
            left = [g for g in source.gaps if "left the playlist" in g.reason]
            if left and item.index > left[0].to_frame:
                break
        assert source.stats.reconnects == 0
        assert left[0].to_frame - left[0].from_frame + 1 >= 5 * 25  # five seconds or more
    fetched = hls.fetched[before:]
    assert fetched == sorted(set(fetched)) and fetched[-1] - fetched[0] > len(fetched)


def test_segments_on_a_host_not_allowed_are_refused_before_connecting(
    hls: HlsServer, elsewhere: HlsServer
) -> None:
    base = f"http://127.0.0.2:{elsewhere.port}"
    for name, words in [
        (f"elsewhere.m3u8?to={base}", ["segment 0", "127.0.0.2", "not allowed"]),
        (f"redirected.m3u8?to={base}", ["segment 0", "redirected", "127.0.0.2", "not allowed"]),
        (f"elsewhere-master.m3u8?to={base}", ["playlist", "127.0.0.2", "not allowed"]),
        ("elsewhere.m3u8?to=file:///etc", ["segment", "file:///etc/hls/seg/0.ts", "HTTP(S) only"]),
    ]:
        source = LiveSource(by_name(hls, name), check=LOCAL_ONLY.check, options=FAST)
        with pytest.raises(StreamRefused) as caught:
            source.open()
        for word in words:
            assert word in str(caught.value), str(caught.value)
    assert elsewhere.accepts == 0
    # Allowed, the same playlist plays from the other host.
    both = StreamHosts.parse("localhost,127.0.0.2")
    source = LiveSource(by_name(hls, f"elsewhere.m3u8?to={base}"), check=both.check, options=FAST)
    assert next(source.open().frames()).index == 0 and elsewhere.accepts >= 1
    source.close()


def test_what_is_not_a_playlist_is_named(hls: HlsServer) -> None:
    source = LiveSource(by_name(hls, "low/missing.m3u8"), check=LOCAL_ONLY.check, options=FAST)
    with pytest.raises(StreamError, match="HTTP 404"):
        source.open()
    source = LiveSource(by_name(hls, "not-a-playlist"), check=LOCAL_ONLY.check, options=FAST)
    with pytest.raises(StreamError, match=r"not an MJPEG stream \(content type text/html"):
        source.open()
    # A frame size over the limits is refused before decoding.
    small = StreamOptions(max_width=320, max_height=240)
    with pytest.raises(StreamError, match="640x480 exceed"):
        LiveSource(by_name(hls, "vod.m3u8"), check=LOCAL_ONLY.check, options=small).open()


def test_the_reader_stops_promptly_when_closed(hls: HlsServer) -> None:
    source = LiveSource(by_name(hls, "live.m3u8"), check=LOCAL_ONLY.check, options=FAST).open()
    next(source.frames())
    started = time.monotonic()
    source.close(wait_s=2.0)
    assert time.monotonic() - started < 1.0
    assert source._thread is not None and not source._thread.is_alive()


def test_decoded_images_are_bgr(hls: HlsServer) -> None:
    source = LiveSource(by_name(hls, "vod.m3u8"), check=LOCAL_ONLY.check, options=FAST).open()
    first = next(source.frames()).image
    source.close()
    original, _ = clip_frames(CLIP, 1)
    # Channel order: the BGR original matches, its RGB reading does not.
    rgb = cv2.cvtColor(original[0], cv2.COLOR_BGR2RGB)
    assert (
        np.abs(first.astype(np.int16) - original[0]).mean()
        < np.abs(first.astype(np.int16) - rgb).mean()
    )
