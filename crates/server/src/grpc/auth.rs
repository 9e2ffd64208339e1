//! Optional bearer-token authentication of the RewardService.
//!
//! Configured tokens are kept only as SHA-256 digests; a presented token is hashed and
//! compared with every digest in constant time, so neither timing nor length tells a
//! caller how close a guess was. Each token is its own owner: an episode answers only
//! the token that opened it (to any other it is NOT_FOUND, like an unknown id).
//! Health and reflection stay open, for probes and grpcurl.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use subtle::{ConditionallySelectable, ConstantTimeEq};
use tonic::{Request, Status};

use crate::metrics;

/// `[auth]` of the config file.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AuthSettings {
    /// Accepted bearer tokens; none means no authentication.
    pub tokens: Vec<String>,
    /// A file with more tokens, one per line (blank lines and `#` comments skipped),
    /// e.g. a mounted Kubernetes Secret.
    pub token_file: Option<std::path::PathBuf>,
}

/// The identity of a caller, for episode ownership: 0 without authentication.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Owner(pub u64);

impl Owner {
    /// The owner the auth check put on the request (0 when auth is off).
    pub fn of<T>(request: &Request<T>) -> u64 {
        request
            .extensions()
            .get::<Owner>()
            .map_or(0, |owner| owner.0)
    }
}

/// The tonic interceptor (a tower layer around the RewardService) that checks
/// `authorization: Bearer <token>`.
#[derive(Debug, Clone)]
pub struct BearerAuth {
    digests: Arc<[[u8; 32]]>,
}

#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("auth.token_file {path}: {source}")]
    TokenFile {
        path: String,
        source: std::io::Error,
    },
    #[error("auth: a token is empty")]
    EmptyToken,
}

impl BearerAuth {
    /// The check for `settings`; with no tokens configured every call passes.
    pub fn new(settings: &AuthSettings) -> Result<Self, AuthError> {
        let mut tokens = settings.tokens.clone();
        if let Some(path) = &settings.token_file {
            let text = std::fs::read_to_string(path).map_err(|source| AuthError::TokenFile {
                path: path.display().to_string(),
                source,
            })?;
            tokens.extend(
                text.lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                    .map(str::to_owned),
            );
        }
        if tokens.iter().any(|t| t.trim().is_empty()) {
            return Err(AuthError::EmptyToken);
        }
        let digests: Vec<[u8; 32]> = tokens.iter().map(|t| digest(t.as_bytes())).collect();
        Ok(Self {
            digests: digests.into(),
        })
    }

    /// Whether any token is configured.
    pub fn enabled(&self) -> bool {
        !self.digests.is_empty()
    }

    /// The owner for an `authorization` header value, or UNAUTHENTICATED.
    pub fn check(&self, header: Option<&[u8]>) -> Result<Owner, Status> {
        if !self.enabled() {
            return Ok(Owner(0));
        }
        let Some(token) = header.and_then(bearer_token) else {
            metrics::auth_failure("missing");
            return Err(Status::unauthenticated(
                "missing credentials: send the header `authorization: Bearer <token>`",
            ));
        };
        let presented = digest(token);
        let mut matched = subtle::Choice::from(0);
        let mut owner = [0u8; 8];
        for known in self.digests.iter() {
            let equal = known.ct_eq(&presented);
            matched |= equal;
            for (byte, &k) in owner.iter_mut().zip(known) {
                byte.conditional_assign(&k, equal);
            }
        }
        if bool::from(matched) {
            // Never 0, which stands for "no auth".
            Ok(Owner(u64::from_le_bytes(owner).max(1)))
        } else {
            metrics::auth_failure("invalid");
            Err(Status::unauthenticated("invalid bearer token"))
        }
    }
}

impl tonic::service::Interceptor for BearerAuth {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        let header = request
            .metadata()
            .get("authorization")
            .map(|v| v.as_bytes());
        let owner = self.check(header)?;
        request.extensions_mut().insert(owner);
        Ok(request)
    }
}

fn digest(bytes: &[u8]) -> [u8; 32] {
    Sha256::digest(bytes).into()
}

/// The token of `Bearer <token>` (scheme case-insensitive, as RFC 6750 allows).
fn bearer_token(header: &[u8]) -> Option<&[u8]> {
    let (scheme, rest) = header.split_at_checked(7)?;
    if !scheme.eq_ignore_ascii_case(b"bearer ") {
        return None;
    }
    let token = rest.trim_ascii();
    (!token.is_empty()).then_some(token)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn auth(tokens: &[&str]) -> BearerAuth {
        BearerAuth::new(&AuthSettings {
            tokens: tokens.iter().map(|t| (*t).to_owned()).collect(),
            token_file: None,
        })
        .unwrap()
    }

    #[test]
    fn without_tokens_everyone_is_the_same_owner() {
        let open = auth(&[]);
        assert!(!open.enabled());
        assert_eq!(open.check(None).unwrap(), Owner(0));
        assert_eq!(open.check(Some(b"Bearer anything")).unwrap(), Owner(0));
    }

    #[test]
    fn each_token_is_its_own_owner() {
        let auth = auth(&["alpha", "beta"]);
        let a = auth.check(Some(b"Bearer alpha")).unwrap();
        let b = auth.check(Some(b"bearer  beta ")).unwrap();
        assert_ne!(a, b);
        assert_ne!(a, Owner(0));
        assert_eq!(auth.check(Some(b"BEARER alpha")).unwrap(), a);
    }

    #[test]
    fn missing_malformed_and_wrong_tokens_are_unauthenticated() {
        let auth = auth(&["alpha"]);
        for header in [
            None,
            Some(&b"alpha"[..]),
            Some(b"Basic YWxwaGE="),
            Some(b"Bearer "),
            Some(b"Bearer alph"),
        ] {
            let status = auth.check(header).unwrap_err();
            assert_eq!(status.code(), tonic::Code::Unauthenticated, "{header:?}");
        }
        assert!(
            auth.check(None)
                .unwrap_err()
                .message()
                .contains("authorization: Bearer")
        );
        assert_eq!(
            auth.check(Some(b"Bearer nope")).unwrap_err().message(),
            "invalid bearer token"
        );
    }

    #[test]
    fn tokens_come_from_a_file_too() {
        let path = std::env::temp_dir().join(format!("t2reward-tokens-{}", std::process::id()));
        std::fs::write(&path, "# actors\nfrom-file\n\n").unwrap();
        let auth = BearerAuth::new(&AuthSettings {
            tokens: vec![],
            token_file: Some(path.clone()),
        })
        .unwrap();
        assert!(auth.check(Some(b"Bearer from-file")).is_ok());
        std::fs::remove_file(path).unwrap();
        assert!(
            BearerAuth::new(&AuthSettings {
                tokens: vec![" ".into()],
                token_file: None
            })
            .is_err()
        );
    }
}
