//! Token authentication: with a token configured, every call to the `Learner` service must
//! carry `authorization: Bearer <token>` metadata; others end UNAUTHENTICATED with a message
//! that says what was missing. Health and reflection stay open.
//!
//! The learner keeps only the token's SHA-256 digest ([`TokenDigest`]): it compares the
//! digest of what a call presents with it in constant time (`subtle`), so neither where two
//! tokens differ nor how long the expected one is shows in the time a refusal takes, and the
//! run directory can keep the digest instead of the secret. A learner that listens beyond
//! loopback without a token refuses to start ([`check_exposure`]) unless told that this is
//! intended.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use sha2::{Digest as _, Sha256};
use subtle::ConstantTimeEq as _;
use tonic::{Request, Status};

use crate::metrics::Metrics;
use crate::wire::ServiceError;

/// The SHA-256 digest of a token: what the learner compares and what a run directory keeps.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct TokenDigest([u8; 32]);

impl std::fmt::Debug for TokenDigest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "TokenDigest({})", self.to_hex())
    }
}

impl TokenDigest {
    /// The digest of `token`.
    pub fn of(token: &str) -> Self {
        Self(Sha256::digest(token.as_bytes()).into())
    }

    /// A digest written as 64 hexadecimal digits (`experiment.token_sha256`); `None` when
    /// `text` is not that.
    pub fn from_hex(text: &str) -> Option<Self> {
        let text = text.trim();
        if text.len() != 64 || !text.is_ascii() {
            return None;
        }
        let mut bytes = [0u8; 32];
        for (byte, pair) in bytes.iter_mut().zip(text.as_bytes().chunks(2)) {
            let pair = std::str::from_utf8(pair).ok()?;
            *byte = u8::from_str_radix(pair, 16).ok()?;
        }
        Some(Self(bytes))
    }

    /// 64 lower-case hexadecimal digits.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Whether `token` has this digest, in time independent of both tokens' contents and
    /// lengths (beyond hashing the presented one).
    pub fn matches(&self, token: &str) -> bool {
        bool::from(Self::of(token).0.ct_eq(&self.0))
    }
}

/// Why a learner may not listen where it was told to.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "listening on {address}, beyond loopback, without a token would let anyone on the network \
     upload trajectories and evaluate: set a token (GAIT_TOKEN or GAIT_TOKEN_FILE in the \
     environment, or experiment.token_file / experiment.token_sha256 in the config; `gait \
     token FILE` writes a random one), listen on 127.0.0.1, or, if the network is trusted, set \
     experiment.allow_unauthenticated = true (gait-learner --allow-unauthenticated)"
)]
pub struct ExposureError {
    /// The address refused.
    pub address: SocketAddr,
}

/// Refuses an unauthenticated learner on any address but loopback unless `allow_unauthenticated`
/// (then warns loudly); an unauthenticated learner on loopback is allowed with a warning.
pub fn check_exposure(
    address: SocketAddr,
    authenticated: bool,
    allow_unauthenticated: bool,
) -> Result<(), ExposureError> {
    if authenticated {
        return Ok(());
    }
    if address.ip().is_loopback() {
        // Checked before binding: port 0 is still "a free port".
        let shown = match address.port() {
            0 => format!("{} (a free port)", address.ip()),
            _ => address.to_string(),
        };
        tracing::warn!(
            "no token: calls to {shown} are not authenticated (loopback only: every local user \
             can reach it)"
        );
        return Ok(());
    }
    if !allow_unauthenticated {
        return Err(ExposureError { address });
    }
    tracing::warn!(
        "INSECURE: listening on {address} without a token (allow_unauthenticated): anyone who \
         reaches this address can upload trajectories into the policy and run evaluations"
    );
    Ok(())
}

/// The interceptor of the `Learner` service.
#[derive(Clone)]
pub struct TokenCheck {
    expected: Option<TokenDigest>,
    metrics: Arc<Metrics>,
}

