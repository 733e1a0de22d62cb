//! The rig's network face: the protobuf contract (`proto/flywheel/v1`), one module that builds
//! every key expression ([`keys`]) and one codec ([`codec`]) between the contract and the rig's
//! types. Call sites never name the wire format. [`node`] is a controller's zenoh session and
//! [`service`] the rig's.

pub mod codec;
#[cfg(feature = "fuzz")]
pub mod fuzz;
pub mod keys;
pub mod node;
pub mod service;
pub mod udp_node;
pub mod udp_wire;

/// The generated contract types.
#[allow(clippy::all)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/flywheel.v1.rs"));
}

/// The contract's serialised `google.protobuf.FileDescriptorSet`, for clients that decode
/// without a copy of the `.proto` files.
pub const FILE_DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/flywheel_v1.fds"));
