"""The live viser viewer: an adapter, and the only package of the project that calls viser.

* `scene.SceneView` owns every scene node: created once under fixed names, then updated
  (the frame via `handle.image = rgb`, boxes as fixed-capacity line-segment nodes).
* `controls.Controls` builds the GUI panel; its callbacks (viser's thread pool) only call
  `ViewerActions`, never a tracker.
* `viewer.Viewer` wires them to the job runner: the job's thread hands each
  `(FrameUpdate, frame)` to a one-slot "newest wins" mailbox; a producer thread pushes the
  newest one at the stream rate and does the housekeeping; panel actions go to the runner's
  control API (`post_params`, `pause`, `resume`, `step`, `submit`, `cancel`, `set_pace`),
  the same calls as the REST API.
* `geometry` is the pure pixel <-> world math. (A browser-less client of viser's protocol,
  for the tests and benchmarks, is tests/viser_client.py.)

`start_viewer(settings, runner, library)` is what the app's lifespan calls; it raises
`ViewerPortInUse` rather than letting viser move to another port.
"""

from .viewer import Viewer, ViewerPortInUse, ViewerStartError, check_port_free, start_viewer

__all__ = ["Viewer", "ViewerPortInUse", "ViewerStartError", "check_port_free", "start_viewer"]
