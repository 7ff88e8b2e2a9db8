//! The answers to navigation and editing requests, from a [`Snapshot`]:
//! hover, definition, references, symbols, completion, rename, formatting.
//!
//! Each takes the document's file and a byte offset (the server converts
//! positions) and returns plain compiler spans or text; only `server`
//! turns them into protocol types with URIs.

use dexter_compiler::format::format_source;
use dexter_compiler::source::{FileId, Span};
use dexter_compiler::syntax::{Item, TypeExpr};
use dexter_compiler::workspace::Workspace;
use dexter_grammar::{KEYWORDS, RESERVED};

use crate::analysis::Snapshot;
use crate::index::{Decl, DeclKind, Index};

/// Markdown describing a declaration: its signature, description, units,
/// a robot's skills, a feature's attributes.
pub fn describe(ws: &Workspace, file: FileId, decl: &Decl) -> String {
    let text = |span: Span| ws.sources.text(span).to_string();
    let item = decl.item.and_then(|n| ws.files[file.0 as usize].items.get(n));
    let mut lines: Vec<String> = Vec::new();
    let mut signature = format!("{} {}", decl.kind.keyword(), decl.name);
    let mut description = None;
    match item {
        Some(Item::Feature(feature)) => {
            description = feature.description.as_ref().map(|d| d.value.clone());
            for attribute in &feature.attributes {
                let ty = match &attribute.ty {
                    TypeExpr::Enum(values) => {
                        values.iter().map(|v| v.text.as_str()).collect::<Vec<_>>().join(" | ")
                    }
                    TypeExpr::Named(name) => name.text.clone(),
                };
                lines.push(format!("- `{}`: {ty}", attribute.name.text));
            }
            if !lines.is_empty() {
                lines.insert(0, "attributes:".into());
            }
        }
        Some(Item::Skill(skill)) => {
            description = skill.description.as_ref().map(|d| d.value.clone());
            lines.extend(skill.takes.iter().map(|q| format!("takes {}", text(q.span))));
            lines.extend(skill.at.iter().map(|k| format!("at {}", k.text)));
            lines.extend(skill.to.iter().map(|k| format!("to {}", k.text)));
        }
        Some(Item::Robot(robot)) => {
            description = robot.description.as_ref().map(|d| d.value.clone());
            lines.extend(robot.counts.iter().map(|q| format!("count {}", text(q.span))));
            lines.extend(robot.motions.iter().map(|(_, _, span)| text(*span)));
            if !robot.skills.is_empty() {
                let skills: Vec<&str> = robot.skills.iter().map(|s| s.text.as_str()).collect();
                lines.push(format!("skills: {}", skills.join(", ")));
            }
        }
        Some(Item::Task(task)) => {
            description = task.description.as_ref().map(|d| d.value.clone());
            if !task.params.is_empty() {
                let params: Vec<String> =
                    task.params.iter().map(|p| format!("{}: {}", p.name.text, p.kind.text)).collect();
                signature.push_str(&format!("({})", params.join(", ")));
            }
        }
        Some(Item::World(world)) => {
            lines.extend(world.areas.iter().map(|(_, _, span)| text(*span)));
            lines.extend(world.known.iter().map(|k| text(k.span)));
        }
        _ => {}
    }
    let mut out = format!("```dx\n{signature}\n```");
    if let Some(description) = description {
        out.push_str(&format!("\n\n{description}"));
    }
    if !lines.is_empty() {
        out.push_str("\n\n");
        out.push_str(&lines.join("  \n"));
    }
    out
}

pub fn hover(snapshot: &mut Snapshot, file: FileId, offset: usize) -> Option<(String, Span)> {
    let index = snapshot.index();
    if let Some(local) = index.local_at(file, offset).cloned() {
        let id = index.resolve(file, &local.kind)?;
        let decl = index.decl(id).clone();
        let var = snapshot.ws.sources.text(local.binding).to_string();
        let head = match &local.attribute {
            Some(attribute) => format!("attribute `{attribute}` of `{var}`, a `{}`", local.kind),
            None => format!("`{var}`: an observed `{}`", local.kind),
        };
        return Some((format!("{head}\n\n{}", describe(&snapshot.ws, id.file, &decl)), local.span));
    }
    let id = index.at(file, offset)?;
    let decl = index.decl(id).clone();
    let span = name_span_at(index, file, offset).unwrap_or(decl.name_span);
    Some((describe(&snapshot.ws, id.file, &decl), span))
}

