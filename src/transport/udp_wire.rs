//! The UDP fast link's datagrams: the layout of `proto/flywheel/v1/udp.h`, the one C header an
//! embedded controller builds against, encoded and decoded here without allocating.
//! `tests/udp_wire.rs` holds the two sides together: a C program built from the header decodes
//! what this encodes and encodes what this decodes.

use crate::model::flywheel::amb_axis;
use crate::rig::controller::{Command, Observation};

pub const VERSION: u16 = 1;
pub const SAMPLE_MAGIC: u32 = u32::from_le_bytes(*b"FWHS");
pub const COMMAND_MAGIC: u32 = u32::from_le_bytes(*b"FWHC");
pub const KIND_SAMPLE: u16 = 1;
pub const KIND_COMMAND: u16 = 2;
pub const SAMPLE_BYTES: usize = 176;
pub const COMMAND_BYTES: usize = 88;
/// A once-per-revolution mark fell within the tick.
pub const SAMPLE_KEYPHASOR: u32 = 0x1;
/// Sent again while the rig waits for its answer.
pub const SAMPLE_REPEAT: u32 = 0x2;

/// What is wrong with a datagram, in the order it is checked (the header's `fwh_error`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("{got} bytes, not the {want} of the layout")]
    Length { got: usize, want: usize },
    #[error("not a flywheel-hil datagram of this kind (magic {0:#010x})")]
    Magic(u32),
    #[error("version {0}, not {VERSION}")]
    Version(u16),
    #[error("kind {0} where another was expected")]
    Kind(u16),
    #[error("CRC mismatch")]
    Crc,
}

impl WireError {
    /// The header's error code.
    pub fn code(self) -> i32 {
        match self {
            WireError::Length { .. } => -1,
            WireError::Magic(_) => -2,
            WireError::Version(_) => -3,
            WireError::Kind(_) => -4,
            WireError::Crc => -5,
        }
    }
}

/// FNV-1a, 64 bit, of an id's bytes: how a datagram names its rig and its controller.
pub fn id_hash(id: &str) -> u64 {
    id.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
fn put_f64(b: &mut [u8], at: usize, v: f64) {
    put_u64(b, at, v.to_bits());
}
fn get_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}
fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}
fn get_f64(b: &[u8], at: usize) -> f64 {
    f64::from_bits(get_u64(b, at))
}

fn header(b: &mut [u8], magic: u32, kind: u16) {
    b[0..4].copy_from_slice(&magic.to_le_bytes());
    b[4..6].copy_from_slice(&VERSION.to_le_bytes());
    b[6..8].copy_from_slice(&kind.to_le_bytes());
}

fn seal(b: &mut [u8]) {
    let n = b.len() - 4;
    let crc = crc32fast::hash(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
}

fn check(b: &[u8], want: usize, magic: u32, kind: u16) -> Result<(), WireError> {
    if b.len() != want {
        return Err(WireError::Length { got: b.len(), want });
    }
    if get_u32(b, 0) != magic {
        return Err(WireError::Magic(get_u32(b, 0)));
    }
    if get_u16(b, 4) != VERSION {
        return Err(WireError::Version(get_u16(b, 4)));
    }
    if get_u16(b, 6) != kind {
        return Err(WireError::Kind(get_u16(b, 6)));
    }
    if get_u32(b, want - 4) != crc32fast::hash(&b[..want - 4]) {
        return Err(WireError::Crc);
    }
    Ok(())
}

/// A sample as the datagram carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleDatagram {
    pub rig_hash: u64,
    pub epoch: u64,
    pub flags: u32,
    pub obs: Observation,
}

/// Writes sample `obs` of `epoch` into `b`.
pub fn encode_sample(rig_hash: u64, epoch: u64, obs: &Observation, repeat: bool, b: &mut [u8; SAMPLE_BYTES]) {
    header(b, SAMPLE_MAGIC, KIND_SAMPLE);
    put_u64(b, 8, rig_hash);
    put_u64(b, 16, epoch);
    put_u64(b, 24, obs.tick);
    put_f64(b, 32, obs.time_s);
    let flags = if obs.keyphasor { SAMPLE_KEYPHASOR } else { 0 } | if repeat { SAMPLE_REPEAT } else { 0 };
    b[40..44].copy_from_slice(&flags.to_le_bytes());
    for k in 0..amb_axis::COUNT {
        put_f64(b, 44 + 8 * k, obs.probe_v[k]);
        put_f64(b, 84 + 16 * k, obs.coil_current_a[k][0]);
        put_f64(b, 92 + 16 * k, obs.coil_current_a[k][1]);
    }
    put_f64(b, 164, obs.speed_rev_per_min);
    seal(&mut b[..]);
}

