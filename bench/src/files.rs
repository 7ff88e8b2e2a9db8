//! The benchmark inputs of a folder: its files with one extension, sorted;
//! an unreadable folder ends the benchmark with exit 2.

use std::path::{Path, PathBuf};

pub fn with_extension(dir: &Path, extension: &str) -> Vec<PathBuf> {
    match std::fs::read_dir(dir) {
        Ok(entries) => {
            let mut files: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == extension))
                .collect();
            files.sort();
            files
        }
        Err(error) => {
            eprintln!("error: cannot read {}: {error}", dir.display());
            std::process::exit(2);
        }
    }
}
