"""`psotrack serve` start-up decisions, in-process: settings, data folder, token and port checks."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from server.cli import build_parser
from server.serve_cmd import build_settings, run_serve
from server.settings import Settings, default_data_dir, is_loopback


def parse(*argv: str):
    return build_parser().parse_args(["serve", *argv])


def test_default_data_dir_follows_xdg() -> None:
    assert default_data_dir({"XDG_DATA_HOME": "/x/data"}) == Path("/x/data/psotrack")
    assert default_data_dir({}) == Path.home() / ".local" / "share" / "psotrack"


@pytest.mark.parametrize(
    ("host", "loopback"),
    [
        ("127.0.0.1", True),
        ("127.1.2.3", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("192.168.1.5", False),
        ("::", False),
        ("example.org", False),
    ],
)
def test_is_loopback(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback


def test_settings_from_arguments_and_environment(tmp_path: Path) -> None:
    settings = build_settings(
        parse(
            "--port",
            "9001",
            "--data-dir",
            str(tmp_path),
            "--max-upload-mb",
            "2",
            "--no-demo",
            "--no-viewer",
            "--workers",
            "3",
        ),
        {"PSOTRACK_TOKEN": "from-env"},
    )
    assert (settings.port, settings.workers, settings.demo, settings.viewer) == (
        9001,
        3,
        False,
        False,
    )
    assert settings.max_upload_bytes == 2 * 1024 * 1024 and settings.token == "from-env"
    assert settings.data_dir == tmp_path
    assert (
        settings.samples_dir / "three_movers"
    ).is_dir()  # the repo's samples, found from the package
    defaults = build_settings(parse(), {"XDG_DATA_HOME": str(tmp_path)})
    assert (defaults.host, defaults.port, defaults.viewer_port) == ("127.0.0.1", 8000, 8080)
    assert defaults.data_dir == tmp_path / "psotrack" and defaults.token is None
    assert build_settings(parse("--token", "flag"), {"PSOTRACK_TOKEN": "env"}).token == "flag"


def test_media_limit_flags_reach_the_settings(tmp_path: Path) -> None:
    settings = build_settings(
        parse(
            "--data-dir",
            str(tmp_path),
            "--max-video-size",
            "1920x1080",
            "--max-video-pixels",
            "2000000",
            "--max-video-frames",
            "500",
            "--max-video-duration-s",
            "60",
            "--decode-memory-mb",
            "64",
        ),
        {"PSOTRACK_DECODE_FAULT_FILE": str(tmp_path / "abort")},
    )
    limits = settings.media_limits
    assert (limits.max_width, limits.max_height, limits.max_pixels) == (1920, 1080, 2_000_000)
    assert (limits.max_frames, limits.max_duration_s) == (500, 60.0)
    assert (
        settings.decode_memory_bytes == 64 * 2**20
        and settings.decode_fault_file == tmp_path / "abort"
    )
    defaults = build_settings(parse("--data-dir", str(tmp_path)), {})
    assert defaults.decode_fault_file is None and defaults.max_video_pixels == 4096 * 4096
    with pytest.raises(ValueError, match="max-video-size"):
        build_settings(parse("--max-video-size", "big"), {})
    with pytest.raises(ValueError, match="decode_memory_bytes"):
        Settings(decode_memory_bytes=0)


def test_settings_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="workers"):
        Settings(workers=0)
    with pytest.raises(ValueError, match="port"):
        Settings(port=70000)


def test_non_loopback_without_token_exits_2(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.delenv("PSOTRACK_TOKEN", raising=False)
    assert run_serve(parse("--host", "0.0.0.0", "--data-dir", str(tmp_path))) == 2
    assert "--token" in capsys.readouterr().err


def test_busy_ports_exit_2_naming_them(tmp_path: Path, capsys) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert (
            run_serve(parse("--port", str(port), "--data-dir", str(tmp_path), "--no-viewer")) == 2
        )
        err = capsys.readouterr().err
        assert f"port {port}" in err and "already in use" in err and "--port" in err
        with socket.socket() as free:
            free.bind(("127.0.0.1", 0))
            api_port = free.getsockname()[1]
        assert (
            run_serve(
                parse(
                    "--port", str(api_port), "--viewer-port", str(port), "--data-dir", str(tmp_path)
                )
            )
            == 2
        )
        assert "--viewer-port" in capsys.readouterr().err


def test_unwritable_data_dir_exits_2(tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert run_serve(parse("--data-dir", str(blocker / "sub"), "--no-viewer")) == 2
    assert "data folder" in capsys.readouterr().err
