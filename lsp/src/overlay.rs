//! The files the server reads: the editor's open buffers over the disk.
//!
//! An open document is read from its buffer, saved or not, and whether or
//! not the file still exists on disk; everything else from the disk. The
//! compiler sees this through its `workspace::FileSystem`, so it reads
//! imports the same way whatever holds them. Paths the compiler is given
//! are relative to the workspace folder where they can be, so its
//! messages name files as `dexterc check` run from that folder does.

use std::collections::HashMap;
use std::io;
use std::path::{Path, PathBuf};

use dexter_compiler::workspace::{DiskFileSystem, FileSystem, normalize};

use crate::position::LineIndex;

/// One open buffer.
#[derive(Debug)]
pub struct Document {
    pub version: i32,
    /// The buffer's bytes as text; the client sends UTF-8 JSON strings, so
    /// this is always valid.
    pub text: String,
    pub lines: LineIndex,
}

#[derive(Debug, Default)]
pub struct Overlay {
    /// The workspace folder, absolute; relative paths are taken from it.
    pub root: Option<PathBuf>,
    /// Open documents by their absolute, normalized path.
    open: HashMap<PathBuf, Document>,
}

impl Overlay {
    pub fn new(root: Option<PathBuf>) -> Self {
        Overlay { root, open: HashMap::new() }
    }

    /// The absolute, normalized form of a path the compiler uses.
    pub fn absolute(&self, path: &Path) -> PathBuf {
        match &self.root {
            Some(root) if path.is_relative() => normalize(&root.join(path)),
            _ => normalize(path),
        }
    }

    /// The path to give the compiler for an absolute path: relative to the
    /// workspace folder when inside it.
    pub fn relative(&self, path: &Path) -> PathBuf {
        let path = normalize(path);
        match &self.root {
            Some(root) => path.strip_prefix(root).map(Path::to_path_buf).unwrap_or(path),
            None => path,
        }
    }

    pub fn open(&mut self, path: PathBuf, version: i32, text: String) {
        let lines = LineIndex::new(&text);
        self.open.insert(normalize(&path), Document { version, text, lines });
    }

    pub fn close(&mut self, path: &Path) {
        self.open.remove(&normalize(path));
    }

    pub fn get(&self, path: &Path) -> Option<&Document> {
        self.open.get(&self.absolute(path))
    }

    pub fn get_mut(&mut self, path: &Path) -> Option<&mut Document> {
        let key = self.absolute(path);
        self.open.get_mut(&key)
    }

    /// The absolute paths of the open documents, sorted (so file ids, and
    /// with them cached parses, stay put from one analysis to the next).
    pub fn open_paths(&self) -> Vec<PathBuf> {
        let mut paths: Vec<PathBuf> = self.open.keys().cloned().collect();
        paths.sort();
        paths
    }
}

impl FileSystem for Overlay {
    fn read(&self, path: &Path) -> io::Result<Vec<u8>> {
        match self.get(path) {
            Some(document) => Ok(document.text.clone().into_bytes()),
            None => DiskFileSystem.read(&self.absolute(path)),
        }
    }

    fn is_dir(&self, path: &Path) -> bool {
        self.get(path).is_none() && self.absolute(path).is_dir()
    }

    fn is_file(&self, path: &Path) -> bool {
        self.get(path).is_some() || self.absolute(path).is_file()
    }

    fn identity(&self, path: &Path) -> PathBuf {
        let absolute = self.absolute(path);
        if self.open.contains_key(&absolute) {
            // A buffer is its own file even when the disk has none (unsaved
            // or deleted); a link to it on disk is rare enough to ignore.
            return absolute;
        }
        std::fs::canonicalize(&absolute).unwrap_or(absolute)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_buffers_hide_the_disk_and_outlive_deleted_files() {
        let mut overlay = Overlay::new(Some(PathBuf::from("/nonexistent-dexter-root")));
        overlay.open(PathBuf::from("/nonexistent-dexter-root/a.dx"), 1, "task t".into());
        assert_eq!(overlay.read(Path::new("a.dx")).unwrap(), b"task t");
        assert!(overlay.is_file(Path::new("./a.dx")));
        assert!(overlay.read(Path::new("b.dx")).is_err());
        assert_eq!(overlay.relative(Path::new("/nonexistent-dexter-root/x/../a.dx")), Path::new("a.dx"));
        overlay.close(Path::new("/nonexistent-dexter-root/a.dx"));
        assert!(overlay.read(Path::new("a.dx")).is_err());
    }
}
