//! `dexterc fmt`: reads each file, formats it with
//! `dexter_compiler::format`, and either lists the files that would change
//! (`--check`) or rewrites them through a temporary file and a rename, so a
//! file is never left half-written.

use std::path::PathBuf;
use std::process::ExitCode;

use dexter_compiler::format::{FormatError, format_source};
use dexter_compiler::source::SourceMap;

use crate::{colour, report, schedule};

/// Exit codes: 0 every file is (now) formatted, 1 a file has syntax errors
/// or (`--check`) would change, 2 a file cannot be read or written.
pub fn fmt(files: &[PathBuf], check: bool) -> ExitCode {
    let (mut unreadable, mut broken, mut changed) = (false, false, false);
    for path in files {
        let bytes = match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => Err("is a directory".to_string()),
            _ => std::fs::read(path).map_err(|e| e.to_string()),
        };
        let bytes = match bytes {
            Ok(bytes) => bytes,
            Err(reason) => {
                eprintln!("error: cannot read `{}`: {reason}", path.display());
                unreadable = true;
                continue;
            }
        };
        let Ok(text) = String::from_utf8(bytes) else {
            eprintln!("error: `{}` is not UTF-8; not formatted", path.display());
            broken = true;
            continue;
        };
        let formatted = match format_source(&text) {
            Ok(formatted) => formatted,
            Err(FormatError::Syntax(diagnostics)) => {
                let mut sources = SourceMap::default();
                sources.add(path.clone(), text);
                eprint!("{}", report::render(&sources, &diagnostics, colour()));
                eprintln!("error: `{}` has syntax errors; not formatted", path.display());
                broken = true;
                continue;
            }
            Err(FormatError::Changed) => {
                eprintln!(
                    "error: formatting `{}` would change its meaning (a formatter bug); left alone",
                    path.display()
                );
                broken = true;
                continue;
            }
        };
        if formatted == text {
            continue;
        }
        changed = true;
        if check {
            println!("{}", path.display());
        } else if let Err(error) = schedule::write_atomically(path, &formatted) {
            eprintln!("error: cannot write `{}`: {error}", path.display());
            unreadable = true;
        }
    }
    if unreadable {
        ExitCode::from(2)
    } else if broken || (check && changed) {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