/// The span of the name (declaration or use) under `offset`.
fn name_span_at(index: &Index, file: FileId, offset: usize) -> Option<Span> {
    let touches = |span: &Span| span.start <= offset && offset <= span.end;
    let f = file.0 as usize;
    index
        .decls
        .get(f)?
        .iter()
        .map(|d| d.name_span)
        .find(touches)
        .or_else(|| index.uses.get(f)?.iter().map(|u| u.span).find(touches))
}

/// Where the name under `offset` is declared; on an import's path, the
/// start of the imported file.
pub fn definition(snapshot: &mut Snapshot, file: FileId, offset: usize) -> Option<Span> {
    let index = snapshot.index();
    if let Some(imported) = index.import_at(file, offset) {
        return Some(Span::new(imported, 0, 0));
    }
    if let Some(local) = index.local_at(file, offset) {
        return Some(local.binding);
    }
    index.at(file, offset).map(|id| index.decl(id).name_span)
}

pub fn references(snapshot: &mut Snapshot, file: FileId, offset: usize, with_declaration: bool) -> Vec<Span> {
    let index = snapshot.index();
    let Some(id) = index.at(file, offset) else { return Vec::new() };
    let mut spans = index.references(id);
    if !with_declaration {
        spans.remove(0);
    }
    spans
}

/// Why a new name cannot be given.
pub fn check_new_name(name: &str) -> Result<(), String> {
    let mut chars = name.chars();
    let starts = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    if !starts || !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!("`{name}` is not a name: letters, digits and `_`, not starting with a digit"));
    }
    if RESERVED.contains(&name) {
        return Err(format!("`{name}` is a reserved word"));
    }
    Ok(())
}

/// The edits renaming the declaration under `offset`: every place naming
/// it, in every file that sees it.
pub fn rename(
    snapshot: &mut Snapshot,
    file: FileId,
    offset: usize,
    new_name: &str,
) -> Result<Vec<Span>, String> {
    check_new_name(new_name)?;
    let index = snapshot.index();
    let id = index.at(file, offset).ok_or("no world, feature, skill, robot or task here to rename")?;
    Ok(index.references(id))
}

