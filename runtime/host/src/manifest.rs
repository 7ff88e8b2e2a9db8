//! A plugin's manifest: who it is, which world it implements, and what it
//! may reach. Permissions are an allowlist of HTTP hosts (`host:port`,
//! `host` for the scheme's default port, `*.suffix` for any subdomain) and
//! of environment variables; nothing else (no files, no sockets) is ever
//! granted. An operator's permissions can only narrow a manifest's.

use serde::Deserialize;

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub name: String,
    pub version: String,
    /// `llm-provider` or `world-simulator`.
    pub world: String,
    #[serde(default)]
    pub permissions: Permissions,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Permissions {
    /// Hosts the plugin may send HTTP requests to.
    #[serde(default)]
    pub http: Vec<String>,
    /// Environment variables the plugin may read (through `config.get`).
    #[serde(default)]
    pub env: Vec<String>,
}

impl Manifest {
    pub fn parse(text: &str) -> Result<Manifest, String> {
        let manifest: Manifest = serde_json::from_str(text).map_err(|e| format!("bad manifest: {e}"))?;
        for pattern in &manifest.permissions.http {
            HostPattern::parse(pattern).ok_or_else(|| format!("bad HTTP permission `{pattern}`"))?;
        }
        Ok(manifest)
    }
}

/// One HTTP permission.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostPattern {
    /// Lower case; for `*.suffix`, the suffix without `*.`.
    host: String,
    wildcard: bool,
    /// `None`: the scheme's default port.
    port: Option<u16>,
}

impl HostPattern {
    pub fn parse(text: &str) -> Option<HostPattern> {
        let text = text.trim().to_ascii_lowercase();
        let (host, port) = match text.rsplit_once(':') {
            Some((host, port)) => (host.to_string(), Some(port.parse::<u16>().ok()?)),
            None => (text, None),
        };
        let (host, wildcard) = match host.strip_prefix("*.") {
            Some(suffix) => (suffix.to_string(), true),
            None => (host, false),
        };
        let valid =
            !host.is_empty() && host.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.');
        valid.then_some(HostPattern { host, wildcard, port })
    }

    /// Whether a request to `host` on `port` (already normalised: the
    /// scheme's default filled in) is allowed.
    pub fn allows(&self, host: &str, port: u16, default_port: u16) -> bool {
        let host = host.trim_end_matches('.').to_ascii_lowercase();
        let host_ok = if self.wildcard {
            host.len() > self.host.len() && host.ends_with(&format!(".{}", self.host))
        } else {
            host == self.host
        };
        host_ok && self.port.unwrap_or(default_port) == port
    }

    /// The requests both patterns allow, as one pattern. Ports must agree
    /// exactly: a defaulted port means the scheme's default, which is not
    /// known here, so it never meets an explicit one.
    fn meet(&self, other: &HostPattern) -> Option<HostPattern> {
        if self.port != other.port {
            return None;
        }
        let port = self.port;
        let (host, wildcard) = match (self.wildcard, other.wildcard) {
            (false, false) => (self.host == other.host).then(|| (self.host.clone(), false))?,
            (true, false) => {
                other.host.ends_with(&format!(".{}", self.host)).then(|| (other.host.clone(), false))?
            }
            (false, true) => {
                self.host.ends_with(&format!(".{}", other.host)).then(|| (self.host.clone(), false))?
            }
            (true, true) => {
                if self.host == other.host || self.host.ends_with(&format!(".{}", other.host)) {
                    (self.host.clone(), true)
                } else if other.host.ends_with(&format!(".{}", self.host)) {
                    (other.host.clone(), true)
                } else {
                    return None;
                }
            }
        };
        Some(HostPattern { host, wildcard, port })
    }

    fn text(&self) -> String {
        let host = if self.wildcard { format!("*.{}", self.host) } else { self.host.clone() };
        match self.port {
            Some(port) => format!("{host}:{port}"),
            None => host,
        }
    }
}

