"""Streaming multipart upload: the request body goes to disk chunk by chunk.

FastAPI's `UploadFile` spools the whole body before the endpoint runs, so a size limit
could only be checked afterwards. Here the body is parsed as it arrives
(python-multipart's push parser) and the upload is refused with 413 as soon as the
limit is passed; the partial file is deleted.
"""

from __future__ import annotations

import contextlib
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.requests import ClientDisconnect, Request

from .errors import InvalidRequestError, UploadTooLargeError

FIELD_NAME = "file"
# Multipart framing (boundaries, part headers) on top of the file's own bytes.
_FRAMING_ALLOWANCE = 64 * 1024
_MAX_OTHER_FIELD_BYTES = 64 * 1024
_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def display_name(client_name: str | None) -> str:
    """The client's file name reduced to a harmless label: no folders, no control characters."""
    name = (client_name or "").replace("\\", "/").rsplit("/", 1)[-1]
    name = _CONTROL.sub("", name).strip().strip(".")
    return name[:200] or "upload"


@dataclass(frozen=True)
class ReceivedFile:
    path: Path
    client_name: str
    size_bytes: int


class _PartCollector:
    """Callbacks for MultipartParser that write the `field` part to `handle` and keep the
    other (small) fields' values in `fields`."""

    def __init__(self, handle: BinaryIO, max_bytes: int, field: str = FIELD_NAME) -> None:
        self.handle = handle
        self.max_bytes = max_bytes
        self.field = field
        self.size = 0
        self.other_bytes = 0
        self.found = False
        self.client_name = ""
        self.fields: dict[str, bytearray] = {}
        self._in_file = False
        self._other: bytearray | None = None
        self._header_field = b""
        self._header_value = b""
        self._headers: dict[bytes, bytes] = {}

    def callbacks(self) -> dict[str, object]:
        return {
            "on_part_begin": self._part_begin,
            "on_header_field": self._header_field_cb,
            "on_header_value": self._header_value_cb,
            "on_header_end": self._header_end,
            "on_headers_finished": self._headers_finished,
            "on_part_data": self._part_data,
            "on_part_end": self._part_end,
        }

    def _part_begin(self) -> None:
        self._headers = {}
        self._in_file = False
        self._other = None

    def _header_field_cb(self, data: bytes, start: int, end: int) -> None:
        self._header_field += data[start:end]

    def _header_value_cb(self, data: bytes, start: int, end: int) -> None:
        self._header_value += data[start:end]

    def _header_end(self) -> None:
        self._headers[self._header_field.lower()] = self._header_value
        self._header_field = b""
        self._header_value = b""

    def _headers_finished(self) -> None:
        _, options = parse_options_header(self._headers.get(b"content-disposition", b""))
        name = options.get(b"name", b"").decode("latin-1")
        if name == self.field and not self.found:
            self._in_file = True
            self.found = True
            self.client_name = options.get(b"filename", b"").decode("utf-8", "replace")
        elif name not in self.fields:  # the first part of a name counts
            self._other = self.fields[name] = bytearray()

    def _part_data(self, data: bytes, start: int, end: int) -> None:
        if not self._in_file:
            self.other_bytes += end - start
            if self.other_bytes > _MAX_OTHER_FIELD_BYTES:
                raise InvalidRequestError(
                    f"form fields other than '{self.field}' are limited to "
                    f"{_MAX_OTHER_FIELD_BYTES} bytes"
                )
            if self._other is not None:
                self._other += data[start:end]
            return
        self.size += end - start
        if self.size > self.max_bytes:
            raise UploadTooLargeError(_too_large(self.max_bytes))
        self.handle.write(data[start:end])

    def _part_end(self) -> None:
        self._in_file = False
        self._other = None


def _too_large(max_bytes: int) -> str:
    return f"upload too large: the limit is {max_bytes} bytes ({max_bytes / 2**20:.1f} MiB)"


async def drain_body(request: Request, *, max_bytes: int) -> None:
    """Read and discard the body (up to `max_bytes` plus framing) so that a refusal sent
    before it reaches a client still writing its upload, instead of a reset connection."""
    seen = 0
    with contextlib.suppress(ClientDisconnect):
        async for chunk in request.stream():
            seen += len(chunk)
            if seen > max_bytes + _FRAMING_ALLOWANCE:
                return


async def receive_upload(request: Request, part_path: Path, *, max_bytes: int) -> ReceivedFile:
    """Stream the multipart field `file` of `request` into `part_path`.

    Raises UploadTooLargeError (413) once more than `max_bytes` of file data arrive (or
    Content-Length announces more), InvalidRequestError (422) for a body that is not
    multipart or has no `file` field. `part_path` is deleted on any error.
    """
    form = await receive_form(request, part_path, max_bytes=max_bytes, field=FIELD_NAME)
    if form.file is None:
        raise InvalidRequestError(f"the multipart body has no '{FIELD_NAME}' field")
    if form.file.size_bytes == 0:
        with contextlib.suppress(FileNotFoundError):
            part_path.unlink()
        raise InvalidRequestError(f"the '{FIELD_NAME}' field is empty")
    return form.file


@dataclass(frozen=True)
class ReceivedForm:
    """A multipart body: its file part on disk (None when it had none) and its other fields."""

    file: ReceivedFile | None
    fields: dict[str, str]


async def receive_form(
    request: Request, part_path: Path, *, max_bytes: int, field: str
) -> ReceivedForm:
    """Stream the multipart field `field` of `request` into `part_path`; the other fields
    (64 KiB in all) are returned as text. Errors as `receive_upload`; without a `field` part,
    `part_path` is deleted and `file` is None."""
    content_type, options = parse_options_header(request.headers.get("content-type", ""))
    boundary = options.get(b"boundary")
    if content_type != b"multipart/form-data" or not boundary:
        raise InvalidRequestError(
            f"expected a multipart/form-data body with a '{field}' field, "
            f"got content type {content_type.decode('latin-1') or 'none'!r}"
        )
    announced = request.headers.get("content-length")
    if announced and announced.isdigit() and int(announced) > max_bytes + _FRAMING_ALLOWANCE:
        raise UploadTooLargeError(_too_large(max_bytes))

    part_path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with open(part_path, "wb") as handle:
            collector = _PartCollector(handle, max_bytes, field)
            parser = MultipartParser(boundary, collector.callbacks())  # type: ignore[arg-type]
            try:
                async for chunk in request.stream():
                    if chunk:
                        parser.write(chunk)
            except ClientDisconnect:
                raise InvalidRequestError("the client disconnected during the upload") from None
            parser.finalize()
            handle.flush()
            os.fsync(handle.fileno())
        fields = {}
        for name, value in collector.fields.items():
            try:
                fields[name] = value.decode("utf-8")
            except UnicodeDecodeError:
                raise InvalidRequestError(f"form field '{name}' is not UTF-8 text") from None
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            part_path.unlink()
        if isinstance(error, ValueError):  # python-multipart's parse errors
            raise InvalidRequestError(f"malformed multipart body: {error}") from None
        raise
    if not collector.found:
        with contextlib.suppress(FileNotFoundError):
            part_path.unlink()
        return ReceivedForm(None, fields)
    return ReceivedForm(ReceivedFile(part_path, collector.client_name, collector.size), fields)
