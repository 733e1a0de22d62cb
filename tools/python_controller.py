#!/usr/bin/env python3
"""A closed-loop controller for flywheel-hil in Python, written from docs/controller-guide.md and
the `flywheel_hil` package (clients/python) alone.

It levitates the rotor with its own decentralised PD law (PID on the axial axis, with the
weight's feedforward), fails the magnetic bearings at --fail-at by a fault query, answers until
the rig's run ends and reports the drop. The package keeps the timing contract (arming, epochs,
repeats, answers_tick); this file is the law and the experiment.

    pip install -r tools/requirements.txt ./clients/python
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

from flywheel_hil import Controller, RigClient, RigError

AXES = ["top_x", "top_y", "bottom_x", "bottom_y", "axial"]


class PdController(Controller):
    """Decentralised PD per axis on the probes (filtered derivative), PID with the weight's
    feedforward on the axial axis. Currents in A, positions in m; the probes' sensitivities and
    offsets come from the rig's description."""

    def __init__(self, args, tick_rate_hz: float, sensitivity_v_per_m: list, offset_v: list, fail_tick: int):
        self.a = args
        self.dt = 1.0 / tick_rate_hz
        self.sens, self.offset = sensitivity_v_per_m, offset_v
        self.alpha = math.exp(-2.0 * math.pi * args.derivative_cutoff_hz * self.dt)
        self.fail_tick = fail_tick
        self.tick, self.max_orbit_um = -1, 0.0
        self.progressed = threading.Condition()
        self.reset()

    def reset(self):
        self.last_x = [0.0] * 5
        self.deriv = [0.0] * 5
        self.integral = 0.0
        self.started = False

    def on_sample(self, sample) -> list:
        a, out = self.a, []
        for k in range(5):
            v = sample.probe_v[k]
            # A dropped-out probe (NaN): hold the last position.
            x = (v - self.offset[k]) / self.sens[k] if math.isfinite(v) else self.last_x[k]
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

    def on_answered(self, sample, currents):
        tick = sample.header.tick
        if tick < self.fail_tick:
            for k in (0, 2):
                r = math.hypot(self.last_x[k], self.last_x[k + 1]) * 1e6
                self.max_orbit_um = max(self.max_orbit_um, r)
        with self.progressed:
            self.tick = tick
            self.progressed.notify_all()

    def wait_tick(self, tick: int, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        with self.progressed:
            while self.tick < tick:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.progressed.wait(min(left, 0.5))
        return True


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
    p.add_argument("--no-fault", action="store_true",
                   help="inject nothing: levitate until the rig's run ends (for a test someone else runs on "
                        "the loop, such as `flywheel-hil sensitivity`); exits 0 when the rotor never touched")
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

    def left() -> float:
        return max(0.0, deadline - time.monotonic())

    def fail(msg: str) -> int:
        print(f"error: {msg}", file=sys.stderr, flush=True)
        return 1

    with RigClient(args.connect, args.rig_id) as rig:
        try:
            rig.wait_for_rig(left())
            d = rig.describe()
        except RigError as e:
            return fail(str(e))
        by_name = {s.name: s for s in d.signals}
        probes = [by_name.get(f"probe.{a}") for a in AXES]
        if not all(s is not None and s.sensitivity > 0 for s in probes):
            return fail(f"the description lacks probe sensitivities: {sorted(by_name)}")
        fail_tick = 2**63 if args.no_fault else round(args.fail_at * d.tick_rate_hz)
        end_tick = round((args.fail_at + args.after) * d.tick_rate_hz)
        ctl = PdController(args, d.tick_rate_hz, [s.sensitivity for s in probes], [s.offset for s in probes],
                           fail_tick)
        plan = "levitating until the run ends" if args.no_fault else f"failing {args.fault} at tick {fail_tick}"
        print(f"rig {d.rig_id}: {d.tick_rate_hz:g} Hz, d = {d.command_delay_ticks}; {plan}", file=sys.stderr, flush=True)
        events, contact = [], {}

        def on_event(e):
            events.append(e.kind)
            if e.kind == "first_contact" and not contact:
                contact.update(tick=e.tick, time_s=e.detail.get("time_s"))
            with ctl.progressed:
                ctl.progressed.notify_all()

        subscriber = rig.on_event(on_event)
        result = {}
        runner = threading.Thread(target=lambda: result.update(ended=ctl.run(rig, args.controller_id, left())))
        runner.start()
        fault_id = failed_at = None
        levitated_contact, touchdown = {}, {}
        try:
            if not args.no_fault:
                if not ctl.wait_tick(fail_tick, left()):
                    return fail(f"tick {fail_tick} did not come within --timeout {args.timeout:g} s (last {ctl.tick})")
                levitated_contact = dict(contact)
                try:
                    fault_id = rig.inject(args.fault)
                except RigError as e:
                    return fail(str(e))
                failed_at = ctl.tick
                with ctl.progressed:
                    ctl.progressed.wait_for(lambda: contact or ctl.tick >= end_tick, left())
                touchdown = dict(contact)
                if args.leave_after_touchdown:
                    ctl.stop()
                else:
                    print("answering until the rig's run ends", file=sys.stderr, flush=True)
            runner.join(left() + 1.0)
            if not result.get("ended"):
                return fail(f"the rig's run did not end within --timeout {args.timeout:g} s")
        finally:
            ctl.stop()
            runner.join(5.0)
            subscriber.undeclare()
        if args.no_fault:
            print(json.dumps({"controller_id": args.controller_id, "last_tick": ctl.tick,
                              "first_contact": contact or None, "events": events}), flush=True)
            return fail(f"the rotor touched down at tick {contact['tick']}") if contact else 0
        summary = {
            "controller_id": args.controller_id,
            "levitated_max_orbit_um": round(ctl.max_orbit_um, 3),
            "fault": args.fault,
            "fault_id": fault_id,
            "failed_at_tick": failed_at,
            "first_contact": touchdown or None,
            "last_tick": ctl.tick,
            "events": events,
        }
        print(json.dumps(summary), flush=True)
        if levitated_contact:
            return fail(f"the rotor touched down before the failure (tick {levitated_contact['tick']})")
        if not touchdown:
            return fail(f"no touchdown within {args.after:g} s of the failure")
    return 0


if __name__ == "__main__":
    sys.exit(main())
