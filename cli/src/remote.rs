//! Calls to a running learner: the connection (with the message-size limit of the weight
//! broadcast) and the `authorization: Bearer <token>` metadata its `Learner` service checks.

use anyhow::Context;
use gait_proto::v1::learner_client::LearnerClient;
use tonic::transport::Channel;

/// A channel to the learner at `url` (http://host:port).
pub async fn connect(url: &str) -> anyhow::Result<Channel> {
    Channel::from_shared(url.to_string())
        .with_context(|| format!("learner URL '{url}': expected http://host:port"))?
        .connect()
        .await
        .with_context(|| format!("connecting to the learner at {url}"))
}

/// The `Learner` client on `channel`.
pub fn learner(channel: Channel) -> LearnerClient<Channel> {
    LearnerClient::new(channel).max_decoding_message_size(gait_proto::MAX_MESSAGE_BYTES)
}

/// `message` as a request carrying `token` (else `GAIT_TOKEN`, else none).
pub fn authorized<T>(message: T, token: Option<&str>) -> anyhow::Result<tonic::Request<T>> {
    let mut request = tonic::Request::new(message);
    let token = token
        .map(str::to_string)
        .or_else(|| std::env::var("GAIT_TOKEN").ok())
        .filter(|t| !t.is_empty());
    if let Some(token) = token {
        request.metadata_mut().insert(
            "authorization",
            format!("Bearer {token}")
                .parse()
                .context("the token is not valid header text")?,
        );
    }
    Ok(request)
}
