"""A client of one rig: finding it, its description, faults, status and events."""

import json
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, List, Optional

import zenoh

from .contract import messages


class RigError(RuntimeError):
    """The rig did not answer, or refused what it was asked."""


@dataclass
class Event:
    """A rig event: its kind (the `event` tag), where it happened, and its fields."""

    kind: str
    tick: int
    epoch: int
    sim_time_s: float
    detail: dict = field(default_factory=dict)


class RigClient:
    """One rig on zenoh, as a peer of `endpoints` (multicast scouting off)."""

    def __init__(self, endpoints: List[str], rig_id: str = "rig-1"):
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/endpoints", json.dumps(list(endpoints)))
        self.session = zenoh.open(conf)
        self.rig_id = rig_id
        self.base = f"flywheel/v1/{rig_id}"
        self.up = threading.Event()
        self.gone = threading.Event()
        self.changed = threading.Condition()
        self._alive = self.session.liveliness().declare_subscriber(
            f"{self.base}/alive/rig", self._on_rig, history=True)

    def _on_rig(self, s):
        # The rig's token: up while it serves, withdrawn when its run has ended.
        if s.kind == zenoh.SampleKind.PUT:
            self.gone.clear()
            self.up.set()
        else:
            self.gone.set()
        with self.changed:
            self.changed.notify_all()

    def close(self):
        self._alive.undeclare()
        self.session.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def wait_for_rig(self, timeout_s: float = 30.0):
        if not self.up.wait(timeout_s):
            raise RigError(f"rig {self.rig_id} not seen within {timeout_s:g} s")

    def _query(self, key: str, payload: Optional[bytes], reply_cls, timeout_s: float):
        # A get that no queryable matches ends at once with no reply: right after the rig starts,
        # its queryables may not have reached this session yet. Ask again until the deadline (a
        # query that reached the rig is answered, so this never repeats a request the rig took).
        deadline = time.monotonic() + timeout_s
        while True:
            got = None
            left = max(0.001, deadline - time.monotonic())
            for reply in self.session.get(f"{self.base}/{key}", payload=payload, timeout=left):
                if reply.ok is not None:
                    got = reply_cls.FromString(reply.ok.payload.to_bytes())
            if got is not None:
                return got
            if time.monotonic() + 0.05 >= deadline:
                raise RigError(f"no reply on {self.base}/{key} within {timeout_s:g} s")
            time.sleep(0.05)

    def describe(self, timeout_s: float = 10.0):
        """The rig's `RigDescription`: signals, the plant per axis, the delay, the frame."""
        return self._query("describe", None, messages.RigDescription, timeout_s)

    def inject(self, spec: str, at_s: Optional[float] = None, timeout_s: float = 10.0) -> int:
        """Registers a fault (`KIND:ARGS[@TIME_S]`, now or at `at_s`); returns its id."""
        inject = messages.FaultRequest.Inject(spec=spec)
        if at_s is not None:
            inject.at_s = at_s
        reply = self._query("fault", messages.FaultRequest(inject=inject).SerializeToString(),
                            messages.FaultReply, timeout_s)
        if reply.error:
            raise RigError(f"fault {spec!r} refused: {reply.error}")
        return reply.acknowledged_id

    def clear(self, fault_id: int, timeout_s: float = 10.0):
        """Clears fault `fault_id`: its effect ends at once."""
        reply = self._query("fault", messages.FaultRequest(clear=fault_id).SerializeToString(),
                            messages.FaultReply, timeout_s)
        if reply.error:
            raise RigError(f"clear {fault_id}: {reply.error}")

    def status(self, timeout_s: float = 5.0):
        """The next `RigStatus` the rig publishes (ten a second)."""
        got = []
        ready = threading.Event()

        def on_status(s):
            if not got:
                got.append(messages.RigStatus.FromString(s.payload.to_bytes()))
                ready.set()

        sub = self.session.declare_subscriber(f"{self.base}/status", on_status)
        try:
            if not ready.wait(timeout_s):
                raise RigError(f"no status from {self.rig_id} within {timeout_s:g} s")
            return got[0]
        finally:
            sub.undeclare()

    def on_event(self, callback: Callable[[Event], None]):
        """Calls `callback` with every event the rig says from now on; returns the subscriber
        (undeclare it to stop)."""

        def on(s):
            m = messages.RigEvent.FromString(s.payload.to_bytes())
            try:
                detail = json.loads(m.detail_json) if m.detail_json else {}
            except ValueError:
                detail = {}
            h = m.header
            callback(Event(m.kind, h.tick, h.epoch, h.sim_time_s, detail))

        return self.session.declare_subscriber(f"{self.base}/event", on)

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Waits until `predicate()` holds (checked whenever the rig's presence changes or
        `notify()` is called), at most `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        with self.changed:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.changed.wait(min(left, 0.5))
        return True

    def notify(self):
        with self.changed:
            self.changed.notify_all()
