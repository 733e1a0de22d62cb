//! The UDP link's C header against the rig's encoder and decoder: a C program built from
//! `proto/flywheel/v1/udp.h` with the machine's `cc` decodes a sample the rig encoded (and names
//! a damaged one as the rig does), and the rig decodes a command the C program encoded. Without
//! a C compiler the test fails with the reason: it never passes by skipping.

use std::path::Path;
use std::process::Command as Process;

use flywheel_hil::rig::controller::Observation;
use flywheel_hil::transport::udp_wire::{self, CommandDatagram, WireError};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Builds a C program from `tests/c/NAME.c` against the header; returns the executable.
fn build_c(name: &str, dir: &Path) -> std::path::PathBuf {
    let exe = dir.join(name);
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Process::new(&cc)
        .args(["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(Path::new(ROOT).join("proto/flywheel/v1"))
        .arg(Path::new(ROOT).join(format!("tests/c/{name}.c")))
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("no C compiler `{cc}` to build the header's test program: {e}"));
    assert!(out.status.success(), "{cc} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    exe
}

#[test]
fn the_c_header_and_the_rig_read_each_other_s_datagrams() {
    let dir = tempfile::tempdir().unwrap();
    let exe = build_c("udp_roundtrip", dir.path());
    let obs = Observation {
        tick: 98_765,
        time_s: 9.8765,
        probe_v: [0.0123, -1.5, 2.25, f64::NAN, -0.000_1],
        coil_current_a: std::array::from_fn(|k| [3.0 + 0.1 * k as f64, 3.0 - 0.1 * k as f64]),
        speed_rev_per_min: 39_999.5,
        keyphasor: true,
    };
    let mut b = [0u8; udp_wire::SAMPLE_BYTES];
    udp_wire::encode_sample(udp_wire::id_hash("udp-rig"), 4, &obs, false, &mut b);
    std::fs::write(dir.path().join("sample.bin"), b).unwrap();
    let mut damaged = b;
    damaged[60] ^= 0x01;
    std::fs::write(dir.path().join("damaged.bin"), damaged).unwrap();
    let cmd_path = dir.path().join("command.bin");
    let out = Process::new(&exe)
        .arg(dir.path().join("sample.bin"))
        .arg(dir.path().join("damaged.bin"))
        .arg(&cmd_path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let field = |name: &str| -> String {
        text.lines()
            .find_map(|l| l.strip_prefix(name).map(|v| v.trim().to_string()))
            .unwrap_or_else(|| panic!("no `{name}` in\n{text}"))
    };
    assert_eq!(field("decode "), "0");
    assert_eq!(field("rig_hash "), udp_wire::id_hash("udp-rig").to_string());
    assert_eq!(field("epoch "), "4");
    assert_eq!(field("tick "), "98765");
    assert_eq!(field("flags "), udp_wire::SAMPLE_KEYPHASOR.to_string());
    assert_eq!(field("sim_time_s ").parse::<f64>().unwrap(), obs.time_s);
    assert_eq!(field("speed ").parse::<f64>().unwrap(), obs.speed_rev_per_min);
    for k in 0..5 {
        let v: f64 = field(&format!("probe {k} ")).parse().unwrap_or(f64::NAN);
        assert!(v == obs.probe_v[k] || (v.is_nan() && obs.probe_v[k].is_nan()), "probe {k}: {v}");
    }
    for k in 0..10 {
        let v: f64 = field(&format!("coil {k} ")).parse().unwrap();
        assert_eq!(v, obs.coil_current_a[k / 2][k % 2], "coil {k}");
    }
    // Damage is named by the same code on both sides.
    assert_eq!(field("damaged ").parse::<i32>().unwrap(), WireError::Crc.code());
    assert_eq!(udp_wire::decode_sample(&damaged), Err(WireError::Crc));
    assert_eq!(field("short ").parse::<i32>().unwrap(), WireError::Length { got: 0, want: 0 }.code());
    assert_eq!(field("crc "), crc32fast_check().to_string());
    assert_eq!(field("hash "), udp_wire::id_hash("c-controller").to_string());
    assert_eq!(field("command "), "0 123456789012");

    // The command the C program encoded, as the rig decodes it.
    let bytes = std::fs::read(&cmd_path).unwrap();
    let c: CommandDatagram = udp_wire::decode_command(&bytes).unwrap();
    assert_eq!(c.rig_hash, udp_wire::id_hash("udp-rig"));
    assert_eq!(c.controller_hash, udp_wire::id_hash("c-controller"));
    assert_eq!((c.epoch, c.answers_tick, c.flags), (5, 123_456_789_012, 0));
    for k in 0..5 {
        assert_eq!(c.command.control_current_a[k], 0.125 * (k + 1) as f64 - 0.5);
    }
    // And the rig encodes that command to the same bytes.
    let mut again = [0u8; udp_wire::COMMAND_BYTES];
    udp_wire::encode_command(&c, &mut again);
    assert_eq!(&again[..], &bytes[..]);
}

/// CRC-32/ISO-HDLC of "123456789", the standard check value.
fn crc32fast_check() -> u32 {
    0xcbf4_3926
}
