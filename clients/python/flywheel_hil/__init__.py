"""flywheel-hil's Python client: the contract's message classes (from the descriptor set shipped
with the package, the same bytes the rig's `describe` carries), a client for the rig's queries and
events, and a controller base class that keeps the timing contract, so that a controller is its
`on_sample` law alone.

    from flywheel_hil import RigClient, Controller
"""

from .contract import messages
from .rig import Event, RigClient, RigError
from .controller import Controller

__all__ = ["messages", "Event", "RigClient", "RigError", "Controller"]
