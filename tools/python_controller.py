#!/usr/bin/env python3
"""A closed-loop controller for flywheel-hil in Python, written from docs/controller-guide.md.

It levitates the rotor with its own decentralised PD law (PID on the axial axis, with the
weight's feedforward), fails the magnetic bearings at --fail-at by a fault query, and reports
the drop. Its message classes come from the rig's `describe` reply (the contract's
FileDescriptorSet), so it needs neither the .proto files nor a protobuf compiler.

    pip install -r tools/requirements.txt
    flywheel-hil serve --mode lockstep --rig-id rig-1 --controller-id py --duration 0.5 \\
        --listen tcp/127.0.0.1:7447 &
    python tools/python_controller.py --connect tcp/127.0.0.1:7447 --rig-id rig-1 --controller-id py

Prints one JSON line on stdout at the end: the largest probe orbit before the failure, the tick
of the failure, and the first contact the rig reported. Exits 0 when the rotor stayed levitated
until the failure and touched down after it, 1 otherwise (the reason on stderr).
"""

import argparse
import json
import math
import sys
import threading
import time

import zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

AXES = ["top_x", "top_y", "bottom_x", "bottom_y", "axial"]


def field_bytes(buf: bytes, wanted: int) -> bytes:
    """The bytes of length-delimited field `wanted` in a protobuf message, by the wire format
    alone: what it takes to read RigDescription.file_descriptor_set (field 5) before the
    message classes exist."""

    def varint(i: int):
        shift, value = 0, 0
        while True:
            b = buf[i]
            value |= (b & 0x7F) << shift
            i += 1
            if b < 0x80:
                return value, i
            shift += 7

    i = 0
    while i < len(buf):
        key, i = varint(i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            _, i = varint(i)
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        elif wire == 2:
            n, i = varint(i)
            if number == wanted:
                return buf[i:i + n]
            i += n
        else:
            raise ValueError(f"unsupported wire type {wire}")
    raise ValueError(f"field {wanted} not present")


def contract(description: bytes):
    """Message classes of the rig's contract, built from its describe reply."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(field_bytes(description, 5))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)

    def cls(name: str):
        return message_factory.GetMessageClass(pool.FindMessageTypeByName(f"flywheel.v1.{name}"))

    return {n: cls(n) for n in ["RigDescription", "FastSample", "Command", "FaultRequest", "FaultReply", "RigEvent"]}


class PdController:
    """Decentralised PD per axis on the probes (filtered derivative), PID with the weight's
    feedforward on the axial axis. Currents in A, positions in m."""

    def __init__(self, args, tick_rate_hz: float, sensitivity_v_per_m: list):
        self.a = args
        self.dt = 1.0 / tick_rate_hz
        self.sens = sensitivity_v_per_m
        self.alpha = math.exp(-2.0 * math.pi * args.derivative_cutoff_hz * self.dt)
        self.reset()

    def reset(self):
        self.last_x = [0.0] * 5
        self.deriv = [0.0] * 5
        self.integral = 0.0
        self.started = False

    def step(self, probe_v) -> list:
        a, out = self.a, []
        for k in range(5):
            v = probe_v[k]
            # A dropped-out probe (NaN): hold the last position.
            x = v / self.sens[k] if math.isfinite(v) else self.last_x[k]
            raw = (x - self.last_x[k]) / self.dt if self.started else 0.0
            self.deriv[k] = self.alpha * self.deriv[k] + (1.0 - self.alpha) * raw
            self.last_x[k] = x
            if k == 4:
                self.integral += x * self.dt
                i = -(a.axial_kp * x + a.axial_kd * self.deriv[k]) + a.axial_feedforward - a.axial_ki * self.integral
            else:
                i = -(a.radial_kp * x + a.radial_kd * self.deriv[k])
            out.append(max(-a.max_current, min(a.max_current, i)))
        self.started = True
        return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                   help="zenoh endpoint of the rig, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--rig-id", default="rig-1")
    p.add_argument("--controller-id", default="py", help="the id the rig was started with (--controller-id)")
    p.add_argument("--fail-at", type=float, default=0.2, help="simulated time of the bearing failure [s]")
    p.add_argument("--fault", default="mb:all:power_loss", help="the fault to inject (the rig's spec syntax)")
    p.add_argument("--after", type=float, default=0.1,
                   help="simulated time to wait for the touchdown after the failure [s]")
    p.add_argument("--leave-after-touchdown", action="store_true",
                   help="leave once the touchdown is seen instead of answering until the rig's run ends "
                        "(a rig serving in lockstep or paced then waits for a controller)")
    p.add_argument("--timeout", type=float, default=120.0, help="wall-clock bound on the whole run [s]")
    p.add_argument("--radial-kp", type=float, default=9500.0, help="A/m")
    p.add_argument("--radial-kd", type=float, default=7.0, help="A s/m")
    p.add_argument("--axial-kp", type=float, default=13550.0, help="A/m")
    p.add_argument("--axial-kd", type=float, default=14.0, help="A s/m")
    p.add_argument("--axial-ki", type=float, default=67750.0, help="A/(m s)")
    p.add_argument("--axial-feedforward", type=float, default=-1.066, help="A: carries the weight")
    p.add_argument("--derivative-cutoff-hz", type=float, default=2500.0)
    p.add_argument("--max-current", type=float, default=4.0, help="A")
    args = p.parse_args()
    deadline = time.monotonic() + args.timeout
    base = f"flywheel/v1/{args.rig_id}"

    def fail(msg: str) -> int:
        print(f"error: {msg}", file=sys.stderr, flush=True)
        return 1

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    with zenoh.open(conf) as session:
        rig_seen, rig_gone = threading.Event(), threading.Event()
        progressed = threading.Condition()

        def on_rig(s):
            # The rig's token: up while it serves, withdrawn when its run has ended.
            (rig_seen if s.kind == zenoh.SampleKind.PUT else rig_gone).set()
            with progressed:
                progressed.notify_all()

        _alive = session.liveliness().declare_subscriber(f"{base}/alive/rig", on_rig, history=True)
        if not rig_seen.wait(max(0.0, deadline - time.monotonic())):
            return fail(f"rig {args.rig_id} not seen at {', '.join(args.connect)}")

        # Discovery: the description carries the contract and the probes' sensitivities.
        description = None
        for reply in session.get(f"{base}/describe", timeout=10.0):
            if reply.ok is not None:
                description = reply.ok.payload.to_bytes()
        if description is None:
            return fail(f"no reply on {base}/describe")
        pb = contract(description)
        d = pb["RigDescription"].FromString(description)
        by_name = {s.name: s.sensitivity for s in d.signals}
        sens = [by_name.get(f"probe.{a}", 0.0) for a in AXES]
        if not all(s > 0 for s in sens):
            return fail(f"the description lacks probe sensitivities: {sorted(by_name)}")
        ctl = PdController(args, d.tick_rate_hz, sens)
        fail_tick = round(args.fail_at * d.tick_rate_hz)
        end_tick = round((args.fail_at + args.after) * d.tick_rate_hz)
        print(f"rig {d.rig_id}: {d.tick_rate_hz:g} Hz; failing {args.fault} at tick {fail_tick}",
              file=sys.stderr, flush=True)

        _token = session.liveliness().declare_token(f"{base}/alive/controller/{args.controller_id}")
        pub = session.declare_publisher(f"{base}/command", priority=zenoh.Priority.REAL_TIME, express=True,
                                        congestion_control=zenoh.CongestionControl.BLOCK)
        # "kept": the last 16 answers by tick, to answer a repeated sample again (the rig resends
        # the one it waits for, and after a network outage one of the last few).
        state = {"epoch": None, "tick": -1, "kept": {}, "max_orbit_um": 0.0, "contact": None,
                 "events": [], "lock": threading.Lock()}

        def on_sample(s):
            m = pb["FastSample"].FromString(s.payload.to_bytes())
            h = m.header
            if h.epoch != state["epoch"] or (h.tick == 0 and state["tick"] > 0 and 0 not in state["kept"]):
                # A reset, or a rig started again: forget the controller's state.
                state["epoch"], state["tick"], state["kept"] = h.epoch, -1, {}
                ctl.reset()
            if h.tick in state["kept"]:
                pub.put(state["kept"][h.tick])  # a sample answered already: the same answer
                return
            if h.tick < state["tick"]:
                return
            currents = ctl.step(list(m.probe_v))
            cmd = pb["Command"](controller_id=args.controller_id, answers_tick=h.tick, epoch=h.epoch,
                                control_current_a=currents)
            payload = cmd.SerializeToString()
            state["kept"][h.tick] = payload
            state["kept"].pop(h.tick - 16, None)
            state["tick"] = h.tick
            pub.put(payload)
            if h.tick < fail_tick:
                for k in (0, 2):
                    if math.isfinite(m.probe_v[k]) and math.isfinite(m.probe_v[k + 1]):
                        r = math.hypot(m.probe_v[k] / sens[k], m.probe_v[k + 1] / sens[k + 1]) * 1e6
                        state["max_orbit_um"] = max(state["max_orbit_um"], r)
            with progressed:
                progressed.notify_all()

        def on_event(s):
            e = pb["RigEvent"].FromString(s.payload.to_bytes())
            with state["lock"]:
                state["events"].append(e.kind)
                if e.kind == "first_contact" and state["contact"] is None:
                    state["contact"] = (e.header.tick, json.loads(e.detail_json).get("time_s"))
            with progressed:
                progressed.notify_all()

        _events = session.declare_subscriber(f"{base}/event", on_event)
        _samples = session.declare_subscriber(f"{base}/sample/fast", on_sample)

        def wait_for(pred, what: str) -> bool:
            with progressed:
                while not pred():
                    left = deadline - time.monotonic()
                    if left <= 0:
                        print(f"error: {what} did not happen within --timeout {args.timeout:g} s "
                              f"(last tick {state['tick']})", file=sys.stderr, flush=True)
                        return False
                    progressed.wait(min(left, 0.5))
            return True

        if not wait_for(lambda: state["tick"] >= fail_tick, f"tick {fail_tick}"):
            return 1
        levitated_contact = state["contact"]
        request = pb["FaultRequest"](inject=pb["FaultRequest"].Inject(spec=args.fault))
        ack = None
        for reply in session.get(f"{base}/fault", payload=request.SerializeToString(), timeout=10.0):
            if reply.ok is not None:
                ack = pb["FaultReply"].FromString(reply.ok.payload.to_bytes())
        if ack is None or ack.error:
            return fail(f"the fault was not taken: {ack.error if ack else 'no reply'}")
        failed_at = state["tick"]
        wait_for(lambda: state["contact"] is not None or state["tick"] >= end_tick, "the touchdown")
        touchdown = state["contact"]
        if not args.leave_after_touchdown:
            # The rig's run goes on after the touchdown: answer until it ends (its token goes).
            print("answering until the rig's run ends", file=sys.stderr, flush=True)
            if not wait_for(rig_gone.is_set, "the end of the rig's run"):
                return 1
        summary = {
            "controller_id": args.controller_id,
            "levitated_max_orbit_um": round(state["max_orbit_um"], 3),
            "fault": args.fault,
            "fault_id": ack.acknowledged_id,
            "failed_at_tick": failed_at,
            "first_contact": None if touchdown is None else {"tick": touchdown[0], "time_s": touchdown[1]},
            "last_tick": state["tick"],
            "events": state["events"],
        }
        # Stop answering before the session closes (a sample may still be on its way in).
        _samples.undeclare()
        _events.undeclare()
        print(json.dumps(summary), flush=True)
        if levitated_contact is not None:
            return fail(f"the rotor touched down before the failure (tick {levitated_contact[0]})")
        if touchdown is None:
            return fail(f"no touchdown within {args.after:g} s of the failure")
    return 0


if __name__ == "__main__":
    sys.exit(main())
