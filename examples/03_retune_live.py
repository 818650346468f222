"""Retune a running job over the REST API and see the change in its results' `param_changes`.

    psotrack serve &                                   # in another terminal
    python examples/03_retune_live.py http://127.0.0.1:8000 [--set particles=40] [--pace 25]

Starts a job on the `occlusion` sample, paced at --pace frames per second so that it is still
running when it is retuned; once it has tracked --after frames, PATCH /api/jobs/{id}/params
sends the --set changes (the viewer's sliders do the same). The tracker takes them from its
next frame on, and the results document records from which frame each change applied.
Standard library only.
"""

from __future__ import annotations

import argparse
import json
import time
import urllib.error
import urllib.request
from typing import Any

SAMPLE_BOX = [32.0, 220.0, 64.0, 40.0]  # the first row of samples/occlusion/gt/gt.txt


def call(base: str, method: str, path: str, payload: Any = None) -> Any:
    """One JSON request; a non-2xx answer raises SystemExit with the server's `detail`."""
    body = None if payload is None else json.dumps(payload).encode()
    headers = {"Content-Type": "application/json"} if body is not None else {}
    request = urllib.request.Request(base.rstrip("/") + path, body, headers, method=method)
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return json.load(response)
    except urllib.error.HTTPError as error:
        raise SystemExit(
            f"{method} {path}: {error.code} {json.load(error).get('detail')}"
        ) from None


def value(text: str) -> Any:
    """A --set value as JSON (numbers, true/false), else the string itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url", help="the server, e.g. http://127.0.0.1:8000")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a parameter change (repeatable; default particles=40 iterations=6)",
    )
    parser.add_argument(
        "--pace", type=float, default=25.0, help="frames per second the job runs at"
    )
    parser.add_argument(
        "--after", type=int, default=20, help="retune once this many frames are done"
    )
    args = parser.parse_args()
    changes = dict(
        (name, value(text))
        for name, text in (s.split("=", 1) for s in args.set or ["particles=40", "iterations=6"])
    )

    job = call(
        args.url,
        "POST",
        "/api/jobs",
        {"sample": "occlusion", "init": SAMPLE_BOX, "pace_fps": args.pace},
    )
    job_id = job["job_id"]
    print(f"job {job_id} on the occlusion sample at {args.pace:g} frames/s")
    while (job := call(args.url, "GET", f"/api/jobs/{job_id}"))["frames_done"] < args.after:
        if job["status"] in ("done", "failed", "cancelled"):
            raise SystemExit(f"the job ended ({job['status']}) before it could be retuned")
        time.sleep(0.05)
    answer = call(args.url, "PATCH", f"/api/jobs/{job_id}/params", changes)
    applied = {name: answer["params"][name] for name in changes}
    print(f"retuned at about frame {job['frames_done']}: {applied}")
    while job["status"] not in ("done", "failed", "cancelled"):
        time.sleep(0.1)
        job = call(args.url, "GET", f"/api/jobs/{job_id}")
    results = call(args.url, "GET", f"/api/jobs/{job_id}/results")
    print(f"job {job['status']}; param_changes in its results:")
    for change in results["param_changes"]:
        params = change["params"]
        shown = params if change["frame"] > 0 else {k: params[k] for k in changes}
        print(f"  from frame {change['frame']}: {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
