//! The Foxglove bridge, seen from a viewer: a WebSocket client on loopback (the `foxglove.sdk.v1`
//! subprotocol) against a bridge serving a lockstep rig driven by the reference controller, all
//! on zenoh sessions in this process with multicast scouting off. Every wait is bounded; nothing
//! asserts wall-clock timing.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::{Duration, Instant};

use flywheel_hil::config;
use flywheel_hil::rig::controller::ReferenceController;
use flywheel_hil::rig::LoopMode;
use flywheel_hil::transport::codec::Wire;
use flywheel_hil::transport::service::{self, ServiceHandle, ServiceOptions};
use flywheel_hil::transport::{node, pb};
use flywheel_hil::view::bridge::{Bridge, BridgeOptions, CONTROL_SERVICE, FAULT_SERVICE};
use flywheel_hil::view::display;
use flywheel_hil::view::viewer::{self, Got};

struct Net {
    rig: zenoh::Session,
    peer: zenoh::Session,
}

fn net() -> Net {
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rig = node::open(node::loopback_config(std::slice::from_ref(&ep), &[]).unwrap()).unwrap();
    let peer = node::open(node::loopback_config(&[], &[ep]).unwrap()).unwrap();
    Net { rig, peer }
}

/// A lockstep rig of `ticks` ticks with the reference controller on the peer session.
fn rig(n: &Net, id: &str, ticks: Option<u64>) -> (ServiceHandle, node::ControllerGuard) {
    let (p, cfg) = config::load_rig(None, &[]).unwrap();
    let p = config::with_case(&p, "I-3", &[]).unwrap();
    let ctl = node::serve_controller(
        &n.peer,
        id,
        "reference",
        ReferenceController::new(cfg.controller.clone(), cfg.tick_rate_hz),
    )
    .unwrap();
    let mut o = ServiceOptions::new(id, LoopMode::Lockstep, cfg.tick_rate_hz);
    o.ticks = ticks;
    o.lockstep_timeout = Duration::from_secs(2);
    o.arm_timeout = Duration::from_secs(10);
    (service::start(p, cfg, &n.rig, o).unwrap(), ctl)
}

fn bridge(n: &Net, id: &str, f: impl FnOnce(&mut BridgeOptions)) -> Bridge {
    let mut o = BridgeOptions { rig_id: id.into(), port: 0, ..Default::default() };
    f(&mut o);
    Bridge::start(&n.peer, o).unwrap()
}

/// A viewer of the bridge, with each channel's message type built from its advertised schema
/// (not from the crate's generated types): what Foxglove does.
struct Viewer {
    v: viewer::Viewer,
    desc: HashMap<String, prost_reflect::MessageDescriptor>,
}

impl Viewer {
    fn connect(port: u16) -> Self {
        let v = viewer::Viewer::connect(
            "127.0.0.1",
            port,
            display::all_topics().len(),
            2,
            Duration::from_secs(20),
        )
        .unwrap();
        let mut desc = HashMap::new();
        for c in &v.channels {
            let pool = prost_reflect::DescriptorPool::decode(c.schema.as_slice())
                .unwrap_or_else(|e| panic!("{}: not a FileDescriptorSet: {e}", c.topic));
            let d = pool
                .get_message_by_name(&c.schema_name)
                .unwrap_or_else(|| panic!("{}: the schema lacks {}", c.topic, c.schema_name));
            desc.insert(c.topic.clone(), d);
        }
        Viewer { v, desc }
    }

    fn subscribe(&mut self, topics: &[&str]) {
        self.v.subscribe(topics).unwrap();
    }

    fn next(&mut self) -> Option<Got> {
        self.v.next_message().unwrap()
    }

    fn call(&mut self, service: &str, encoding: &str, payload: &[u8]) -> Result<(String, Vec<u8>), String> {
        self.v.call(service, encoding, payload, Duration::from_secs(20)).unwrap()
    }

    fn decode(&self, topic: &str, data: &[u8]) -> prost_reflect::DynamicMessage {
        prost_reflect::DynamicMessage::decode(self.desc[topic].clone(), data)
            .expect("the message decodes with its schema")
    }
}

