//! Deadlines of the `Learner` service's unary calls, from the call's start (its request read
//! included, so a request trickled in slowly is cut too): `limits.request_timeout_s` for
//! `Register` and `GetStatus`, `limits.evaluation_timeout_s` for `Evaluate` (dropping the call
//! stops its evaluation). The streaming calls have none: the idle-stream timeout and HTTP/2
//! keep-alive watch them.

use std::convert::Infallible;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use tonic::body::Body;
use tonic::codegen::{BoxFuture, Service, http};
use tonic::server::NamedService;

use crate::metrics::Metrics;
use crate::wire::ServiceError;

/// The deadline of each unary call, and its config key.
#[derive(Debug, Clone, Copy)]
pub struct UnaryDeadlines {
    /// `Register` and `GetStatus`.
    pub request: Duration,
    /// `Evaluate`.
    pub evaluation: Duration,
}

impl UnaryDeadlines {
    /// The deadline of the method at `path` and its key; none for a streaming method.
    fn of(&self, path: &str) -> Option<(Duration, &'static str)> {
        let method = path.strip_prefix("/gait.v1.Learner/")?;
        match method {
            "Register" | "GetStatus" => Some((self.request, "limits.request_timeout_s")),
            "Evaluate" => Some((self.evaluation, "limits.evaluation_timeout_s")),
            _ => None,
        }
    }
}

/// A service with the deadlines applied to its unary calls.
#[derive(Clone)]
pub struct WithDeadlines<S> {
    inner: S,
    deadlines: UnaryDeadlines,
    metrics: Arc<Metrics>,
}

impl<S> WithDeadlines<S> {
    /// `inner` with `deadlines`; calls cut are counted in `metrics`.
    pub fn new(inner: S, deadlines: UnaryDeadlines, metrics: Arc<Metrics>) -> Self {
        Self {
            inner,
            deadlines,
            metrics,
        }
    }
}

impl<S> Service<http::Request<Body>> for WithDeadlines<S>
where
    S: Service<http::Request<Body>, Response = http::Response<Body>, Error = Infallible>,
    S::Future: Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = Infallible;
    type Future = BoxFuture<Self::Response, Self::Error>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: http::Request<Body>) -> Self::Future {
        let deadline = self.deadlines.of(request.uri().path());
        let call = self.inner.call(request);
        let metrics = Arc::clone(&self.metrics);
        Box::pin(async move {
            let Some((deadline, key)) = deadline else {
                return call.await;
            };
            match tokio::time::timeout(deadline, call).await {
                Ok(response) => response,
                Err(_) => {
                    metrics.refuse_by_limit(key);
                    let error = ServiceError::Deadline {
                        seconds: deadline.as_secs_f64(),
                        key,
                    };
                    Ok(tonic::Status::from(error).into_http())
                }
            }
        })
    }
}

impl<S: NamedService> NamedService for WithDeadlines<S> {
    const NAME: &'static str = S::NAME;
}