/// One entry of a document's outline.
#[derive(Debug)]
pub struct OutlineEntry {
    pub name: String,
    pub detail: &'static str,
    pub kind: OutlineKind,
    pub span: Span,
    pub name_span: Span,
    pub children: Vec<OutlineEntry>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutlineKind {
    Decl(DeclKind),
    Attribute,
    Mission,
    Strategy,
    Policy,
}

/// The items of a file in order: declarations (a feature with its
/// attributes), the mission, strategies and the policy.
pub fn outline(snapshot: &mut Snapshot, file: FileId) -> Vec<OutlineEntry> {
    let ws = &snapshot.ws;
    let Some(parsed) = ws.files.get(file.0 as usize) else { return Vec::new() };
    let mut out = Vec::new();
    for item in &parsed.items {
        let entry = |name: &str, detail, kind, span: Span, name_span: Span| OutlineEntry {
            name: name.to_string(),
            detail,
            kind,
            span,
            name_span,
            children: Vec::new(),
        };
        out.push(match item {
            Item::World(w) => {
                entry(&w.name.text, "world", OutlineKind::Decl(DeclKind::World), w.span, w.name.span)
            }
            Item::Feature(f) => OutlineEntry {
                children: f
                    .attributes
                    .iter()
                    .map(|a| entry(&a.name.text, "attribute", OutlineKind::Attribute, a.span, a.name.span))
                    .collect(),
                ..entry(&f.name.text, "feature", OutlineKind::Decl(DeclKind::Feature), f.span, f.name.span)
            },
            Item::Skill(x) => {
                entry(&x.name.text, "skill", OutlineKind::Decl(DeclKind::Skill), x.span, x.name.span)
            }
            Item::Robot(x) => {
                entry(&x.name.text, "robot", OutlineKind::Decl(DeclKind::Robot), x.span, x.name.span)
            }
            Item::Task(x) => {
                entry(&x.name.text, "task", OutlineKind::Decl(DeclKind::Task), x.span, x.name.span)
            }
            Item::Mission(m) => {
                let name =
                    m.description.as_ref().map_or("mission", |d| d.value.lines().next().unwrap_or("mission"));
                entry(name, "mission", OutlineKind::Mission, m.span, m.head)
            }
            Item::Strategy(x) => {
                let name = x
                    .description
                    .as_ref()
                    .map_or(x.task.name.text.clone(), |d| format!("{} ({})", x.task.name.text, d.value));
                entry(&name, "strategy", OutlineKind::Strategy, x.span, x.task.name.span)
            }
            Item::Policy(p) => entry("policy", "policy", OutlineKind::Policy, p.span, p.span),
            Item::Broken(b) => match DeclKind::from_keyword(&b.keyword) {
                Some(kind) => {
                    entry(&b.name.text, "broken", OutlineKind::Decl(kind), b.name.span, b.name.span)
                }
                None => continue,
            },
            Item::Import(_) => continue,
        });
    }
    out
}

/// Every declaration whose name contains `query` (ignoring case).
pub fn workspace_symbols(snapshot: &mut Snapshot, query: &str) -> Vec<Decl> {
    let query = query.to_lowercase();
    let index = snapshot.index();
    index.decls.iter().flatten().filter(|d| d.name.to_lowercase().contains(&query)).cloned().collect()
}

#[derive(Debug, PartialEq)]
pub struct Completion {
    pub label: String,
    pub kind: CompletionKind,
    pub detail: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CompletionKind {
    Keyword,
    Decl(DeclKind),
    Attribute,
    Value,
}

/// Completions at `offset` of `text` (the open buffer, which may not
/// parse), read from the words before the cursor on its line.
pub fn complete(snapshot: &mut Snapshot, file: FileId, text: &str, offset: usize) -> Vec<Completion> {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let line_start = text[..offset].rfind(['\n', '\r']).map_or(0, |i| i + 1);
    let line = &text[line_start..offset];
    let ws_items = |snapshot: &mut Snapshot| -> Vec<(FileId, Decl)> {
        let index = snapshot.index();
        index.visible_decls(file).into_iter().map(|d| (d.name_span.file, d.clone())).collect()
    };
    let visible = ws_items(snapshot);
    let ws = &snapshot.ws;
    let words: Vec<&str> =
        line.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).filter(|w| !w.is_empty()).collect();
    let typed_word = line.rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).next().unwrap_or("");
    let before_word = line[..line.len() - typed_word.len()].trim_end();

    // `v.attr == _`: the attribute's values; `v._`: the attributes.
    if let Some((var, attribute)) = compared_attribute(before_word) {
        let kind = variable_kind(ws, &visible, line, var);
        return attribute_values(ws, &visible, kind.as_deref(), attribute);
    }
    if let Some(var) = before_word.strip_suffix('.').map(last_word) {
        let kind = variable_kind(ws, &visible, line, var);
        return features_of(ws, &visible, kind.as_deref())
            .flat_map(|f| f.attributes.iter())
            .map(|a| Completion { label: a.name.text.clone(), kind: CompletionKind::Attribute, detail: None })
            .collect();
    }
    // `ROBOT does _`: the skills that robot type has.
    if last_word(before_word) == "does" {
        let robot = words.iter().rev().nth(if typed_word.is_empty() { 1 } else { 2 }).copied().unwrap_or("");
        let skills: Option<Vec<String>> = visible.iter().find_map(|(f, d)| {
            match d.item.and_then(|n| ws.files[f.0 as usize].items.get(n)) {
                Some(Item::Robot(r)) if d.name == robot => {
                    Some(r.skills.iter().map(|s| s.text.clone()).collect())
                }
                _ => None,
            }
        });
        return visible
            .iter()
            .filter(|(_, d)| d.kind == DeclKind::Skill && skills.as_ref().is_none_or(|s| s.contains(&d.name)))
            .map(|(f, d)| decl_completion(ws, *f, d))
            .collect();
    }
    // Where one kind of name fits: a place (`at nearest _`, `when _`), a
    // skill (a robot's `can _, _`), a task (`prioritize _ over _`).
    let only = match last_word(before_word) {
        "nearest" | "when" => Some(DeclKind::Feature),
        "prioritize" | "over" | "strategy" => Some(DeclKind::Task),
        _ if line.trim_start().starts_with("can ") => Some(DeclKind::Skill),
        _ => None,
    };
    if let Some(kind) = only {
        return visible
            .iter()
            .filter(|(_, d)| d.kind == kind)
            .map(|(f, d)| decl_completion(ws, *f, d))
            .collect();
    }
    let mut out: Vec<Completion> = KEYWORDS
        .iter()
        .map(|(_, k)| Completion { label: k.to_string(), kind: CompletionKind::Keyword, detail: None })
        .collect();
    let mut seen = std::collections::HashSet::new();
    out.extend(
        visible.iter().filter(|(_, d)| seen.insert(d.name.clone())).map(|(f, d)| decl_completion(ws, *f, d)),
    );
    out
}

