//! An actor's credential on the wire: the secret `Register` hands out
//! (`ExperimentSpec.actor_secret`), which the actor's `WatchPolicy` and `StreamTrajectories`
//! calls carry as metadata, and the mark on a refusal that asks the actor to register again
//! (its registration is unknown: never made, expired, or made before a learner restart).

use tonic::metadata::{AsciiMetadataValue, MetadataMap};

/// The metadata key of the actor's secret.
pub const ACTOR_SECRET_METADATA: &str = "x-gait-actor-secret";

/// The metadata key that marks a refusal of an unknown registration (value `1`).
pub const REGISTER_AGAIN_METADATA: &str = "x-gait-register-again";

/// Hex digits of a secret (256 bits).
pub const SECRET_HEX_DIGITS: usize = 64;

/// A secret that cannot be sent as metadata.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "ExperimentSpec.actor_secret: expected {SECRET_HEX_DIGITS} hex digits, got {got} characters \
     that are not"
)]
pub struct InvalidSecret {
    /// Characters of the secret received.
    pub got: usize,
}

/// The metadata value of `secret`, checked to be [`SECRET_HEX_DIGITS`] hex digits.
pub fn secret_value(secret: &str) -> Result<AsciiMetadataValue, InvalidSecret> {
    let invalid = InvalidSecret {
        got: secret.chars().count(),
    };
    if secret.len() != SECRET_HEX_DIGITS || !secret.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(invalid);
    }
    AsciiMetadataValue::try_from(secret).map_err(|_| invalid)
}

/// The secret a call presents, when it carries one as text.
pub fn presented_secret(metadata: &MetadataMap) -> Option<&str> {
    metadata.get(ACTOR_SECRET_METADATA)?.to_str().ok()
}

/// `status` marked as asking the actor to register again.
pub fn register_again(mut status: tonic::Status) -> tonic::Status {
    status.metadata_mut().insert(
        REGISTER_AGAIN_METADATA,
        AsciiMetadataValue::from_static("1"),
    );
    status
}

/// Whether `status` asks the actor to register again.
pub fn asks_to_register_again(status: &tonic::Status) -> bool {
    status.metadata().contains_key(REGISTER_AGAIN_METADATA)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secrets_are_sixty_four_hex_digits() {
        let secret = "0123456789abcdef".repeat(4);
        let mut metadata = MetadataMap::new();
        metadata.insert(ACTOR_SECRET_METADATA, secret_value(&secret).unwrap());
        assert_eq!(presented_secret(&metadata), Some(secret.as_str()));
        for bad in ["", "abc", &"g".repeat(64), &"a".repeat(65)] {
            let error = secret_value(bad).unwrap_err();
            assert!(error.to_string().contains("64 hex digits"), "{error}");
        }
        assert_eq!(presented_secret(&MetadataMap::new()), None);
    }

    #[test]
    fn a_register_again_refusal_is_marked() {
        let status = tonic::Status::failed_precondition("unknown actor");
        assert!(!asks_to_register_again(&status));
        assert!(asks_to_register_again(&register_again(status)));
    }
}
