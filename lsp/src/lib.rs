//! The dexter language server: LSP 3.17 over stdio, on `lsp-server`.
//!
//! The boundary: this crate knows the protocol, the compiler knows `.dx`.
//! It depends on `dexter-compiler` (and its grammar's keyword list) only,
//! never on the runtime or the plugin host. Modules: [`server`] (the
//! message loop, lifecycle, debouncing, protocol types), [`analysis`]
//! (loading and checking with caches, diagnostics in LSP form), [`index`]
//! (declarations and uses of top-level names), [`features`] (hover,
//! definition, references, symbols, completion, rename, formatting),
//! [`overlay`] (open buffers over the disk), [`position`] (UTF-16
//! positions), [`uri`] (`file:` URIs), [`transport`] (stdio frames, skipping
//! unreadable ones).

pub mod analysis;
pub mod features;
pub mod index;
pub mod overlay;
pub mod position;
pub mod server;
pub mod transport;
pub mod uri;

pub use server::{Server, run_stdio};
