//! `gait token FILE`: a shared secret for a learner and its clients. Writes 32 random bytes
//! from the operating system's generator (through `rand`'s thread generator), as 64
//! hexadecimal digits, to a new FILE readable by its owner only, or keeps FILE when it
//! already holds a token, so that a deployment that runs it at every start (docker-compose's
//! `token` service) keeps one token across restarts. The token is never printed.

use std::io::Write as _;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::Path;

use anyhow::{Context, bail};

/// Random bytes of a token.
const TOKEN_BYTES: usize = 32;

/// Runs `gait token FILE`.
pub fn run(file: &Path) -> anyhow::Result<()> {
    match std::fs::read_to_string(file) {
        Ok(text) if !text.trim().is_empty() => {
            println!("gait token: {} already holds a token: kept", file.display());
            return Ok(());
        }
        Ok(_) => bail!(
            "{} exists but is empty: remove it to have a token written",
            file.display()
        ),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("reading {}", file.display())),
    }
    let mut bytes = [0u8; TOKEN_BYTES];
    rand::fill(&mut bytes[..]);
    let token: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let mut out = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(file)
        .with_context(|| format!("creating {}", file.display()))?;
    writeln!(out, "{token}")
        .and_then(|()| out.sync_all())
        .with_context(|| format!("writing {}", file.display()))?;
    println!("gait token: wrote a new token to {}", file.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_is_written_once_private_and_then_kept() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = std::env::temp_dir().join(format!("gait-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("token");
        run(&file).unwrap();
        let first = std::fs::read_to_string(&file).unwrap();
        assert_eq!(first.trim().len(), 2 * TOKEN_BYTES);
        assert!(first.trim().bytes().all(|b| b.is_ascii_hexdigit()));
        let mode = std::fs::metadata(&file).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        run(&file).unwrap();
        assert_eq!(std::fs::read_to_string(&file).unwrap(), first);
        let other = dir.join("other");
        run(&other).unwrap();
        assert_ne!(std::fs::read_to_string(&other).unwrap(), first);
        std::fs::write(&file, "\n").unwrap();
        assert!(run(&file).unwrap_err().to_string().contains("empty"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
