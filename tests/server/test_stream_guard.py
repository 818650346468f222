"""The --allow-stream-hosts guard: what may be opened, and the address the connection uses."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from core.streams import StreamError, StreamRefused, parse_stream_url
from server.streams.guard import StreamHosts


def fake_dns(table: dict[str, list[str]]):
    """A getaddrinfo over `table` (name -> addresses), counting its calls."""
    calls: list[str] = []

    def resolve(host: str, port: int | None, **_: object) -> list[tuple]:
        calls.append(host)
        if host not in table:
            raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")
        return [
            (
                socket.AF_INET6 if ":" in a else socket.AF_INET,
                socket.SOCK_STREAM,
                6,
                "",
                (a, port or 0),
            )
            for a in table[host]
        ]

    resolve.calls = calls  # type: ignore[attr-defined]
    return resolve


DNS = {
    "cam.example.com": ["203.0.113.7"],
    "evil.example.net": ["169.254.169.254"],
    "lan-cam.example.net": ["10.1.2.3"],
    "v6cam.example.org": ["fd00::12"],
}


def check(hosts: StreamHosts, url: str, dns: dict[str, list[str]] = DNS) -> str | None:
    return hosts.check(parse_stream_url(url), resolve=fake_dns(dns))


def test_off_unless_hosts_are_named() -> None:
    with pytest.raises(StreamRefused, match="--allow-stream-hosts"):
        check(StreamHosts.parse(None), "http://cam.example.com/stream.mjpg")
    with pytest.raises(StreamRefused, match="off"):
        check(StreamHosts.parse(""), "device:0")


def test_named_host_connects_to_the_address_resolved_once() -> None:
    hosts = StreamHosts.parse("cam.example.com")
    resolve = fake_dns(DNS)
    url = parse_stream_url("rtsp://cam.example.com:8554/live")
    assert hosts.check(url, resolve=resolve) == "203.0.113.7"
    assert resolve.calls == ["cam.example.com"]  # type: ignore[attr-defined]
    # A trailing dot and upper case name the same host.
    assert check(hosts, "http://CAM.example.com./x") == "203.0.113.7"
    with pytest.raises(StreamRefused, match=r"evil\.example\.net \(169\.254\.169\.254\)"):
        check(hosts, "http://evil.example.net/stream")


def test_userinfo_does_not_name_the_host() -> None:
    hosts = StreamHosts.parse("cam.example.com")
    # The host is what follows the last '@' of the authority: evil, not the allowed name.
    for url in (
        "http://cam.example.com@evil.example.net/",
        "http://cam.example.com:80@evil.example.net/",
        "http://user:pw@evil.example.net/cam.example.com",
        "http://evil.example.net/?host=cam.example.com",
        "http://evil.example.net#@cam.example.com/",
    ):
        with pytest.raises(StreamRefused, match="evil"):
            check(hosts, url)
    # Credentials for an allowed host are fine, and kept for the connection.
    url = parse_stream_url("rtsp://admin:s%40cret@cam.example.com/live")
    assert (url.host, url.username, url.password) == ("cam.example.com", "admin", "s@cret")
    assert check(hosts, url.url) == "203.0.113.7"


def test_urls_parsers_disagree_on_are_refused() -> None:
    for url in (
        "http://cam.example.com\\@evil.example.net/",
        "http://cam.example.com /x",
        "http://cäm.example.com/",
        "http://cam.example.com%2eevil.example.net/",
        "gopher://cam.example.com/",
        "http:///stream",
        "http://cam.example.com:99999/",
    ):
        with pytest.raises(StreamError):
            parse_stream_url(url)


def test_ipv4_networks() -> None:
    hosts = StreamHosts.parse("10.1.0.0/16, 192.168.5.20")
    assert check(hosts, "rtsp://10.1.200.3/live") == "10.1.200.3"
    assert check(hosts, "http://192.168.5.20:8080/video") == "192.168.5.20"
    # A name resolving into an allowed network is allowed, at that address.
    assert check(hosts, "http://lan-cam.example.net/v") == "10.1.2.3"
    for url in (
        "http://10.2.0.1/",
        "http://192.168.5.21/",
        "http://127.0.0.1/",
        "http://169.254.169.254/latest/meta-data/",
        "http://evil.example.net/",
    ):
        with pytest.raises(StreamRefused, match="not allowed"):
            check(hosts, url)


def test_numeric_host_spellings_are_checked_as_the_address_they_resolve_to() -> None:
    hosts = StreamHosts.parse("10.0.0.0/8")
    # getaddrinfo reads 2130706433 and 0x7f.1 as 127.0.0.1: the resolved address decides.
    dns = {"2130706433": ["127.0.0.1"], "0x7f.1": ["127.0.0.1"], "167772161": ["10.0.0.1"]}
    for url in ("http://2130706433/", "http://0x7f.1/"):
        with pytest.raises(StreamRefused, match=r"127\.0\.0\.1"):
            check(hosts, url, dns)
    assert check(hosts, "http://167772161/", dns) == "10.0.0.1"


def test_ipv6_networks() -> None:
    hosts = StreamHosts.parse(["fd00::/8", "10.0.0.0/8"])
    assert check(hosts, "rtsp://[fd00::5]:554/live") == "fd00::5"
    assert check(hosts, "http://v6cam.example.org/") == "fd00::12"
    with pytest.raises(StreamRefused):
        check(hosts, "http://[::1]/")
    with pytest.raises(StreamRefused):
        check(hosts, "http://[fe80::1]/")
    # An IPv4-mapped IPv6 address is the IPv4 host it maps to, both ways.
    assert check(hosts, "http://[::ffff:10.9.8.7]/") == "10.9.8.7"
    with pytest.raises(StreamRefused):
        check(StreamHosts.parse("10.0.0.0/8"), "http://[::ffff:127.0.0.1]/")


def test_devices_and_files(tmp_path: Path) -> None:
    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "a.mp4").write_bytes(b"")
    assert check(StreamHosts.parse("device"), "device:3") is None
    assert check(StreamHosts.parse("device:1"), "device:1") is None
    with pytest.raises(StreamRefused, match="device:2"):
        check(StreamHosts.parse("device:1"), "device:2")
    with pytest.raises(StreamRefused):
        check(StreamHosts.parse("cam.example.com"), "device:0")
    files = StreamHosts.parse(f"file:{clips}")
    assert check(files, f"file://{clips}/a.mp4") is None
    with pytest.raises(StreamRefused, match="folder"):
        check(files, f"file://{clips}/../../etc/passwd")
    with pytest.raises(StreamRefused):
        check(files, "file:///etc/passwd")


def test_bad_entries_are_named() -> None:
    for entry, words in (
        ("10.0.0.0/33", "CIDR"),
        ("device:x", "device:N"),
        ("file:relative/dir", "absolute"),
        ("bad_host!", "not a host name"),
    ):
        with pytest.raises(ValueError, match=words) as error:
            StreamHosts.parse(entry)
        assert entry in str(error.value)
    assert StreamHosts.parse(" cam.example.com , 10.0.0.0/24 ,device").describe() == (
        "cam.example.com, 10.0.0.0/24, device"
    )
