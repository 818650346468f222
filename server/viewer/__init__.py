"""The live viser viewer (an adapter: every viser call of the project is in this package).

`start_viewer(settings, runner, library)` is what the app's lifespan calls.
"""

from .viewer import Viewer, ViewerPortInUse, ViewerStartError, check_port_free, start_viewer

__all__ = ["Viewer", "ViewerPortInUse", "ViewerStartError", "check_port_free", "start_viewer"]
