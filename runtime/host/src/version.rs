//! Which world a component implements, and at which version: read from the
//! names of its exported interfaces (`dexter:llm/provider@0.1.0`), the
//! same names its WIT package gave them.

use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Version {
    pub major: u32,
    pub minor: u32,
    pub patch: u32,
}

impl Version {
    pub fn parse(text: &str) -> Option<Version> {
        // Pre-release and build tags are not part of our frozen versions.
        let mut parts = text.split('.').map(|p| p.parse::<u32>().ok());
        let (major, minor, patch) = (parts.next()??, parts.next()??, parts.next()??);
        parts.next().is_none().then_some(Version { major, minor, patch })
    }

    /// Whether a host built for `self` can run a plugin built for `other`:
    /// the same major version, and below 1.0 the same minor one (what
    /// semver allows a caret requirement), and no newer than the host.
    pub fn runs(&self, other: &Version) -> bool {
        let same = if self.major == 0 {
            other.major == 0 && other.minor == self.minor
        } else {
            other.major == self.major
        };
        same && other <= self
    }
}

impl fmt::Display for Version {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}.{}", self.major, self.minor, self.patch)
    }
}

/// The worlds a plugin can implement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum World {
    LlmProvider,
    WorldSimulator,
}

impl World {
    pub const ALL: [World; 2] = [World::LlmProvider, World::WorldSimulator];

    pub fn name(self) -> &'static str {
        match self {
            World::LlmProvider => "llm-provider",
            World::WorldSimulator => "world-simulator",
        }
    }

    /// The exported interface that identifies the world, without version.
    pub fn interface(self) -> &'static str {
        match self {
            World::LlmProvider => "dexter:llm/provider",
            World::WorldSimulator => "dexter:simulator/simulator",
        }
    }

    /// The version of the world's package this host is built for.
    pub fn supported(self) -> Version {
        Version { major: 0, minor: 1, patch: 0 }
    }

    /// The exported name this host looks for.
    pub fn export_name(self) -> String {
        format!("{}@{}", self.interface(), self.supported())
    }
}

impl fmt::Display for World {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a component says it implements.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldVersion {
    pub world: World,
    pub version: Version,
    /// The exported name it was read from.
    pub export: String,
}

/// Splits `dexter:llm/provider@0.1.0` into the interface and its version.
pub fn split_export(name: &str) -> Option<(&str, Version)> {
    let (interface, version) = name.split_once('@')?;
    Some((interface, Version::parse(version)?))
}

/// The world among `exports` (names of a component's exports), if any:
/// `Ok(None)` when none is known, `Err` with the versions when a known one
/// is at a version this host cannot run.
pub fn identify(exports: &[String]) -> Result<Option<WorldVersion>, (World, Version)> {
    for world in World::ALL {
        for export in exports {
            let Some((interface, version)) = split_export(export) else { continue };
            if interface == world.interface() {
                if !world.supported().runs(&version) {
                    return Err((world, version));
                }
                return Ok(Some(WorldVersion { world, version, export: export.clone() }));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_follow_semver_caret_rules() {
        let host = Version::parse("0.1.0").unwrap();
        assert!(host.runs(&Version::parse("0.1.0").unwrap()));
        assert!(!host.runs(&Version::parse("0.1.1").unwrap()), "newer than the host");
        assert!(!host.runs(&Version::parse("0.2.0").unwrap()));
        assert!(!host.runs(&Version::parse("1.0.0").unwrap()));
        let one = Version::parse("1.3.0").unwrap();
        assert!(one.runs(&Version::parse("1.0.2").unwrap()));
        assert!(!one.runs(&Version::parse("2.0.0").unwrap()));
        assert_eq!(Version::parse("0.1"), None);
        assert_eq!(Version::parse("0.1.0-rc1"), None);
    }

    #[test]
    fn the_world_is_read_from_export_names() {
        let exports = vec!["dexter:llm/types@0.1.0".to_string(), "dexter:llm/provider@0.1.0".to_string()];
        let found = identify(&exports).unwrap().unwrap();
        assert_eq!(found.world, World::LlmProvider);
        assert_eq!(
            identify(&["dexter:llm/provider@1.0.0".to_string()]),
            Err((World::LlmProvider, Version { major: 1, minor: 0, patch: 0 }))
        );
        assert_eq!(identify(&["wasi:cli/run@0.2.0".to_string()]), Ok(None));
    }
}
