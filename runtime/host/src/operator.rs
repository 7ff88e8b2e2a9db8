//! The operator's say over plugins: per plugin name, the permissions they
//! allow (which can only narrow the manifest's, see
//! [`Permissions::narrow`]) and the values `config.get` answers (a base
//! URL, a model). Read from `$DEXTER_PLUGINS_CONFIG`, else
//! `$XDG_CONFIG_HOME/dexter/plugins.json`, else
//! `~/.config/dexter/plugins.json`; without a file every plugin gets its
//! manifest's permissions and no configuration.
//!
//! ```json
//! {"plugins": {"openai-compatible": {
//!     "permissions": {"http": ["api.deepseek.com"], "env": ["DEEPSEEK_API_KEY"]},
//!     "config": {"base_url": "https://api.deepseek.com/v1", "model": "deepseek-chat",
//!                "api_key_env": "DEEPSEEK_API_KEY"}}}}
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::grant::Grant;
use crate::manifest::{HostPattern, Permissions};
use crate::plugin::Plugin;

#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    #[serde(default)]
    pub plugins: BTreeMap<String, PluginSettings>,
}

#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginSettings {
    /// What the operator allows; `None` leaves the manifest's as they are.
    #[serde(default)]
    pub permissions: Option<Permissions>,
    #[serde(default)]
    pub config: BTreeMap<String, String>,
}

impl OperatorConfig {
    /// Where the operator's file is looked for.
    pub fn default_path() -> Option<PathBuf> {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
        var("DEXTER_PLUGINS_CONFIG")
            .or_else(|| var("XDG_CONFIG_HOME").map(|d| d.join("dexter/plugins.json")))
            .or_else(|| var("HOME").map(|d| d.join(".config/dexter/plugins.json")))
    }

    pub fn parse(text: &str) -> Result<OperatorConfig, String> {
        let config: OperatorConfig = serde_json::from_str(text).map_err(|e| e.to_string())?;
        for (name, settings) in &config.plugins {
            for pattern in settings.permissions.iter().flat_map(|p| &p.http) {
                if HostPattern::parse(pattern).is_none() {
                    return Err(format!("plugin `{name}`: bad HTTP permission `{pattern}`"));
                }
            }
        }
        Ok(config)
    }

    /// Reads `path`; a missing file is no configuration.
    pub fn load(path: &Path) -> Result<OperatorConfig, String> {
        match std::fs::read_to_string(path) {
            Ok(text) => OperatorConfig::parse(&text).map_err(|e| format!("{}: {e}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(OperatorConfig::default()),
            Err(e) => Err(format!("cannot read {}: {e}", path.display())),
        }
    }

    /// The file at [`OperatorConfig::default_path`], if any.
    pub fn load_default() -> Result<OperatorConfig, String> {
        OperatorConfig::default_path().map_or(Ok(OperatorConfig::default()), |p| OperatorConfig::load(&p))
    }

    /// What `plugin` is given: its manifest narrowed by these settings,
    /// these configuration values, and any `extra` ones (which win).
    pub fn grant(&self, plugin: &Plugin, extra: BTreeMap<String, String>) -> Grant {
        let settings = self.plugins.get(&plugin.name);
        let mut config = settings.map(|s| s.config.clone()).unwrap_or_default();
        config.extend(extra);
        Grant::for_plugin(plugin, settings.and_then(|s| s.permissions.as_ref()), config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operator_files_are_strict() {
        let good = r#"{"plugins": {"p": {"permissions": {"http": ["api.x.ai"], "env": []}, "config": {"model": "m"}}}}"#;
        let config = OperatorConfig::parse(good).unwrap();
        assert_eq!(config.plugins["p"].config["model"], "m");
        assert!(OperatorConfig::parse(r#"{"plugins": {"p": {"files": ["/"]}}}"#).is_err());
        let bad_host = r#"{"plugins": {"p": {"permissions": {"http": ["http://x"]}}}}"#;
        assert!(OperatorConfig::parse(bad_host).unwrap_err().contains("bad HTTP permission"));
        assert_eq!(
            OperatorConfig::load(Path::new("/nonexistent/plugins.json")),
            Ok(OperatorConfig::default())
        );
    }
}
