//! What a client of the learner (an actor, `gait status`, `gait eval`) presents: the bearer
//! token, given or read from a file, and the TLS material of an `https://` learner: the CA
//! that signed the learner's certificate and, for a learner that requires client
//! certificates (mutual TLS), the client's own certificate and key.

use std::path::Path;

use anyhow::{Context, bail};
use tonic::transport::{Certificate, ClientTlsConfig, Endpoint, Identity};

/// The TLS material of a client (PEM).
#[derive(Debug, Clone, Default)]
pub struct ClientTls {
    /// The CA that signed the learner's certificate (needed for https: this build carries no
    /// system roots).
    pub ca_certificate: Option<Vec<u8>>,
    /// The client's certificate chain and private key, for a learner that requires client
    /// certificates.
    pub identity: Option<(Vec<u8>, Vec<u8>)>,
}

impl ClientTls {
    /// Reads the files given on a command line: the CA certificate, and the client
    /// certificate and key (both or neither).
    pub fn read(
        ca_certificate: Option<&Path>,
        client_certificate: Option<&Path>,
        client_key: Option<&Path>,
    ) -> anyhow::Result<Self> {
        let read = |what: &str, path: &Path| {
            std::fs::read(path).with_context(|| format!("{what} {}", path.display()))
        };
        let identity = match (client_certificate, client_key) {
            (Some(cert), Some(key)) => {
                Some((read("client certificate", cert)?, read("client key", key)?))
            }
            (None, None) => None,
            _ => bail!("--client-cert and --client-key go together: give both or neither"),
        };
        Ok(Self {
            ca_certificate: ca_certificate
                .map(|path| read("CA certificate", path))
                .transpose()?,
            identity,
        })
    }

    /// `endpoint` (of the learner at `url`) with this TLS: https needs the CA certificate;
    /// TLS material for an http URL is an error, not silently ignored.
    pub fn apply(&self, endpoint: Endpoint, url: &str) -> anyhow::Result<Endpoint> {
        let https = endpoint.uri().scheme_str() == Some("https");
        match (&self.ca_certificate, https) {
            (Some(pem), true) => {
                let mut tls = ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem));
                if let Some((cert, key)) = &self.identity {
                    tls = tls.identity(Identity::from_pem(cert, key));
                }
                endpoint.tls_config(tls).context("TLS configuration")
            }
            (None, true) => bail!(
                "learner URL '{url}' is https: give the CA certificate that signed the \
                 learner's certificate with --ca-cert (this build carries no system roots)"
            ),
            (None, false) if self.identity.is_none() => Ok(endpoint),
            (_, false) => bail!(
                "--ca-cert or --client-cert was given but the learner URL '{url}' is not https"
            ),
        }
    }
}

/// The bearer token: `token` when it is not blank, else the contents of `token_file`, else
/// none; surrounding whitespace trimmed (a Kubernetes Secret made from a file keeps its final
/// newline).
pub fn read_token(
    token: Option<String>,
    token_file: Option<&Path>,
) -> anyhow::Result<Option<String>> {
    if let Some(token) = token.as_deref().map(str::trim).filter(|t| !t.is_empty()) {
        return Ok(Some(token.to_string()));
    }
    let Some(path) = token_file else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the token file {}", path.display()))?;
    let token = text.trim();
    if token.is_empty() {
        bail!("the token file {} is empty", path.display());
    }
    Ok(Some(token.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_come_from_the_value_or_the_file() {
        let dir = std::env::temp_dir().join(format!("gait-credentials-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("token");
        std::fs::write(&file, "  from-file\n").unwrap();
        let token =
            |value: Option<&str>, file: Option<&Path>| read_token(value.map(String::from), file);
        assert_eq!(
            token(Some("given\n"), Some(&file)).unwrap().as_deref(),
            Some("given")
        );
        assert_eq!(
            token(Some(""), Some(&file)).unwrap().as_deref(),
            Some("from-file")
        );
        assert_eq!(token(None, None).unwrap(), None);
        std::fs::write(&file, "\n").unwrap();
        let error = token(None, Some(&file)).unwrap_err().to_string();
        assert!(
            error.contains("empty") && error.contains("token"),
            "{error}"
        );
        let missing = dir.join("missing");
        let error = format!("{:#}", token(None, Some(&missing)).unwrap_err());
        assert!(error.contains("missing"), "{error}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_client_certificate_needs_its_key() {
        let error = ClientTls::read(None, Some(Path::new("c.pem")), None).unwrap_err();
        assert!(error.to_string().contains("--client-key"), "{error}");
    }
}