#[test]
fn a_viewer_sees_the_channels_with_their_schemas_and_decodes_live_probes() {
    let n = net();
    let b = bridge(&n, "fg-rig", |_| {});
    let mut v = Viewer::connect(b.port());
    assert_eq!(v.v.info.get("rig_id").map(String::as_str), Some("fg-rig"));
    assert_eq!(v.v.info.get("fault_injection").map(String::as_str), Some("refused"));

    let advertised: BTreeMap<String, String> =
        v.v.channels.iter().map(|c| (c.topic.clone(), c.schema_name.clone())).collect();
    let expected: BTreeMap<String, String> =
        display::all_topics().into_iter().map(|(t, s)| (t, s.to_string())).collect();
    assert_eq!(advertised, expected, "every display topic, each with its message type");
    for c in &v.v.channels {
        assert_eq!(c.encoding, "protobuf", "{}", c.topic);
        assert_eq!(v.desc[&c.topic].full_name(), c.schema_name, "{}", c.topic);
    }

    v.subscribe(&["/flywheel/sample/fast", "/flywheel/display/orbit_bottom"]);
    let (_h, _c) = rig(&n, "fg-rig", None);
    let (mut fast, mut orbits) = (0, 0);
    let start = Instant::now();
    while (fast < 20 || orbits < 5) && start.elapsed() < Duration::from_secs(60) {
        let Some(Got::Data { topic, data }) = v.next() else { continue };
        let msg = v.decode(&topic, &data);
        if topic == "/flywheel/sample/fast" {
            let probes = msg.get_field_by_name("probe_v").unwrap();
            let probes = probes.as_list().unwrap();
            assert_eq!(probes.len(), 5, "five probes");
            // Levitated: at 7870 V/m the radial probes read well under 0.5 V (the rotor within
            // ≈ 64 µm of the centre; the catcher clearance is 254 µm), and not a constant zero.
            let radial: Vec<f64> = probes.iter().take(4).map(|p| p.as_f64().unwrap()).collect();
            assert!(radial.iter().all(|v| v.abs() < 0.5), "{radial:?}");
            assert!(radial.iter().any(|v| *v != 0.0), "{radial:?}");
            let header = msg.get_field_by_name("header").unwrap();
            let rig_id = header.as_message().unwrap().get_field_by_name("rig_id").unwrap();
            assert_eq!(rig_id.as_str(), Some("fg-rig"));
            fast += 1;
        } else {
            let ratio = msg.get_field_by_name("eccentricity_ratio").unwrap().as_f64().unwrap();
            let clearance = msg.get_field_by_name("clearance_um").unwrap().as_f64().unwrap();
            assert!(ratio < 0.5, "levitated near the centre: e = {ratio}");
            assert!((clearance - 254.0).abs() < 30.0, "catcher clearance {clearance} µm");
            let x = msg.get_field_by_name("plot_x_um").unwrap();
            assert_eq!(
                msg.get_field_by_name("circle_points").unwrap().as_u32(),
                Some(display::CIRCLE_POINTS as u32)
            );
            assert!(x.as_list().unwrap().len() > display::CIRCLE_POINTS, "circle and trail");
            orbits += 1;
        }
    }
    assert!(fast >= 20 && orbits >= 5, "live probe and orbit messages: {fast}, {orbits}");
}

const FAST: &str = "/flywheel/sample/fast";

/// Ticks of the fast-sample messages a viewer receives until the rig has run `ticks` ticks.
fn fast_ticks(v: &mut Viewer, last_tick: u64) -> Vec<u64> {
    let mut ticks = Vec::new();
    let start = Instant::now();
    while ticks.last().is_none_or(|&t| t + 200 < last_tick) && start.elapsed() < Duration::from_secs(120) {
        if let Some(Got::Data { topic, data }) = v.next() {
            if topic == FAST {
                let m = v.decode(&topic, &data);
                let h = m.get_field_by_name("header").unwrap();
                ticks.push(h.as_message().unwrap().get_field_by_name("tick").unwrap().as_u64().unwrap());
            }
        }
    }
    ticks
}

