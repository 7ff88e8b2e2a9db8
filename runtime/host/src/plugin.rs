//! A loaded plugin: its component compiled (or taken from the artifact
//! cache), the world and version it implements, and its manifest.

use std::path::{Path, PathBuf};

use wasmtime::component::Component;

use crate::error::{ErrorKind, PluginError};
use crate::manifest::Manifest;
use crate::version::{World, WorldVersion, identify};
use crate::{Host, artifact};

pub struct Plugin {
    pub name: String,
    pub path: Option<PathBuf>,
    pub component: Component,
    /// The world it implements, when it is one the host knows.
    pub world: Option<WorldVersion>,
    /// Its exported names, for messages.
    pub exports: Vec<String>,
    /// Its imported names.
    pub imports: Vec<String>,
    pub manifest: Option<Manifest>,
    /// Whether the compiled artifact came from the cache.
    pub cached: bool,
}

/// What the first bytes say a file is.
enum Kind {
    Component,
    CoreModule,
    Text,
    NotWasm,
}

fn kind(bytes: &[u8]) -> Kind {
    match bytes {
        [0, b'a', b's', b'm', 1, 0, 0, 0, ..] => Kind::CoreModule,
        [0, b'a', b's', b'm', _, _, 1, 0, ..] => Kind::Component,
        _ if matches!(bytes.iter().find(|b| !b.is_ascii_whitespace()), Some(b'(' | b';')) => Kind::Text,
        _ => Kind::NotWasm,
    }
}

impl Plugin {
    /// Loads `path`, with its manifest `path` + `.json` (`x.wasm.json`)
    /// when there is one.
    pub fn load(host: &Host, path: &Path) -> Result<Plugin, PluginError> {
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("plugin").to_string();
        let bytes =
            std::fs::read(path).map_err(|e| PluginError::new(&stem, ErrorKind::Unreadable(e.to_string())))?;
        let manifest_path = PathBuf::from(format!("{}.json", path.display()));
        let manifest = match std::fs::read_to_string(&manifest_path) {
            Ok(text) => Some(text),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => {
                return Err(PluginError::new(
                    &stem,
                    ErrorKind::Manifest(format!("cannot read its manifest: {e}")),
                ));
            }
        };
        let mut plugin = Plugin::with_manifest(host, &stem, &bytes, manifest.as_deref())?;
        plugin.path = Some(path.to_path_buf());
        Ok(plugin)
    }

    /// A plugin from its bytes and its manifest's text; `stem` names it
    /// when there is no manifest. The manifest's world must be the one the
    /// component implements.
    pub fn with_manifest(
        host: &Host,
        stem: &str,
        bytes: &[u8],
        manifest: Option<&str>,
    ) -> Result<Plugin, PluginError> {
        let manifest = manifest
            .map(|text| Manifest::parse(text).map_err(|e| PluginError::new(stem, ErrorKind::Manifest(e))))
            .transpose()?;
        let name = manifest.as_ref().map_or(stem, |m| m.name.as_str());
        let mut plugin = Plugin::from_bytes(host, name, bytes)?;
        if let (Some(m), Some(found)) = (&manifest, &plugin.world)
            && m.world != found.world.name()
        {
            return Err(PluginError::new(
                name,
                ErrorKind::Manifest(format!(
                    "its manifest says world `{}` but the component implements `{}`",
                    m.world, found.world
                )),
            ));
        }
        plugin.manifest = manifest;
        Ok(plugin)
    }

    /// A plugin from bytes (a component, or its text form).
    pub fn from_bytes(host: &Host, name: &str, bytes: &[u8]) -> Result<Plugin, PluginError> {
        let error = |kind| PluginError::new(name, kind);
        match kind(bytes) {
            Kind::NotWasm => return Err(error(ErrorKind::NotWasm)),
            Kind::CoreModule => return Err(error(ErrorKind::CoreModule)),
            Kind::Component | Kind::Text => {}
        }
        let (component, cached) = artifact::load(host.engine(), host.cache().map(|p| p.as_path()), bytes)
            .map_err(|e| error(ErrorKind::Invalid(format!("{e:#}"))))?;
        let ty = component.component_type();
        let exports: Vec<String> = ty.exports(host.engine()).map(|(n, _)| n.to_string()).collect();
        let imports: Vec<String> = ty.imports(host.engine()).map(|(n, _)| n.to_string()).collect();
        let world = identify(&exports).map_err(|(world, found)| {
            error(ErrorKind::IncompatibleVersion {
                world: world.interface().to_string(),
                found: found.to_string(),
                supported: world.supported().to_string(),
            })
        })?;
        Ok(Plugin {
            name: name.to_string(),
            path: None,
            component,
            world,
            exports,
            imports,
            manifest: None,
            cached,
        })
    }

    /// The world it implements, which must be `expected`.
    pub fn expect(&self, expected: World) -> Result<&WorldVersion, PluginError> {
        match &self.world {
            Some(found) if found.world == expected => Ok(found),
            Some(found) => Err(PluginError::new(
                &self.name,
                ErrorKind::WrongWorld { expected: expected.to_string(), found: found.world.to_string() },
            )),
            None => {
                Err(PluginError::new(&self.name, ErrorKind::UnknownWorld { exports: self.exports.clone() }))
            }
        }
    }
}
