"""A controller base class that keeps the rig's timing contract: arming, epochs, repeated
samples and `answers_tick` (docs/controller-guide.md). A controller is its `on_sample` law."""

import threading

import zenoh

from .contract import messages

#: Answers kept, by tick, to answer a repeated sample with the same command (the rig resends the
#: sample it waits for, and after a network outage one of the last few).
KEPT = 16


class Controller:
    """Subclass and write `on_sample(sample) -> five control currents [A]` (top x, top y,
    bottom x, bottom y, axial), and `reset()` if the law keeps state. `run` then drives the rig
    until its run ends (its liveliness token goes), `stop()` is called, or `timeout_s` passes."""

    def on_sample(self, sample) -> list:
        raise NotImplementedError

    def reset(self):
        """The rig was reset or started again: forget what earlier samples taught."""

    def on_answered(self, sample, currents):
        """Called after each answer, outside the contract's path (bookkeeping, progress)."""

    def stop(self):
        self._stopped = True
        if self._client is not None:
            self._client.notify()

    def run(self, client, controller_id: str, timeout_s: float = 600.0) -> bool:
        """Declares `alive/controller/<controller_id>`, answers every sample of `client`'s rig
        and returns True when the rig's run ended (or `stop()` was called), False on timeout."""
        self._client, self._stopped = client, False
        s, base = client.session, client.base
        token = s.liveliness().declare_token(f"{base}/alive/controller/{controller_id}")
        pub = s.declare_publisher(f"{base}/command", priority=zenoh.Priority.REAL_TIME, express=True,
                                  congestion_control=zenoh.CongestionControl.BLOCK)
        st = {"epoch": None, "tick": -1, "kept": {}}
        lock = threading.Lock()

        def on_fast(msg):
            m = messages.FastSample.FromString(msg.payload.to_bytes())
            h = m.header
            with lock:
                if h.epoch != st["epoch"] or (h.tick == 0 and st["tick"] > 0 and 0 not in st["kept"]):
                    # A new epoch (a reset), or the rig started again: nothing carries over.
                    st["epoch"], st["tick"], st["kept"] = h.epoch, -1, {}
                    self.reset()
                if h.tick in st["kept"]:
                    pub.put(st["kept"][h.tick])  # answered already: the same answer again
                    return
                if h.tick < st["tick"]:
                    return
                currents = [float(c) for c in self.on_sample(m)]
                cmd = messages.Command(controller_id=controller_id, answers_tick=h.tick, epoch=h.epoch,
                                       control_current_a=currents)
                payload = cmd.SerializeToString()
                st["kept"][h.tick] = payload
                st["kept"].pop(h.tick - KEPT, None)
                st["tick"] = h.tick
                pub.put(payload)
            self.on_answered(m, currents)

        sub = s.declare_subscriber(f"{base}/sample/fast", on_fast)
        try:
            return client.wait(lambda: self._stopped or client.gone.is_set(), timeout_s)
        finally:
            # Stop answering before anything closes (a sample may still be on its way in).
            sub.undeclare()
            pub.undeclare()
            token.undeclare()
            self._client = None

    _client = None
    _stopped = False