/// Reads a sample datagram.
pub fn decode_sample(b: &[u8]) -> Result<SampleDatagram, WireError> {
    check(b, SAMPLE_BYTES, SAMPLE_MAGIC, KIND_SAMPLE)?;
    let flags = get_u32(b, 40);
    Ok(SampleDatagram {
        rig_hash: get_u64(b, 8),
        epoch: get_u64(b, 16),
        flags,
        obs: Observation {
            tick: get_u64(b, 24),
            time_s: get_f64(b, 32),
            probe_v: std::array::from_fn(|k| get_f64(b, 44 + 8 * k)),
            coil_current_a: std::array::from_fn(|k| [get_f64(b, 84 + 16 * k), get_f64(b, 92 + 16 * k)]),
            speed_rev_per_min: get_f64(b, 164),
            keyphasor: flags & SAMPLE_KEYPHASOR != 0,
        },
    })
}

/// A command as the datagram carries it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandDatagram {
    pub rig_hash: u64,
    pub controller_hash: u64,
    pub epoch: u64,
    pub answers_tick: u64,
    pub command: Command,
    pub flags: u32,
}

/// Writes command `c` into `b`.
pub fn encode_command(c: &CommandDatagram, b: &mut [u8; COMMAND_BYTES]) {
    header(b, COMMAND_MAGIC, KIND_COMMAND);
    put_u64(b, 8, c.rig_hash);
    put_u64(b, 16, c.controller_hash);
    put_u64(b, 24, c.epoch);
    put_u64(b, 32, c.answers_tick);
    for k in 0..amb_axis::COUNT {
        put_f64(b, 40 + 8 * k, c.command.control_current_a[k]);
    }
    b[80..84].copy_from_slice(&c.flags.to_le_bytes());
    seal(&mut b[..]);
}

/// Reads a command datagram (its contents not yet judged: ids, limits and timing are the rig's).
pub fn decode_command(b: &[u8]) -> Result<CommandDatagram, WireError> {
    check(b, COMMAND_BYTES, COMMAND_MAGIC, KIND_COMMAND)?;
    Ok(CommandDatagram {
        rig_hash: get_u64(b, 8),
        controller_hash: get_u64(b, 16),
        epoch: get_u64(b, 24),
        answers_tick: get_u64(b, 32),
        command: Command { control_current_a: std::array::from_fn(|k| get_f64(b, 40 + 8 * k)) },
        flags: get_u32(b, 80),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crc_and_the_hash_are_the_standard_ones() {
        // CRC-32/ISO-HDLC check value and FNV-1a's published test vector.
        assert_eq!(crc32fast::hash(b"123456789"), 0xcbf4_3926);
        assert_eq!(id_hash(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(id_hash("a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn datagrams_round_trip_and_damage_is_named() {
        let obs = Observation {
            tick: 42,
            time_s: 0.0042,
            probe_v: [0.1, -0.2, 0.3, f64::NAN, 0.5],
            coil_current_a: std::array::from_fn(|k| [k as f64, -(k as f64)]),
            speed_rev_per_min: 40_000.0,
            keyphasor: true,
        };
        let mut b = [0u8; SAMPLE_BYTES];
        encode_sample(7, 3, &obs, true, &mut b);
        let d = decode_sample(&b).unwrap();
        assert_eq!((d.rig_hash, d.epoch, d.flags), (7, 3, SAMPLE_KEYPHASOR | SAMPLE_REPEAT));
        assert_eq!(d.obs.tick, 42);
        assert!(d.obs.probe_v[3].is_nan());
        assert_eq!(d.obs.coil_current_a[4], [4.0, -4.0]);
        let c = CommandDatagram {
            rig_hash: 7,
            controller_hash: id_hash("c"),
            epoch: 3,
            answers_tick: 42,
            command: Command { control_current_a: [0.5, -0.5, 0.25, -0.25, -1.066] },
            flags: 0,
        };
        let mut cb = [0u8; COMMAND_BYTES];
        encode_command(&c, &mut cb);
        assert_eq!(decode_command(&cb).unwrap(), c);
        assert_eq!(decode_command(&cb[..87]), Err(WireError::Length { got: 87, want: 88 }));
        assert!(matches!(decode_command(&b), Err(WireError::Length { .. })));
        let mut flipped = cb;
        flipped[50] ^= 0x10;
        assert_eq!(decode_command(&flipped), Err(WireError::Crc));
        let mut version = cb;
        version[4] = 9;
        assert_eq!(decode_command(&version), Err(WireError::Version(9)));
    }
}
