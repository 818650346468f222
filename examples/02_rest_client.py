"""A REST client of `psotrack serve` with only the standard library: upload a clip, start a job,
poll it, fetch its results.

    psotrack serve &                                   # in another terminal
    python examples/02_rest_client.py http://127.0.0.1:8000
    python examples/02_rest_client.py URL --video VIDEO --init X,Y,W,H [--token TOKEN]

Every call is one of SPEC's endpoints: POST /api/videos (multipart field `file`), POST
/api/jobs, GET /api/jobs/{id} until its status is final, GET /api/jobs/{id}/results. Errors
come back as {"detail": "..."}; they are printed and the script exits 1.
"""

from __future__ import annotations

import argparse
import json
import time
import urllib.error
import urllib.request
import uuid
from pathlib import Path
from typing import Any

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "occlusion" / "video.mp4"
SAMPLE_BOX = "32,220,64,40"  # the first row of samples/occlusion/gt/gt.txt
FINAL = ("done", "failed", "cancelled")


class ApiError(RuntimeError):
    """A non-2xx answer: its status and the server's `detail`."""


class Client:
    def __init__(self, base_url: str, token: str | None = None) -> None:
        self.base = base_url.rstrip("/")
        self.headers = {"Authorization": f"Bearer {token}"} if token else {}

    def call(
        self, method: str, path: str, body: bytes | None = None, content_type: str = ""
    ) -> Any:
        headers = dict(self.headers)
        if content_type:
            headers["Content-Type"] = content_type
        request = urllib.request.Request(self.base + path, body, headers, method=method)
        try:
            with urllib.request.urlopen(request, timeout=60) as response:
                return json.load(response)
        except urllib.error.HTTPError as error:
            try:
                detail = json.load(error).get("detail", "")
            except ValueError:
                detail = error.reason
            raise ApiError(f"{method} {path}: {error.code} {detail}") from None

    def json(self, method: str, path: str, payload: Any) -> Any:
        return self.call(method, path, json.dumps(payload).encode(), "application/json")

    def upload(self, path: Path) -> dict[str, Any]:
        """POST /api/videos with the file as multipart field `file`."""
        boundary = uuid.uuid4().hex
        body = b"".join(
            [
                f"--{boundary}\r\n".encode(),
                f'Content-Disposition: form-data; name="file"; filename="{path.name}"\r\n'.encode(),
                b"Content-Type: application/octet-stream\r\n\r\n",
                path.read_bytes(),
                f"\r\n--{boundary}--\r\n".encode(),
            ]
        )
        return self.call("POST", "/api/videos", body, f"multipart/form-data; boundary={boundary}")

    def wait(self, job_id: str, interval_s: float = 0.25) -> dict[str, Any]:
        """Poll GET /api/jobs/{id} until the job is done, failed or cancelled."""
        while True:
            job = self.call("GET", f"/api/jobs/{job_id}")
            if job["status"] in FINAL:
                return job
            print(f"  {job['status']}: {job['frames_done']} of {job['frames_total']} frames")
            time.sleep(interval_s)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url", help="the server, e.g. http://127.0.0.1:8000")
    parser.add_argument("--video", type=Path, default=SAMPLE)
    parser.add_argument("--init", default=SAMPLE_BOX, help="the target's box on frame 0: X,Y,W,H")
    parser.add_argument("--token", help="the server's bearer token, if it has one")
    args = parser.parse_args()
    client = Client(args.url, args.token)
    try:
        video = client.upload(args.video)
        print(f"uploaded {video['name']}: {video['frames']} frames as {video['video_id']}")
        init = [float(v) for v in args.init.split(",")]
        job = client.json("POST", "/api/jobs", {"video_id": video["video_id"], "init": init})
        print(f"job {job['job_id']} {job['status']}")
        job = client.wait(job["job_id"])
        if job["status"] != "done":
            print(f"job {job['status']}: {job['error']}")
            return 1
        results = client.call("GET", f"/api/jobs/{job['job_id']}/results")
    except ApiError as error:
        print(f"error: {error}")
        return 1
    boxes = [t for f in results["frames"] for t in f["tracks"] if t["state"] == "tracked"]
    print(
        f"done: {len(results['frames'])} frames, {len(boxes)} tracked boxes, "
        f"{results['timing']['frames_per_second']:.0f} frames/s"
    )
    print(f"  last box {results['frames'][-1]['tracks'][0]['box']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
