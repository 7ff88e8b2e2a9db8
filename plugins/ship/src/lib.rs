//! The plugins dexter ships, compiled into the binary: each is a
//! WebAssembly component built for wasm32-wasip2 by this crate's build
//! script from `plugins/<name>/`, with its manifest.

/// One shipped plugin: its name, component bytes and manifest text.
#[derive(Clone, Copy, Debug)]
pub struct Shipped {
    pub name: &'static str,
    pub wasm: &'static [u8],
    pub manifest: &'static str,
}

macro_rules! shipped {
    ($name:literal) => {
        Shipped {
            name: $name,
            wasm: include_bytes!(concat!(env!("OUT_DIR"), "/", $name, ".wasm")),
            manifest: include_str!(concat!(env!("OUT_DIR"), "/", $name, ".wasm.json")),
        }
    };
}

/// Any server speaking the chat-completions API.
pub const OPENAI_COMPATIBLE: Shipped = shipped!("openai-compatible");
/// Answers from a cassette, bit for bit.
pub const REPLAY: Shipped = shipped!("replay");

/// The world simulator: an occupancy grid, A* paths, hidden features and
/// a timeline of events.
pub const GRID_WORLD: Shipped = shipped!("grid-world");

pub const ALL: [Shipped; 3] = [OPENAI_COMPATIBLE, REPLAY, GRID_WORLD];

/// Plugins for tests, not shipped.
#[cfg(feature = "testing")]
pub mod testing {
    use super::Shipped;

    /// A world simulator whose robots move in straight lines.
    pub const LINE_WORLD: Shipped = shipped!("line-world");
}

/// The shipped plugin called `name`.
pub fn find(name: &str) -> Option<Shipped> {
    ALL.into_iter().find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_shipped_plugin_is_a_component_with_a_manifest_naming_it() {
        for plugin in super::ALL {
            // A component's preamble: magic, then layer 1.
            assert_eq!(&plugin.wasm[..4], b"\0asm", "{}", plugin.name);
            assert_eq!(&plugin.wasm[6..8], &[1, 0], "{} is not a component", plugin.name);
            assert!(plugin.manifest.contains(&format!("\"name\": \"{}\"", plugin.name)));
        }
    }
}
