//! Token authentication: with a token configured, every call to the `Learner` service must
//! carry `authorization: Bearer <token>` metadata; others end UNAUTHENTICATED with a message
//! that says what was missing. Health and reflection stay open.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use tonic::{Request, Status};

use crate::metrics::Metrics;
use crate::wire::ServiceError;

/// The interceptor of the `Learner` service.
#[derive(Clone)]
pub struct TokenCheck {
    expected: Option<Arc<str>>,
    metrics: Arc<Metrics>,
}

impl TokenCheck {
    /// Checks for `token` (none: every call passes); refusals are counted in `metrics`.
    pub fn new(token: Option<String>, metrics: Arc<Metrics>) -> Self {
        Self {
            expected: token.map(Arc::from),
            metrics,
        }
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
                 <token>` (the token of its config or GAIT_TOKEN)",
            );
        };
        let Ok(value) = value.to_str() else {
            return refuse("`authorization` metadata is not text");
        };
        let Some(token) = value.strip_prefix("Bearer ") else {
            return refuse("`authorization` metadata must read `Bearer <token>`");
        };
        if !constant_time_eq(token.as_bytes(), expected.as_bytes()) {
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

/// Equality of two byte strings in time independent of where they differ.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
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
        let check = TokenCheck::new(Some("s3cret".into()), Arc::clone(&metrics));
        check.check(&request(Some("Bearer s3cret"))).unwrap();
        for bad in [
            None,
            Some("Bearer nope"),
            Some("s3cret"),
            Some("Bearer s3cre"),
        ] {
            let status = check.check(&request(bad)).unwrap_err();
            assert_eq!(status.code(), tonic::Code::Unauthenticated, "{bad:?}");
        }
        assert_eq!(metrics.unauthenticated.load(Ordering::Relaxed), 4);
        TokenCheck::new(None, metrics)
            .check(&request(None))
            .unwrap();
    }
}
