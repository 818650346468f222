"""A browser-less client of viser's websocket protocol, for the tests and benchmarks.

It does what a browser tab does on the wire: the `viser-v<version>` handshake, a first
`ViewerCameraMessage` (without it the server does not count it as a client), then it
decodes every server window ([u64 raw msgpack size][u64 zstd size][zstd(msgpack)]
followed by 8-byte-aligned raw array buffers) on a background thread, and can send
`GuiUpdateMessage`s as if a slider had been moved or a button clicked.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import msgspec
import zstandard


def decode_window(raw: bytes) -> list[dict[str, Any]]:
    """The messages of one server->client websocket message (array buffers left out)."""
    inner_size = int.from_bytes(raw[0:8], "little")
    compressed_size = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        raw[16 : 16 + compressed_size], max_output_size=inner_size
    )
    payload = msgspec.msgpack.decode(inner)
    return list(payload["messages"])


class ViserProtocolClient:
    """Connects to `url` (ws://host:port/ or a relay) and records what arrives.

    image_times: arrival times (time.monotonic) of each image update of `image_node`.
    gui_uuids: GUI label -> uuid, from the GUI creation messages.
    """

    def __init__(
        self,
        url: str,
        *,
        image_node: str = "/video/frame",
        on_message: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        import viser
        from websockets.sync.client import connect

        self._ws = connect(
            url,
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            compression=None,
            open_timeout=10,
        )
        self._image_node = image_node
        self._on_message = on_message
        self._lock = threading.Lock()
        self.image_times: list[float] = []
        self.gui_uuids: dict[str, str] = {}
        self.gui_values: dict[str, Any] = {}
        self.replay_done = threading.Event()
        self.closed = threading.Event()
        self.message_count = 0
        self.notifications: list[dict[str, Any]] = []  # props of each notification shown
        self._send(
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
        self._thread = threading.Thread(
            target=self._receive, name="viser-protocol-client", daemon=True
        )
        self._thread.start()

    def _send(self, message: dict[str, Any]) -> None:
        self._ws.send(msgspec.msgpack.encode(message))

    def _receive(self) -> None:
        try:
            for raw in self._ws:
                if not isinstance(raw, bytes):
                    continue
                now = time.monotonic()
                for message in decode_window(raw):
                    self._handle(message, now)
        except Exception:
            pass
        finally:
            self.closed.set()

    def _handle(self, message: dict[str, Any], now: float) -> None:
        kind = message.get("type", "")
        with self._lock:
            self.message_count += 1
            if kind == "ReplayDoneMessage":
                self.replay_done.set()
            elif kind == "NotificationShowMessage":
                self.notifications.append(dict(message.get("props", {})))
            elif kind in ("SceneNodeUpdateMessage",) and message.get("name") == self._image_node:
                if "_data" in message.get("updates", {}):
                    self.image_times.append(now)
            elif kind == "ImageMessage" and message.get("name") == self._image_node:
                self.image_times.append(now)
            elif (
                kind.startswith("Gui")
                and isinstance(message.get("props"), dict)
                and "uuid" in message
            ):
                label = message["props"].get("label")
                if label:
                    self.gui_uuids[label] = message["uuid"]
                    if "value" in message["props"]:
                        self.gui_values[label] = message["props"]["value"]
            elif kind == "GuiUpdateMessage":
                updates = message.get("updates", {})
                label = next(
                    (k for k, v in self.gui_uuids.items() if v == message.get("uuid")), None
                )
                if label is not None and "value" in updates:
                    self.gui_values[label] = updates["value"]
        if self._on_message is not None:
            self._on_message(message)

    def wait_for_gui(self, label: str, timeout_s: float = 10.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if label in self.gui_uuids:
                    return self.gui_uuids[label]
            time.sleep(0.02)
        raise TimeoutError(f"no GUI element labelled {label!r} arrived")

    def set_value(self, label: str, value: Any) -> None:
        """As if the user moved the control labelled `label` to `value`."""
        self._send(
            {
                "type": "GuiUpdateMessage",
                "uuid": self.wait_for_gui(label),
                "updates": {"value": value},
            }
        )

    def click(self, label: str) -> None:
        self.set_value(label, True)

    def images_since(self, t0: float) -> int:
        with self._lock:
            return sum(1 for t in self.image_times if t >= t0)

    def close(self) -> None:
        self._ws.close()
        self._thread.join(5.0)