fn decl_completion(ws: &Workspace, file: FileId, decl: &Decl) -> Completion {
    let first_line = describe(ws, file, decl).lines().nth(1).map(str::to_string);
    Completion { label: decl.name.clone(), kind: CompletionKind::Decl(decl.kind), detail: first_line }
}

fn last_word(text: &str) -> &str {
    text.rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).next().unwrap_or("")
}

/// `f.size ==` (any comparison) at the end of `text`: the variable and attribute.
fn compared_attribute(text: &str) -> Option<(&str, &str)> {
    let rest = ["==", "!=", "<=", ">=", "<", ">"].iter().find_map(|op| text.strip_suffix(op))?.trim_end();
    let attribute = last_word(rest);
    let var = last_word(rest[..rest.len() - attribute.len()].strip_suffix('.')?);
    (!var.is_empty() && !attribute.is_empty()).then_some((var, attribute))
}

/// The feature kind a variable of this line stands for: `fire f`
/// (an observation) or `extinguish(f)` (a task's parameter).
fn variable_kind(ws: &Workspace, visible: &[(FileId, Decl)], line: &str, var: &str) -> Option<String> {
    let words: Vec<&str> =
        line.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).filter(|w| !w.is_empty()).collect();
    for pair in words.windows(2) {
        if pair[1] == var && visible.iter().any(|(_, d)| d.kind == DeclKind::Feature && d.name == pair[0]) {
            return Some(pair[0].to_string());
        }
    }
    // `task_name(a, var)`: the task's parameter at that place.
    for (start, _) in line.match_indices('(') {
        let name = last_word(&line[..start]);
        let Some(args) = line[start + 1..].split(')').next() else { continue };
        let Some(position) = args.split(',').position(|a| a.trim() == var) else { continue };
        for (f, d) in visible {
            if let Some(Item::Task(task)) = d.item.and_then(|n| ws.files[f.0 as usize].items.get(n))
                && d.name == name
                && let Some(param) = task.params.get(position)
            {
                return Some(param.kind.text.clone());
            }
        }
    }
    None
}

/// The features of that kind, or every visible feature when it is unknown.
fn features_of<'w>(
    ws: &'w Workspace,
    visible: &'w [(FileId, Decl)],
    kind: Option<&'w str>,
) -> impl Iterator<Item = &'w dexter_compiler::syntax::Feature> + 'w {
    visible.iter().filter_map(move |(f, d)| match d.item.and_then(|n| ws.files[f.0 as usize].items.get(n)) {
        Some(Item::Feature(feature)) if kind.is_none_or(|k| k == d.name) => Some(feature),
        _ => None,
    })
}

fn attribute_values(
    ws: &Workspace,
    visible: &[(FileId, Decl)],
    kind: Option<&str>,
    attribute: &str,
) -> Vec<Completion> {
    let mut out: Vec<Completion> = Vec::new();
    for feature in features_of(ws, visible, kind) {
        for a in feature.attributes.iter().filter(|a| a.name.text == attribute) {
            let values: Vec<String> = match &a.ty {
                TypeExpr::Enum(values) => values.iter().map(|v| v.text.clone()).collect(),
                TypeExpr::Named(name) if name.text == "bool" => vec!["true".into(), "false".into()],
                TypeExpr::Named(_) => Vec::new(),
            };
            for value in values {
                if !out.iter().any(|c| c.label == value) {
                    out.push(Completion {
                        label: value,
                        kind: CompletionKind::Value,
                        detail: Some(format!("{}.{}", feature.name.text, a.name.text)),
                    });
                }
            }
        }
    }
    out
}

/// The whole document formatted, when it parses and changes.
pub fn format(text: &str) -> Option<String> {
    format_source(text).ok().filter(|formatted| formatted != text)
}
