//! What one sandbox is given, and the one way out it has. A [`Grant`] holds
//! the configuration `config.get` answers, the permissions in force (the
//! manifest's, narrowed by the operator) and the HTTP timeouts; the WASI
//! context built from it has no files, no sockets, no arguments and only
//! the granted environment variables. Outgoing HTTP goes through
//! `wasi:http` alone, and [`Egress`], the send hook, refuses any request
//! whose host and port the permissions do not allow (`HttpRequestDenied`)
//! and caps the guest's connect and first-byte timeouts by the host's:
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
        // No preopened folders and no socket addresses: the builder grants
        // neither unless asked. Blocking the calling thread is what a sync
        // host does anyway.
        builder.allow_blocking_current_thread(true);
        builder.build()
    }
}

/// The send hook of `wasi:http`: the allowlist and the host's timeouts.
pub struct Egress {
    pub(crate) permissions: Permissions,
    /// The longest wait for a connection, and for the answer's first byte
    /// and each later one.
    pub(crate) timeout: Duration,
    /// Requests refused, as `METHOD scheme://host:port`, for the log.
    pub(crate) denied: Vec<String>,
}

impl Egress {
    fn cap(&self, options: Option<RequestOptions>) -> RequestOptions {
        let capped = |asked: Option<Duration>| Some(asked.map_or(self.timeout, |d| d.min(self.timeout)));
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
        if !self.permissions.allows_http(&host, port, default_port) {
            let scheme = if tls { "https" } else { "http" };
            self.denied.push(format!("{} {scheme}://{host}:{port}", request.method()));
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