impl Permissions {
    /// What both grant: the operator can only take away.
    pub fn narrow(&self, operator: &Permissions) -> Permissions {
        let parse = |list: &[String]| list.iter().filter_map(|p| HostPattern::parse(p)).collect::<Vec<_>>();
        let (mine, theirs) = (parse(&self.http), parse(&operator.http));
        let mut http: Vec<String> = mine
            .iter()
            .flat_map(|m| theirs.iter().filter_map(move |o| m.meet(o)))
            .map(|p| p.text())
            .collect();
        http.sort();
        http.dedup();
        let mut env: Vec<String> = self.env.iter().filter(|v| operator.env.contains(v)).cloned().collect();
        env.sort();
        env.dedup();
        Permissions { http, env }
    }

    /// Whether an HTTP request to `host:port` with the scheme's
    /// `default_port` is allowed.
    pub fn allows_http(&self, host: &str, port: u16, default_port: u16) -> bool {
        self.http.iter().filter_map(|p| HostPattern::parse(p)).any(|p| p.allows(host, port, default_port))
    }

    pub fn allows_env(&self, name: &str) -> bool {
        self.env.iter().any(|v| v == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn permissions(http: &[&str], env: &[&str]) -> Permissions {
        Permissions {
            http: http.iter().map(|s| s.to_string()).collect(),
            env: env.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn patterns_match_hosts_and_normalised_ports() {
        let p = permissions(&["api.openai.com", "*.deepseek.com:8443", "localhost:11434"], &[]);
        assert!(p.allows_http("api.openai.com", 443, 443));
        assert!(p.allows_http("API.OpenAI.com.", 443, 443));
        assert!(!p.allows_http("api.openai.com", 8080, 443));
        assert!(!p.allows_http("evil-api.openai.com", 443, 443));
        assert!(p.allows_http("chat.deepseek.com", 8443, 443));
        assert!(!p.allows_http("deepseek.com", 8443, 443), "a wildcard needs a subdomain");
        assert!(!p.allows_http("chat.deepseek.com.evil.org", 8443, 443));
        assert!(p.allows_http("localhost", 11434, 80));
        assert!(HostPattern::parse("host:99999").is_none());
        assert!(HostPattern::parse("http://x").is_none());
    }

    #[test]
    fn an_operator_can_only_narrow() {
        let manifest = permissions(&["*.openai.com", "localhost:11434"], &["OPENAI_API_KEY", "HOME"]);
        let operator =
            permissions(&["api.openai.com", "*.example.org", "localhost:8080"], &["OPENAI_API_KEY"]);
        let narrowed = manifest.narrow(&operator);
        assert_eq!(narrowed, permissions(&["api.openai.com"], &["OPENAI_API_KEY"]));
        // Widening is impossible: the operator's extra hosts are not granted.
        assert!(!narrowed.allows_http("www.example.org", 443, 443));
        assert_eq!(manifest.narrow(&Permissions::default()), Permissions::default());
        // A default port and an explicit one never meet, in either order.
        let default_port = permissions(&["api.example.com"], &[]);
        let explicit = permissions(&["api.example.com:8080"], &[]);
        assert_eq!(default_port.narrow(&explicit), Permissions::default());
        assert_eq!(explicit.narrow(&default_port), Permissions::default());
        assert_eq!(explicit.narrow(&explicit), explicit);
    }

    #[test]
    fn manifests_are_strict() {
        let good = r#"{"name": "p", "version": "0.1.0", "world": "llm-provider",
                       "permissions": {"http": ["api.openai.com"], "env": ["KEY"]}}"#;
        assert!(Manifest::parse(good).is_ok());
        assert!(
            Manifest::parse(r#"{"name": "p", "version": "0.1.0", "world": "x", "files": ["/"]}"#).is_err()
        );
        assert!(
            Manifest::parse(
                r#"{"name": "p", "version": "0", "world": "x", "permissions": {"http": ["a b"]}}"#
            )
            .is_err()
        );
    }
}