/// The bridge's report once it has taken `ticks` fast samples (it refreshes every 200 ms), or
/// after 20 s.
fn settled(b: &Bridge, ticks: u64) -> flywheel_hil::view::bridge::BridgeReport {
    let start = Instant::now();
    loop {
        let r = b.report();
        if r.received.get("sample/fast").copied().unwrap_or(0) >= ticks
            || start.elapsed() > Duration::from_secs(20)
        {
            return r;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn the_display_rate_holds_in_simulated_time() {
    let n = net();
    let b = bridge(&n, "fg-rate", |o| o.display_rate_hz = 200.0);
    let mut v = Viewer::connect(b.port());
    v.subscribe(&["/flywheel/sample/fast"]);
    // 10 kHz ticks shown at 200 Hz: one message in every 50 ticks, the first of each 5 ms.
    let (h, _c) = rig(&n, "fg-rate", Some(8000));
    let ticks = fast_ticks(&mut v, 8000);
    h.join().unwrap();
    let r = settled(&b, 8000);
    assert!(ticks.len() > 100, "{} messages", ticks.len());
    // Ticks count from 1, so the first cell holds ticks 1–49; every later one 50.
    let gaps: BTreeSet<u64> = ticks.windows(2).skip(1).map(|w| w[1] - w[0]).collect();
    assert_eq!(gaps, BTreeSet::from([50]), "every gap is 50 ticks: {:?}", &ticks[..10]);
    // A lockstep rig may send a tick's sample again when its command is late.
    assert!(r.received["sample/fast"] >= 8000, "the bridge saw every tick: {r:?}");
    let shown = r.published["/flywheel/sample/fast"];
    assert!((159..=161).contains(&shown), "0.8 s at 200 Hz: {shown}");
}

#[test]
fn a_viewer_that_never_reads_does_not_stall_the_bridge_or_the_other_viewer() {
    let n = net();
    // No decimation: every tick's sample goes out, megabytes a second, so the stalled viewer's
    // socket and queue fill within the run.
    let b = bridge(&n, "fg-stall", |o| {
        o.display_rate_hz = 10_000.0;
        o.backlog = 4096;
    });
    let mut stalled = Viewer::connect(b.port());
    let topics: Vec<String> = display::all_topics().into_iter().map(|(t, _)| t).collect();
    let topics: Vec<&str> = topics.iter().map(String::as_str).collect();
    stalled.subscribe(&topics);
    let mut reader = Viewer::connect(b.port());
    reader.subscribe(&topics);
    let total = 20_000;
    let (h, _c) = rig(&n, "fg-stall", Some(total));
    let ticks = fast_ticks(&mut reader, total);
    h.join().unwrap();
    let r = settled(&b, total);
    assert!(r.received["sample/fast"] >= total, "the bridge's subscriber kept up: {r:?}");
    assert_eq!(r.dropped, 0, "nothing dropped inside the bridge");
    // Every sample once, sample 0 (the one the rig arms on) too: a sample sent again falls in its
    // tick's cell and is not shown twice.
    assert_eq!(r.published["/flywheel/sample/fast"], total + 1, "every sample logged");
    assert!(
        ticks.len() as u64 >= total * 95 / 100,
        "the reading viewer got {} of {total} samples while the other stalled",
        ticks.len()
    );
    assert!(*ticks.last().unwrap() + 200 >= total, "…up to the end of the run");
    // The stalled viewer now reads what is left for it: its queue dropped what it could not hold.
    let mut got = 0u64;
    let start = Instant::now();
    let mut quiet = 0;
    while quiet < 10 && start.elapsed() < Duration::from_secs(60) {
        match stalled.next() {
            Some(Got::Data { topic, .. }) if topic == FAST => {
                got += 1;
                quiet = 0
            }
            Some(_) => quiet = 0,
            None => quiet += 1,
        }
    }
    eprintln!("stall: reader {} of {total}, stalled {got}", ticks.len());
    assert!(got < total * 9 / 10, "the stalled viewer lost samples ({got} of {total}), nobody waited for it");
}

#[test]
fn fault_injection_through_the_bridge_needs_allow_inject_and_returns_the_rigs_acknowledgement() {
    let n = net();
    let refusing = bridge(&n, "fg-inject", |_| {});
    let allowing = bridge(&n, "fg-inject", |o| o.allow_inject = true);
    let mut no = Viewer::connect(refusing.port());
    let mut yes = Viewer::connect(allowing.port());
    assert_eq!(yes.v.info.get("fault_injection").map(String::as_str), Some("allowed"));
    let (_h, _c) = rig(&n, "fg-inject", None);

    let inject = br#"{"inject": "mb:top:trip", "at_s": 1000.0}"#;
    let e = no.call(FAULT_SERVICE, "json", inject).unwrap_err();
    assert!(e.contains("refused") && e.contains("--allow-inject"), "{e}");
    let e = no.call(CONTROL_SERVICE, "json", br#"{"pause": true}"#).unwrap_err();
    assert!(e.contains("--allow-inject"), "{e}");

    let (enc, body) = yes.call(FAULT_SERVICE, "json", inject).unwrap();
    assert_eq!(enc, "json");
    let reply: serde_json::Value = serde_json::from_slice(&body).unwrap();
    let id = reply["acknowledged_id"].as_u64().unwrap();
    assert!(id > 0, "{reply}");
    assert_eq!(reply["error"], "");

    // Listing is read-only, so the refusing bridge may: the fault is on the rig.
    let (_, body) = no.call(FAULT_SERVICE, "json", br#"{"list": true}"#).unwrap();
    let list: serde_json::Value = serde_json::from_slice(&body).unwrap();
    let ids: Vec<u64> =
        list["faults"].as_array().unwrap().iter().map(|f| f["id"].as_u64().unwrap()).collect();
    assert!(ids.contains(&id), "{list}");

    // Protobuf in, protobuf out.
    let req = pb::FaultRequest { action: Some(pb::fault_request::Action::Clear(id as u32)) };
    let (enc, body) = yes.call(FAULT_SERVICE, "protobuf", &req.to_wire()).unwrap();
    assert_eq!(enc, "protobuf");
    let reply = pb::FaultReply::from_wire(body.as_slice()).unwrap();
    assert!(reply.error.is_empty(), "{}", reply.error);
    assert!(reply.faults.iter().all(|f| f.id != id as u32 || f.state == "cleared"), "{:?}", reply.faults);

    // Rig control reaches the rig too.
    let (_, body) = yes.call(CONTROL_SERVICE, "json", br#"{"pause": true}"#).unwrap();
    let c: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(c["paused"], true, "{c}");
    let (_, body) = no.call(CONTROL_SERVICE, "json", br#"{"query": true}"#).unwrap();
    let c: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(c["paused"], true, "the query sees the pause: {c}");

    // Bad requests are named, and nothing reaches the rig.
    for (body, what) in [
        (&br#"{"inject": "mb:nowhere:trip"}"#[..], "mb"),
        (br#"{"explode": true}"#, "explode"),
        (b"not json", "JSON"),
    ] {
        let e = yes.call(FAULT_SERVICE, "json", body).unwrap_err();
        assert!(e.contains(what), "{e}");
    }
    let e = yes.call(FAULT_SERVICE, "cbor", b"x").unwrap_err();
    assert!(e.to_lowercase().contains("encoding"), "{e}");
    let r = allowing.report();
    assert_eq!(r.requests_forwarded, 3, "{r:?}");
}

/// Topics a layout names: each panel's topic settings and every message path's topic
/// (`/topic.field…`); service names go to `services`.
fn layout_topics(v: &serde_json::Value, out: &mut BTreeSet<String>, services: &mut BTreeSet<String>) {
    match v {
        serde_json::Value::String(s) if s.starts_with('/') => {
            let topic = s.split(['.', '{', '[']).next().unwrap();
            out.insert(topic.to_string());
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| layout_topics(x, out, services)),
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("serviceName", serde_json::Value::String(s)) => {
                        services.insert(s.clone());
                    }
                    _ => layout_topics(x, out, services),
                }
            }
        }
        _ => {}
    }
}

#[test]
fn the_layout_parses_and_names_only_advertised_topics() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tools/foxglove/flywheel-hil.json");
    let layout: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let panels = layout["configById"].as_object().expect("configById");
    assert!(panels.len() >= 6, "{} panels", panels.len());
    let (mut named, mut services) = (BTreeSet::new(), BTreeSet::new());
    layout_topics(&layout["configById"], &mut named, &mut services);
    let offered = BTreeSet::from([FAULT_SERVICE.to_string(), CONTROL_SERVICE.to_string()]);
    assert!(
        services.is_subset(&offered),
        "the layout calls services the bridge does not offer: {services:?}"
    );
    let advertised: BTreeSet<String> = display::all_topics().into_iter().map(|(t, _)| t).collect();
    let unknown: Vec<&String> = named.difference(&advertised).collect();
    assert!(unknown.is_empty(), "the layout names topics the bridge does not advertise: {unknown:?}");
    for t in ["/flywheel/display/orbit_top", "/flywheel/display/orbit_bottom", "/flywheel/display/events"] {
        assert!(named.contains(t), "the layout shows {t}");
    }
    // Every panel in the tree has a config, and every config a panel.
    let mut ids = BTreeSet::new();
    fn leaves(v: &serde_json::Value, ids: &mut BTreeSet<String>) {
        match v {
            serde_json::Value::String(s) => {
                ids.insert(s.clone());
            }
            serde_json::Value::Object(m) => {
                for k in ["first", "second"] {
                    if let Some(x) = m.get(k) {
                        leaves(x, ids);
                    }
                }
            }
            _ => {}
        }
    }
    leaves(&layout["layout"], &mut ids);
    let configs: BTreeSet<String> = panels.keys().cloned().collect();
    assert_eq!(ids, configs, "the layout tree and the panel configs agree");
}
