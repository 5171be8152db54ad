//! Calls to a running learner: the connection (http, or https trusting `--ca-cert` and
//! presenting `--client-cert` where the learner asks for one; with the message-size limit of
//! the weight broadcast), the `authorization: Bearer <token>` metadata its `Learner`
//! service checks, and the `x-gait-actor-secret` of a registered actor's streams.

use anyhow::Context;
use gait_actor::credentials::{ClientTls, read_token};
use gait_proto::credential::{ACTOR_SECRET_METADATA, secret_value};
use gait_proto::v1::learner_client::LearnerClient;
use tonic::transport::Channel;

use crate::args::CredentialArgs;

/// A channel to the learner at `url` (http://host:port or https://host:port).
pub async fn connect(url: &str, credentials: &CredentialArgs) -> anyhow::Result<Channel> {
    let tls = ClientTls::read(
        credentials.ca_cert.as_deref(),
        credentials.client_cert.as_deref(),
        credentials.client_key.as_deref(),
    )?;
    let endpoint = Channel::from_shared(url.to_string())
        .with_context(|| format!("learner URL '{url}': expected http://host:port"))?;
    tls.apply(endpoint, url)?
        .connect()
        .await
        .with_context(|| format!("connecting to the learner at {url}"))
}

/// The `Learner` client on `channel`.
pub fn learner(channel: Channel) -> LearnerClient<Channel> {
    LearnerClient::new(channel).max_decoding_message_size(gait_proto::MAX_MESSAGE_BYTES)
}

/// The token of `credentials`: `--token` (or GAIT_TOKEN), else the file of `--token-file`
/// (or GAIT_TOKEN_FILE), else none.
pub fn token(credentials: &CredentialArgs) -> anyhow::Result<Option<String>> {
    read_token(credentials.token.clone(), credentials.token_file.as_deref())
}

/// `message` as a request carrying `token` when there is one.
pub fn authorized<T>(message: T, token: Option<&str>) -> anyhow::Result<tonic::Request<T>> {
    let mut request = tonic::Request::new(message);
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

/// `message` as a call of the registered actor whose secret (from its `ExperimentSpec`) is
/// `secret`, carrying `token` when there is one.
pub fn as_actor<T>(
    message: T,
    token: Option<&str>,
    secret: &str,
) -> anyhow::Result<tonic::Request<T>> {
    let mut request = authorized(message, token)?;
    request
        .metadata_mut()
        .insert(ACTOR_SECRET_METADATA, secret_value(secret)?);
    Ok(request)
}
