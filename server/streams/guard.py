"""Which live streams the server may open: `--allow-stream-hosts`.

The server opens URLs its clients name, a server-side request forgery risk: without a
guard a client could make it fetch from the cloud metadata address, the loopback
interface or the office network. So streams are off unless the operator names what may be
opened, as a comma-separated list of:

* host names (`cam1.example.com`): that name, whatever it resolves to;
* IP addresses and networks in CIDR form (`192.168.1.20`, `10.0.0.0/24`, `fd00::/8`):
  any host whose address lies there, named by IP or by a name resolving there;
* `device` (every local camera) or `device:N` (camera N);
* `file:/abs/dir`: `file://` clips under that folder.

A name is resolved once, here, and the connection goes to the address that was checked
(`check` returns it), so a second DNS answer cannot point the connection elsewhere.
Redirects come back through `check` (core/streams.py follows them by hand).
"""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.streams import StreamRefused, StreamURL

IPNetwork = ipaddress.IPv4Network | ipaddress.IPv6Network
IPAddress = ipaddress.IPv4Address | ipaddress.IPv6Address
# getaddrinfo's signature; tests pass a fake resolver.
Resolver = Callable[..., list[tuple[Any, ...]]]


@dataclass(frozen=True)
class StreamHosts:
    """The parsed `--allow-stream-hosts` list (see the module's docstring)."""

    names: frozenset[str] = frozenset()
    networks: tuple[IPNetwork, ...] = ()
    all_devices: bool = False
    devices: frozenset[int] = frozenset()
    file_dirs: tuple[Path, ...] = ()

    @classmethod
    def parse(cls, entries: str | Iterable[str] | None) -> StreamHosts:
        """Parse entries (a comma-separated string or a list); ValueError names a bad one."""
        if entries is None:
            return cls()
        if isinstance(entries, str):
            entries = entries.split(",")
        names: set[str] = set()
        networks: list[IPNetwork] = []
        devices: set[int] = set()
        all_devices = False
        dirs: list[Path] = []
        for raw in entries:
            entry = raw.strip()
            if not entry:
                continue
            lowered = entry.lower()
            if lowered == "device":
                all_devices = True
            elif lowered.startswith("device:"):
                number = lowered.partition(":")[2]
                if not number.isdigit():
                    raise ValueError(
                        f"allowed stream host {entry!r}: expected device:N, N a number"
                    )
                devices.add(int(number))
            elif lowered.startswith("file:"):
                folder = Path(entry.partition(":")[2])
                if not folder.is_absolute():
                    raise ValueError(
                        f"allowed stream host {entry!r}: expected file:/absolute/folder"
                    )
                dirs.append(folder.resolve())
            elif "/" in entry or _is_ip(entry):
                try:
                    networks.append(ipaddress.ip_network(entry.strip("[]"), strict=False))
                except ValueError:
                    raise ValueError(
                        f"allowed stream host {entry!r} is neither an IP address nor a network "
                        "in CIDR form (10.0.0.0/24, fd00::/8)"
                    ) from None
            elif _is_hostname(lowered.rstrip(".")):
                names.add(lowered.rstrip("."))
            else:
                raise ValueError(
                    f"allowed stream host {entry!r} is not a host name, an IP address, a CIDR "
                    "network, 'device', 'device:N' or 'file:/folder'"
                )
        return cls(frozenset(names), tuple(networks), all_devices, frozenset(devices), tuple(dirs))

    @property
    def enabled(self) -> bool:
        return bool(
            self.names or self.networks or self.all_devices or self.devices or self.file_dirs
        )

    def describe(self) -> str:
        """The list as the operator wrote it, for messages and the start-up log."""
        items = sorted(self.names) + [str(n) for n in self.networks]
        items += ["device"] if self.all_devices else [f"device:{n}" for n in sorted(self.devices)]
        items += [f"file:{d}" for d in self.file_dirs]
        return ", ".join(items) or "nothing"

    def check(self, url: StreamURL, *, resolve: Resolver = socket.getaddrinfo) -> str | None:
        """The IP address to connect to for `url` (None for a file or a device), or
        StreamRefused saying why it may not be opened."""
        if not self.enabled:
            raise StreamRefused(
                "live streams are off on this server: start it with --allow-stream-hosts "
                "naming the cameras' hosts, networks (CIDR) or 'device'"
            )
        if url.kind == "device":
            if self.all_devices or url.device in self.devices:
                return None
            raise StreamRefused(
                f"{url.display} is not allowed (--allow-stream-hosts: {self.describe()})"
            )
        if url.kind == "file":
            path = Path(url.target).resolve()
            if any(path.is_relative_to(folder) for folder in self.file_dirs):
                return None
            raise StreamRefused(
                f"{url.display} is not under a folder allowed by --allow-stream-hosts "
                f"({self.describe()})"
            )
        host = url.host or ""
        literal = _ip(host)
        if literal is not None:
            if self._in_networks(literal):
                return str(literal)
            raise StreamRefused(
                f"host {host} is not allowed (--allow-stream-hosts: {self.describe()})"
            )
        try:
            infos = resolve(host, url.port, type=socket.SOCK_STREAM)
        except (socket.gaierror, UnicodeError) as error:
            raise StreamRefused(f"host {host} does not resolve: {error}") from None
        addresses = [a for a in (_ip(str(info[4][0])) for info in infos) if a is not None]
        if not addresses:
            raise StreamRefused(f"host {host} resolves to no address")
        if host in self.names:
            return str(addresses[0])
        for address in addresses:
            if self._in_networks(address):
                return str(address)
        shown = ", ".join(str(a) for a in addresses[:4])
        raise StreamRefused(
            f"host {host} ({shown}) is not allowed (--allow-stream-hosts: {self.describe()})"
        )

    def _in_networks(self, address: IPAddress) -> bool:
        return any(address.version == n.version and address in n for n in self.networks)


def _ip(text: str) -> IPAddress | None:
    """The address `text` spells; an IPv4-mapped IPv6 one (::ffff:10.0.0.1) as IPv4."""
    try:
        address = ipaddress.ip_address(text.strip("[]"))
    except ValueError:
        return None
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        return address.ipv4_mapped
    return address


def _is_ip(text: str) -> bool:
    return _ip(text) is not None


def _is_hostname(text: str) -> bool:
    labels = text.split(".")
    return (
        0 < len(text) <= 253
        and all(0 < len(label) <= 63 for label in labels)
        and all(c.isalnum() or c == "-" for label in labels for c in label)
        and not labels[-1].isdigit()  # '10.0.0' or '2130706433' are numbers, not names
    )
