"""Domain errors of the server, each mapped to one HTTP status in `app.py`."""

from __future__ import annotations


class ServerError(Exception):
    """Base of the errors below; `str(error)` is the message the client sees."""

    status_code = 500


class NotFoundError(ServerError):
    """An unknown video, sample, job or frame."""

    status_code = 404


class ConflictError(ServerError):
    """An action that does not fit the job's state (e.g. retuning a finished job)."""

    status_code = 409


class UploadTooLargeError(ServerError):
    status_code = 413


class NotAVideoError(ServerError):
    """An upload that does not decode as video."""

    status_code = 415


class InvalidRequestError(ServerError):
    """A well-formed request whose values cannot be used (a window outside the frame...)."""

    status_code = 422


class TooManyJobsError(ServerError):
    """The server-wide cap on live (queued or running) jobs is reached; the message names it."""

    status_code = 429


class BusyError(ServerError):
    """Too many requests of one kind at once; answered with `Retry-After: retry_after_s`."""

    status_code = 503

    def __init__(self, message: str, *, retry_after_s: int) -> None:
        super().__init__(message)
        self.retry_after_s = retry_after_s
