//! The gait-rl gRPC protocol, package `gait.v1` (`proto/gait.proto`): registration with the
//! experiment spec, the policy-weights stream, trajectory upload, evaluation and status; and
//! the one owner of each wire layout: [`chunk`] (a trajectory chunk), [`credential`] (an actor's
//! secret in metadata), [`policy_file`] (the published policy in a checkpoint) and [`manifest`]
//! (a checkpoint's file sizes and checksums).

pub mod chunk;
pub mod credential;
pub mod manifest;
pub mod policy_file;

/// The messages and services of `gait.v1`.
#[allow(missing_docs, clippy::all, clippy::too_many_lines)] // generated code
pub mod v1 {
    tonic::include_proto!("gait.v1");

    /// Encoded file descriptor set of `gait.v1`, for the reflection service.
    pub const FILE_DESCRIPTOR_SET: &[u8] =
        tonic::include_file_descriptor_set!("gait_v1_descriptor");
}

/// Protocol version spoken by this build (`RegisterRequest.protocol_version`). Version 2: the
/// actor's streams carry the secret of its registration ([`credential`]).
pub const PROTOCOL_VERSION: u32 = 2;

/// Largest message a client sends or accepts, bytes, and the learner's bound on what it sends
/// (evaluation responses; a larger network's PolicyUpdate raises it): a PolicyUpdate of the
/// largest network the study tried (1024 × 512 hidden, 133 observations, 14 actions ≈ 0.68 M
/// f32 ≈ 2.7 MB) fits with ample room. What the learner accepts is bounded by the experiment's
/// largest legal chunk instead ([`chunk::ChunkLayout::max_encoded_len`]).
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;