impl TokenCheck {
    /// Checks for the token of `expected` (none: every call passes); refusals are counted in
    /// `metrics`.
    pub fn new(expected: Option<TokenDigest>, metrics: Arc<Metrics>) -> Self {
        Self { expected, metrics }
    }

    fn check(&self, request: &Request<()>) -> Result<(), Status> {
        let Some(expected) = &self.expected else {
            return Ok(());
        };
        let refuse = |message: &'static str| {
            self.metrics.unauthenticated.fetch_add(1, Ordering::Relaxed);
            Err(ServiceError::Unauthenticated(message).into())
        };
        let Some(value) = request.metadata().get("authorization") else {
            return refuse(
                "missing `authorization` metadata: this learner requires `authorization: Bearer \
                 <token>` (its token: GAIT_TOKEN, or --token-file / GAIT_TOKEN_FILE)",
            );
        };
        let Ok(value) = value.to_str() else {
            return refuse("`authorization` metadata is not text");
        };
        let Some(token) = value.strip_prefix("Bearer ") else {
            return refuse("`authorization` metadata must read `Bearer <token>`");
        };
        if !expected.matches(token) {
            return refuse("wrong token in `authorization: Bearer <token>`");
        }
        Ok(())
    }
}

impl tonic::service::Interceptor for TokenCheck {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        self.check(&request).map(|()| request)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(value: Option<&str>) -> Request<()> {
        let mut request = Request::new(());
        if let Some(value) = value {
            request
                .metadata_mut()
                .insert("authorization", value.parse().unwrap());
        }
        request
    }

    #[test]
    fn tokens_are_checked() {
        let metrics = Arc::new(Metrics::new(Vec::new(), 0));
        let check = TokenCheck::new(Some(TokenDigest::of("s3cret")), Arc::clone(&metrics));
        check.check(&request(Some("Bearer s3cret"))).unwrap();
        for bad in [
            None,
            Some("Bearer nope"),
            Some("s3cret"),
            Some("Bearer s3cre"),
            Some("Bearer s3cret-and-more"),
        ] {
            let status = check.check(&request(bad)).unwrap_err();
            assert_eq!(status.code(), tonic::Code::Unauthenticated, "{bad:?}");
        }
        assert_eq!(metrics.unauthenticated.load(Ordering::Relaxed), 5);
        TokenCheck::new(None, metrics)
            .check(&request(None))
            .unwrap();
    }

    #[test]
    fn digests_read_back_from_hex() {
        let digest = TokenDigest::of("s3cret");
        let hex = digest.to_hex();
        assert_eq!(hex.len(), 64);
        assert_eq!(TokenDigest::from_hex(&hex), Some(digest));
        assert_eq!(TokenDigest::from_hex(&hex.to_uppercase()), Some(digest));
        for bad in ["", "abc", &hex[1..], &format!("{}zz", &hex[2..])] {
            assert_eq!(TokenDigest::from_hex(bad), None, "{bad}");
        }
        assert!(digest.matches("s3cret") && !digest.matches("s3cret "));
    }

    #[test]
    fn only_loopback_may_go_without_a_token_unless_allowed() {
        let lan: SocketAddr = "0.0.0.0:50051".parse().unwrap();
        let loopback: SocketAddr = "127.0.0.1:50051".parse().unwrap();
        let v6: SocketAddr = "[::1]:50051".parse().unwrap();
        let error = check_exposure(lan, false, false).unwrap_err().to_string();
        assert!(error.contains("0.0.0.0:50051"), "{error}");
        assert!(error.contains("GAIT_TOKEN") && error.contains("allow_unauthenticated"));
        assert_eq!(check_exposure(lan, false, true), Ok(()));
        assert_eq!(check_exposure(lan, true, false), Ok(()));
        assert_eq!(check_exposure(loopback, false, false), Ok(()));
        assert_eq!(check_exposure(v6, false, false), Ok(()));
    }
}
