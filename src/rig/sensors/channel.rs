//! The channels' identities (probes, coils, thermocouples, the speed channel) and the ChaCha8
//! streams of each channel's nominal and fault noise, whose ids follow from the channel's kind and
//! its index within that kind alone.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Displacement probes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeId {
    TopX,
    TopY,
    BottomX,
    BottomY,
    Axial,
}

impl ProbeId {
    pub const ALL: [ProbeId; 5] =
        [ProbeId::TopX, ProbeId::TopY, ProbeId::BottomX, ProbeId::BottomY, ProbeId::Axial];
    /// Position in [`ProbeId::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        ["probe.top_x", "probe.top_y", "probe.bottom_x", "probe.bottom_y", "probe.axial"][self.index()]
    }
    /// The bearing axis the probe reads, as its serde name and the description's axes say it:
    /// `top_x`, …, `axial`.
    pub fn axis_name(self) -> &'static str {
        crate::model::flywheel::amb_axis::NAMES[self.index()]
    }
}

/// Bearing coils: each radial axis (top/bottom × x/y) and the axial bearing are driven
/// differentially by a coil on the positive and one on the negative side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoilId {
    TopXPos,
    TopXNeg,
    TopYPos,
    TopYNeg,
    BottomXPos,
    BottomXNeg,
    BottomYPos,
    BottomYNeg,
    AxialPos,
    AxialNeg,
}

impl CoilId {
    pub const ALL: [CoilId; 10] = [
        CoilId::TopXPos,
        CoilId::TopXNeg,
        CoilId::TopYPos,
        CoilId::TopYNeg,
        CoilId::BottomXPos,
        CoilId::BottomXNeg,
        CoilId::BottomYPos,
        CoilId::BottomYNeg,
        CoilId::AxialPos,
        CoilId::AxialNeg,
    ];
    /// Position in [`CoilId::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        [
            "coil.top_x_pos",
            "coil.top_x_neg",
            "coil.top_y_pos",
            "coil.top_y_neg",
            "coil.bottom_x_pos",
            "coil.bottom_x_neg",
            "coil.bottom_y_pos",
            "coil.bottom_y_neg",
            "coil.axial_pos",
            "coil.axial_neg",
        ][self.index()]
    }
}

/// Thermocouples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThermocoupleId {
    TopOuterRace,
    BottomOuterRace,
    Housing,
}

impl ThermocoupleId {
    pub const ALL: [ThermocoupleId; 3] =
        [ThermocoupleId::TopOuterRace, ThermocoupleId::BottomOuterRace, ThermocoupleId::Housing];
    /// Position in [`ThermocoupleId::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        ["thermocouple.top_outer_race", "thermocouple.bottom_outer_race", "thermocouple.housing"]
            [self.index()]
    }
}

/// Any channel of the bank.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    Probe(ProbeId),
    Coil(CoilId),
    Thermocouple(ThermocoupleId),
    Speed,
}

impl Channel {
    /// Every channel of the bank, probes first.
    pub const ALL: [Channel; 19] = [
        Channel::Probe(ProbeId::TopX),
        Channel::Probe(ProbeId::TopY),
        Channel::Probe(ProbeId::BottomX),
        Channel::Probe(ProbeId::BottomY),
        Channel::Probe(ProbeId::Axial),
        Channel::Coil(CoilId::TopXPos),
        Channel::Coil(CoilId::TopXNeg),
        Channel::Coil(CoilId::TopYPos),
        Channel::Coil(CoilId::TopYNeg),
        Channel::Coil(CoilId::BottomXPos),
        Channel::Coil(CoilId::BottomXNeg),
        Channel::Coil(CoilId::BottomYPos),
        Channel::Coil(CoilId::BottomYNeg),
        Channel::Coil(CoilId::AxialPos),
        Channel::Coil(CoilId::AxialNeg),
        Channel::Thermocouple(ThermocoupleId::TopOuterRace),
        Channel::Thermocouple(ThermocoupleId::BottomOuterRace),
        Channel::Thermocouple(ThermocoupleId::Housing),
        Channel::Speed,
    ];

    /// Stable name, e.g. `probe.top_x`, `coil.axial_neg`, `thermocouple.housing`, `speed`.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Probe(p) => p.name(),
            Channel::Coil(c) => c.name(),
            Channel::Thermocouple(t) => t.name(),
            Channel::Speed => "speed",
        }
    }

    // Stream ids are built from the sensor kind and the index *within* that kind (never from a
    // position in a global list), so adding a probe, coil or thermocouple at the end of its list,
    // or a new kind, leaves every existing channel's stream untouched.
    fn stream_base(self) -> u64 {
        let (kind, index) = match self {
            Channel::Probe(p) => (1u64, p.index()),
            Channel::Coil(c) => (2, c.index()),
            Channel::Thermocouple(t) => (3, t.index()),
            Channel::Speed => (4, 0),
        };
        (kind << 32) | ((index as u64) << 1)
    }

    /// ChaCha stream id of the channel's nominal noise.
    pub fn noise_stream_id(self) -> u64 {
        self.stream_base()
    }

    /// ChaCha stream id of the channel's fault noise (`ExtraNoise`), kept apart so that injecting
    /// a fault never shifts the nominal stream.
    pub fn fault_stream_id(self) -> u64 {
        self.stream_base() | 1
    }
}

/// The generator of one stream: ChaCha8 keyed by `seed` (expanded by `seed_from_u64`, which
/// rand_core defines portably) on the given stream. Streams of one key are independent.
pub fn stream_rng(seed: u64, stream_id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream_id);
    rng
}
