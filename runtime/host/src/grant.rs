//! What one sandbox is given, and the one way out it has. A [`Grant`] holds
//! the configuration `config.get` answers, the permissions in force (the
//! manifest's, narrowed by the operator) and the HTTP timeouts; the WASI
//! context built from it has no files, no sockets, no arguments and only
//! the granted environment variables. Outgoing HTTP goes through
//! `wasi:http` alone, and [`Egress`], the send hook, refuses any request
//! whose host and port the permissions do not allow (`HttpRequestDenied`)
//! and caps every wait (connect, first byte, each later byte) at the
//! running call's deadline:
//! an epoch deadline cannot interrupt a call that waits in the host.

use std::collections::BTreeMap;
use std::time::Duration;

use wasmtime_wasi_http::{Error as HttpError, RequestOptions, WasiBody, WasiHttpHooks};

use crate::manifest::Permissions;
use crate::plugin::Plugin;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Grant {
    /// What `config.get` answers: the operator's values, and the granted
    /// environment variables that are set.
    pub config: BTreeMap<String, String>,
    /// Environment variables the guest sees through WASI (the granted ones).
    pub env: BTreeMap<String, String>,
    /// The permissions in force.
    pub permissions: Permissions,
}

impl Grant {
    /// Nothing but `config`: no HTTP, no environment.
    pub fn config(config: BTreeMap<String, String>) -> Grant {
        Grant { config, ..Grant::default() }
    }

    /// The plugin's manifest narrowed by the operator's permissions (none:
    /// the manifest's as they are; no manifest: nothing), the granted
    /// variables read from this process's environment, and the operator's
    /// `config`, which a variable of the same name does not override.
    pub fn for_plugin(
        plugin: &Plugin,
        operator: Option<&Permissions>,
        config: BTreeMap<String, String>,
    ) -> Grant {
        let declared = plugin.manifest.as_ref().map(|m| m.permissions.clone()).unwrap_or_default();
        let permissions = match operator {
            Some(operator) => declared.narrow(operator),
            None => declared,
        };
        let env: BTreeMap<String, String> = permissions
            .env
            .iter()
            .filter_map(|name| std::env::var(name).ok().map(|value| (name.clone(), value)))
            .collect();
        let mut all = env.clone();
        all.extend(config);
        Grant { config: all, env, permissions }
    }

    pub(crate) fn wasi(&self) -> wasmtime_wasi::WasiCtx {
        let mut builder = wasmtime_wasi::WasiCtx::builder();
        for (name, value) in &self.env {
            builder.env(name, value);
        }
        // No preopened folders, no arguments, no stdio. Sockets and name
        // lookups are off by default; said here too, in case defaults move.
        builder.allow_tcp(false).allow_udp(false).allow_ip_name_lookup(false);
        // Blocking the calling thread is what a sync host does anyway.
        builder.allow_blocking_current_thread(true);
        builder.build()
    }
}

/// The send hook of `wasi:http`: the allowlist and the host's timeouts.
pub struct Egress {
    pub(crate) permissions: Permissions,
    /// When the running call must end: no wait for a connection, or for
    /// the answer's first byte or any later one, goes past it.
    pub(crate) deadline: std::time::Instant,
    /// The first requests refused, as `METHOD scheme://host:port`, for the
    /// log, and how many there were in all: a guest cannot make the host
    /// hold more than a few lines.
    pub(crate) denied: Vec<String>,
    pub(crate) denied_count: usize,
}

/// The refused requests the log keeps word for word.
const DENIED_KEPT: usize = 16;

/// The longest wait the host allows on one HTTP step, whatever the
/// deadline: a timer far in the future overflows in tokio.
const LONGEST_WAIT: Duration = Duration::from_secs(3600);

impl Egress {
    fn cap(&self, options: Option<RequestOptions>) -> RequestOptions {
        let left = self.deadline.saturating_duration_since(std::time::Instant::now());
        let timeout = left.min(LONGEST_WAIT);
        let capped = |asked: Option<Duration>| Some(asked.map_or(timeout, |d| d.min(timeout)));
        let options = options.unwrap_or_default();
        RequestOptions {
            connect_timeout: capped(options.connect_timeout),
            first_byte_timeout: capped(options.first_byte_timeout),
            between_bytes_timeout: capped(options.between_bytes_timeout),
        }
    }
}

type Sent = Box<dyn Future<Output = Result<(), HttpError>> + Send>;
type Answer = Box<dyn Future<Output = Result<(http::Response<WasiBody>, Sent), HttpError>> + Send>;

impl WasiHttpHooks for Egress {
    fn send_request(
        &mut self,
        request: http::Request<WasiBody>,
        options: Option<RequestOptions>,
        _sent: Sent,
    ) -> Answer {
        let uri = request.uri();
        let tls = uri.scheme() == Some(&http::uri::Scheme::HTTPS);
        let default_port = if tls { 443 } else { 80 };
        let host = uri.host().unwrap_or("").to_string();
        let port = uri.port_u16().unwrap_or(default_port);
        // The connector dials the whole authority: one with user info is
        // refused rather than checked by its host part alone.
        let userinfo = uri.authority().is_some_and(|a| a.as_str().contains('@'));
        if userinfo || !self.permissions.allows_http(&host, port, default_port) {
            self.denied_count += 1;
            if self.denied.len() < DENIED_KEPT {
                let scheme = if tls { "https" } else { "http" };
                let mut line = format!("{} {scheme}://{host}:{port}", request.method());
                line.truncate(300);
                self.denied.push(line);
            }
            return Box::new(async { Err(HttpError::HttpRequestDenied) });
        }
        let options = self.cap(options);
        Box::new(async move {
            use http_body_util::BodyExt;
            let (response, io) = wasmtime_wasi_http::default_send_request(request, Some(options)).await?;
            Ok((response.map(BodyExt::boxed_unsync), Box::new(io) as Sent))
        })
    }
}
