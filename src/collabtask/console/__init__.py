"""The web operator console: see the team, inject by clicking on the map, watch it negotiate.

``collabtask console`` serves it (see ``docs/console.md``).  The console
hosts its own operator node, the same :class:`collabtask.protocol.Node` as
the vehicles (the paper's Section 2: every console runs an identical CTM
instance), behind a :class:`Binding` to a simulated or a live team.
"""

from ._app import Console, MapOptions, create_app, static_dir
from ._binding import (
    DEFAULT_CONSOLE_ID,
    Binding,
    ConsoleError,
    SimBinding,
    Traffic,
)
from ._live import TRANSPORTS, LiveBinding, open_live_binding
from ._map import area_from_text
from ._motion import DisplayTrack, VehicleView
from ._serve import BackgroundServer
from ._world import MESSAGE_TYPES, TASK_STATES, World
from .cli import DEFAULT_PORT

__all__ = [
    "DEFAULT_CONSOLE_ID",
    "DEFAULT_PORT",
    "MESSAGE_TYPES",
    "TASK_STATES",
    "TRANSPORTS",
    "BackgroundServer",
    "Binding",
    "Console",
    "ConsoleError",
    "DisplayTrack",
    "LiveBinding",
    "MapOptions",
    "SimBinding",
    "Traffic",
    "VehicleView",
    "World",
    "area_from_text",
    "create_app",
    "open_live_binding",
    "static_dir",
]
