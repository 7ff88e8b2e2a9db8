//! `dexterc draft "TEXT" --fleet FILE.dx`: asks the model for a `.dx`
//! mission over the fleet, compiles each answer where it will be written
//! (so its import resolves), sends the rendered diagnostics back until it
//! checks clean, and only then writes it (or prints it) for the operator
//! to read and approve.

use std::io;
use std::path::{Component, Path, PathBuf};
use std::process::ExitCode;

use dexter_compiler::workspace::{DiskFileSystem, FileSystem, normalize};
use dexter_runtime::draft::{Checked, DraftError, draft as ask};

use crate::plan::LlmChoice;
use crate::report;

/// The disk, with the candidate mission at one path.
struct Overlay<'a> {
    path: PathBuf,
    text: &'a str,
}

impl FileSystem for Overlay<'_> {
    fn read(&self, path: &Path) -> io::Result<Vec<u8>> {
        if normalize(path) == self.path {
            Ok(self.text.as_bytes().to_vec())
        } else {
            DiskFileSystem.read(path)
        }
    }
    fn is_dir(&self, path: &Path) -> bool {
        DiskFileSystem.is_dir(path)
    }
    fn is_file(&self, path: &Path) -> bool {
        normalize(path) == self.path || DiskFileSystem.is_file(path)
    }
}

/// `to` relative to the folder `from`, both absolute, with `/` separators.
fn relative(from: &Path, to: &Path) -> String {
    let from: Vec<Component> = from.components().collect();
    let to: Vec<Component> = to.components().collect();
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); from.len() - common];
    parts.extend(to[common..].iter().map(|c| c.as_os_str().to_string_lossy().into_owned()));
    parts.join("/")
}

pub struct DraftArgs<'a> {
    pub text: &'a str,
    pub fleet: &'a Path,
    pub llm: &'a str,
    pub out: Option<&'a Path>,
    pub max_answers: u32,
}

/// Exit codes: 0 a clean mission written (or printed), 1 the fleet has
/// errors or no answer checked clean (nothing written), 2 unreadable input,
/// a model that cannot be reached, or wrong usage.
pub fn draft(args: &DraftArgs) -> ExitCode {
    let fail = |code: u8, message: String| {
        eprintln!("error: {message}");
        ExitCode::from(code)
    };
    let provider = match LlmChoice::parse(args.llm).and_then(|c| c.open(None)) {
        Ok(Some(provider)) => provider,
        Ok(None) => {
            return fail(2, "`draft` needs a model: --llm replay:CASSETTE.json or a plugin FILE.wasm".into());
        }
        Err(message) => return fail(2, message),
    };
    let mut provider = provider;
    let fleet_text = match std::fs::read_to_string(args.fleet) {
        Ok(text) => text,
        Err(error) => return fail(2, format!("cannot read `{}`: {error}", args.fleet.display())),
    };
    let fleet_check = dexter_compiler::check_files(&DiskFileSystem, &[args.fleet.to_path_buf()]);
    if fleet_check.diagnostics.iter().any(|d| d.is_error()) {
        eprint!(
            "{}",
            report::render(&fleet_check.workspace.sources, &fleet_check.diagnostics, crate::colour())
        );
        return fail(1, format!("the fleet `{}` has errors; fix them before drafting", args.fleet.display()));
    }
    let here = match std::env::current_dir() {
        Ok(dir) => dir,
        Err(error) => return fail(2, format!("no current folder: {error}")),
    };
    let target = normalize(&here.join(args.out.unwrap_or(Path::new("draft.dx"))));
    let folder = target.parent().map(Path::to_path_buf).unwrap_or_else(|| here.clone());
    let import = relative(&folder, &normalize(&here.join(args.fleet)));
    let check = |mission: &str| {
        let overlay = Overlay { path: target.clone(), text: mission };
        let outcome = dexter_compiler::check_files(&overlay, std::slice::from_ref(&target));
        if outcome.diagnostics.iter().any(|d| d.is_error()) {
            Checked::Errors(report::render(&outcome.workspace.sources, &outcome.diagnostics, false))
        } else {
            Checked::Clean
        }
    };
    match ask(provider.as_mut(), args.text, &fleet_text, &import, args.max_answers, check) {
        Ok(draft) => {
            let answers = draft.attempts.len();
            let written = match args.out {
                Some(path) => crate::schedule::write_atomically(path, &draft.mission)
                    .map(|()| format!("written to `{}`", path.display())),
                None => {
                    print!("{}", draft.mission);
                    Ok("printed".into())
                }
            };
            match written {
                Ok(where_) => {
                    eprintln!(
                        "draft: checks clean after {answers} answer{}; {where_}. Read it before you approve it.",
                        if answers == 1 { "" } else { "s" }
                    );
                    ExitCode::SUCCESS
                }
                Err(error) => fail(2, format!("cannot write the mission: {error}")),
            }
        }
        Err(DraftError::Provider(message)) => fail(2, message),
        Err(DraftError::NotClean { attempts }) => {
            if let Some(last) = attempts.last().and_then(|a| a.diagnostics.as_deref()) {
                eprint!("{last}");
            }
            fail(1, format!("no answer checked clean in {} attempts; nothing was written", attempts.len()))
        }
    }
}
