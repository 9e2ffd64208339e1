//! Secrets kept out of what a client or a log sees: the VLM URL's user and password and
//! the credentials sent with a request are cut from every error message about it, and
//! so from any upstream text the message relays (an echoing upstream repeats them).

use reqwest::header::HeaderMap;

/// What replaces a secret.
const REDACTED: &str = "[redacted]";

/// Headers whose values are credentials.
const CREDENTIAL_HEADERS: [&str; 3] = ["authorization", "x-api-key", "api-key"];

/// The secrets of one request, to cut from the messages about it.
#[derive(Debug, Default)]
pub(crate) struct Secrets(Vec<String>);

impl Secrets {
    /// The userinfo of `url` and the credential headers' values, the bare token of a
    /// `Bearer` value included.
    pub(crate) fn of(url: &str, headers: &HeaderMap) -> Self {
        let mut secrets = Vec::new();
        if let Ok(parsed) = reqwest::Url::parse(url) {
            let (user, password) = (parsed.username(), parsed.password());
            if let Some(password) = password {
                secrets.push(password.to_owned());
            }
            if !user.is_empty() {
                secrets.push(user.to_owned());
            }
            if !user.is_empty() || password.is_some() {
                // reqwest turns the userinfo into a Basic Authorization header.
                use base64::Engine as _;
                let pair = format!("{user}:{}", password.unwrap_or(""));
                secrets.push(base64::engine::general_purpose::STANDARD.encode(pair));
            }
        }
        for name in CREDENTIAL_HEADERS {
            for value in headers.get_all(name) {
                let Ok(value) = value.to_str() else { continue };
                secrets.push(value.to_owned());
                if let Some(token) = value.strip_prefix("Bearer ") {
                    secrets.push(token.to_owned());
                }
            }
        }
        // Longest first, so a token is not half-replaced by a shorter secret inside it.
        secrets.retain(|s| s.len() >= 4);
        secrets.sort_by_key(|s| std::cmp::Reverse(s.len()));
        Self(secrets)
    }

    /// `text` with every secret replaced.
    pub(crate) fn redact(&self, text: &str) -> String {
        let mut text = text.to_owned();
        for secret in &self.0 {
            if text.contains(secret.as_str()) {
                text = text.replace(secret.as_str(), REDACTED);
            }
        }
        text
    }
}

/// `url` without its user and password, as messages show it.
pub(crate) fn display_url(url: &str) -> String {
    match reqwest::Url::parse(url) {
        Ok(mut parsed) if !parsed.username().is_empty() || parsed.password().is_some() => {
            // Only "cannot be a base" URLs refuse these, and those carry no userinfo.
            let _ = parsed.set_username("");
            let _ = parsed.set_password(None);
            parsed.to_string()
        }
        _ => url.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn userinfo_and_credentials_are_cut() {
        let mut headers = HeaderMap::new();
        headers.insert("authorization", "Bearer sk-live-1234".parse().unwrap());
        let url = "https://alice:hunter2@vlm.example/v1/chat/completions";
        let secrets = Secrets::of(url, &headers);
        let echoed = "bad request: Authorization: Bearer sk-live-1234 from alice:hunter2, \
                      Basic YWxpY2U6aHVudGVyMg==";
        let redacted = secrets.redact(echoed);
        assert!(!redacted.contains("YWxpY2U6aHVudGVyMg"), "{redacted}");
        assert!(!redacted.contains("sk-live-1234"), "{redacted}");
        assert!(!redacted.contains("hunter2"), "{redacted}");
        assert!(!redacted.contains("alice"), "{redacted}");
        assert_eq!(display_url(url), "https://vlm.example/v1/chat/completions");
        assert_eq!(
            display_url("http://127.0.0.1:9/v1"),
            "http://127.0.0.1:9/v1"
        );
    }
}
