//! The symbol index: every top-level declaration of the loaded files, every
//! use of a top-level name, and what each use resolves to.
//!
//! Built from the spanned syntax trees of the compiler's `Workspace`, not
//! from the checked model, so it works on files with errors: a broken item
//! still declares its name. Names resolve as the checker resolves them: one
//! namespace of worlds, features, skills, robots and tasks, seen from a
//! file through its imports (its own declaration first).

use dexter_compiler::source::{FileId, Span};
use dexter_compiler::syntax::*;
use dexter_compiler::workspace::Workspace;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeclKind {
    World,
    Feature,
    Skill,
    Robot,
    Task,
}

impl DeclKind {
    pub fn keyword(self) -> &'static str {
        match self {
            DeclKind::World => "world",
            DeclKind::Feature => "feature",
            DeclKind::Skill => "skill",
            DeclKind::Robot => "robot",
            DeclKind::Task => "task",
        }
    }

    pub fn from_keyword(keyword: &str) -> Option<Self> {
        Some(match keyword {
            "world" => DeclKind::World,
            "feature" => DeclKind::Feature,
            "skill" => DeclKind::Skill,
            "robot" => DeclKind::Robot,
            "task" => DeclKind::Task,
            _ => return None,
        })
    }
}

/// A top-level declaration.
#[derive(Clone, Debug)]
pub struct Decl {
    pub name: String,
    pub kind: DeclKind,
    /// The name where it is declared.
    pub name_span: Span,
    /// The whole item (the name alone for a broken item).
    pub item_span: Span,
    /// The index of its item in its file (none for a broken one).
    pub item: Option<usize>,
}

/// A use of a top-level name.
#[derive(Clone, Debug)]
pub struct Use {
    pub name: String,
    pub span: Span,
}

/// A variable of a reactive rule (`on fire f ...`): where it is written,
/// where it is bound, and the feature kind it stands for; on `f.size`, the
/// attribute too.
#[derive(Clone, Debug)]
pub struct Local {
    pub span: Span,
    pub binding: Span,
    pub kind: String,
    pub attribute: Option<String>,
}

#[derive(Debug, Default)]
pub struct Index {
    /// Variables and attribute names of rules per file, in source order.
    pub locals: Vec<Vec<Local>>,
    /// Declarations per file, in source order.
    pub decls: Vec<Vec<Decl>>,
    /// Uses per file, in source order.
    pub uses: Vec<Vec<Use>>,
    /// Per file, the files it sees (itself and its transitive imports).
    visible: Vec<Vec<bool>>,
    /// Per file, the path string of each import that loaded, and the file.
    pub imports: Vec<Vec<(Span, FileId)>>,
}

/// A declaration, by file and position in that file's list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeclId {
    pub file: FileId,
    pub index: usize,
}

impl Index {
    pub fn build(ws: &Workspace) -> Self {
        let mut index = Index::default();
        for (i, file) in ws.files.iter().enumerate() {
            let mut decls = Vec::new();
            let mut uses = Vec::new();
            let mut locals = Vec::new();
            for (n, item) in file.items.iter().enumerate() {
                if let Some(decl) = declaration(item, n) {
                    decls.push(decl);
                }
                uses_in(item, &mut uses);
                if let Item::Mission(mission) = item {
                    for statement in &mission.statements {
                        if let Statement::Rule(rule) = statement {
                            rule_locals(rule, &mut locals);
                        }
                    }
                }
            }
            index.locals.push(locals);
            uses.sort_by_key(|u| u.span.start);
            index.decls.push(decls);
            index.uses.push(uses);
            index.visible.push(ws.closure(FileId(i as u32)));
            index.imports.push(file.imports.iter().map(|&(id, span)| (span, id)).collect());
        }
        index
    }

    pub fn decl(&self, id: DeclId) -> &Decl {
        &self.decls[id.file.0 as usize][id.index]
    }

    /// The declaration `name` means in `file`: its own first, then the
    /// first file it sees (imports load before their importers' later
    /// files, so this is the order the checker reports them in).
    pub fn resolve(&self, file: FileId, name: &str) -> Option<DeclId> {
        let find = |f: usize| {
            self.decls[f]
                .iter()
                .position(|d| d.name == name)
                .map(|index| DeclId { file: FileId(f as u32), index })
        };
        let visible = self.visible.get(file.0 as usize)?;
        find(file.0 as usize).or_else(|| (0..self.decls.len()).filter(|&f| visible[f]).find_map(find))
    }

    /// The declaration named or used at `offset` in `file`.
    pub fn at(&self, file: FileId, offset: usize) -> Option<DeclId> {
        let f = file.0 as usize;
        let touches = |span: Span| span.start <= offset && offset <= span.end;
        if let Some(index) = self.decls.get(f)?.iter().position(|d| touches(d.name_span)) {
            return Some(DeclId { file, index });
        }
        let used = self.uses.get(f)?.iter().find(|u| touches(u.span))?;
        self.resolve(file, &used.name)
    }

    /// The rule variable or attribute name at `offset`.
    pub fn local_at(&self, file: FileId, offset: usize) -> Option<&Local> {
        self.locals.get(file.0 as usize)?.iter().find(|l| l.span.start <= offset && offset <= l.span.end)
    }

    /// The file an import's path at `offset` loads.
    pub fn import_at(&self, file: FileId, offset: usize) -> Option<FileId> {
        let imports = self.imports.get(file.0 as usize)?;
        imports.iter().find(|(span, _)| span.start <= offset && offset <= span.end).map(|&(_, id)| id)
    }

    /// Every place naming the declaration: where it is declared, then each
    /// use that resolves to it, in file order.
    pub fn references(&self, id: DeclId) -> Vec<Span> {
        let decl = self.decl(id);
        let mut spans = vec![decl.name_span];
        for (f, uses) in self.uses.iter().enumerate() {
            if !self.visible[f][id.file.0 as usize] {
                continue;
            }
            let file = FileId(f as u32);
            spans.extend(
                uses.iter()
                    .filter(|u| u.name == decl.name && self.resolve(file, &u.name) == Some(id))
                    .map(|u| u.span),
            );
        }
        spans
    }

    /// The declarations `file` sees, its own first.
    pub fn visible_decls(&self, file: FileId) -> Vec<&Decl> {
        let Some(visible) = self.visible.get(file.0 as usize) else { return Vec::new() };
        let mut out: Vec<&Decl> = self.decls[file.0 as usize].iter().collect();
        for (f, decls) in self.decls.iter().enumerate() {
            if visible[f] && f != file.0 as usize {
                out.extend(decls);
            }
        }
        out
    }
}

fn declaration(item: &Item, n: usize) -> Option<Decl> {
    let (kind, name, span) = match item {
        Item::World(w) => (DeclKind::World, &w.name, w.span),
        Item::Feature(f) => (DeclKind::Feature, &f.name, f.span),
        Item::Skill(s) => (DeclKind::Skill, &s.name, s.span),
        Item::Robot(r) => (DeclKind::Robot, &r.name, r.span),
        Item::Task(t) => (DeclKind::Task, &t.name, t.span),
        Item::Broken(b) => {
            let kind = DeclKind::from_keyword(&b.keyword)?;
            let name = &b.name;
            return Some(Decl {
                name: name.text.clone(),
                kind,
                name_span: name.span,
                item_span: name.span,
                item: None,
            });
        }
        _ => return None,
    };
    Some(Decl { name: name.text.clone(), kind, name_span: name.span, item_span: span, item: Some(n) })
}

fn push(uses: &mut Vec<Use>, ident: &Ident) {
    uses.push(Use { name: ident.text.clone(), span: ident.span });
}

fn uses_in(item: &Item, uses: &mut Vec<Use>) {
    match item {
        Item::World(world) => world.known.iter().for_each(|k| push(uses, &k.kind)),
        Item::Skill(skill) => skill.at.iter().chain(&skill.to).for_each(|i| push(uses, i)),
        Item::Robot(robot) => robot.skills.iter().for_each(|i| push(uses, i)),
        Item::Task(task) => task.params.iter().for_each(|p| push(uses, &p.kind)),
        Item::Mission(mission) => {
            for statement in &mission.statements {
                match statement {
                    Statement::Goal(formula) => formula_uses(formula, uses),
                    Statement::Rule(rule) => {
                        rule.observations.iter().for_each(|o| push(uses, &o.kind));
                        formula_uses(&rule.body, uses);
                    }
                    Statement::Priority(priority) => {
                        push(uses, &priority.high.task.name);
                        push(uses, &priority.low.task.name);
                    }
                    Statement::NeverTogether(tasks, _) => tasks.iter().for_each(|t| push(uses, &t.name)),
                    Statement::RawLtl(_) => {}
                }
            }
        }
        Item::Strategy(strategy) => {
            push(uses, &strategy.task.name);
            strategy.needs.iter().for_each(|i| push(uses, i));
            for subtask in &strategy.subtasks {
                if let SubtaskRobot::Type(robot) = &subtask.robot {
                    push(uses, robot);
                }
                push(uses, &subtask.skill);
                match &subtask.target {
                    Some(Target::Nearest(kind)) => push(uses, kind),
                    // A variable of the strategy, or a feature kind of the
                    // world: only the latter resolves to a declaration.
                    Some(Target::Name(name)) if !strategy.task.args.iter().any(|a| a.text == name.text) => {
                        push(uses, name)
                    }
                    _ => {}
                }
            }
        }
        Item::Import(_) | Item::Feature(_) | Item::Policy(_) | Item::Broken(_) => {}
    }
}

fn formula_uses(formula: &Formula, uses: &mut Vec<Use>) {
    // Formulas are at most `MAX_FORMULA_OPERATORS` deep (the parser's bound),
    // so recursion is safe.
    let mut tasks = Vec::new();
    formula_tasks(formula, &mut tasks);
    tasks.iter().for_each(|t| push(uses, &t.name));
}

/// The variables a rule binds (`fire f`), and their uses in its condition
/// (`f.size`, with the attribute) and its body (`extinguish(f)`).
fn rule_locals(rule: &ReactiveRule, out: &mut Vec<Local>) {
    let bound = |name: &str| rule.observations.iter().find(|o| o.var.text == name);
    for observation in &rule.observations {
        let (span, kind) = (observation.var.span, observation.kind.text.clone());
        out.push(Local { span, binding: span, kind, attribute: None });
    }
    for comparison in &rule.condition {
        if let Some(observation) = bound(&comparison.var.text) {
            let (binding, kind) = (observation.var.span, observation.kind.text.clone());
            out.push(Local { span: comparison.var.span, binding, kind: kind.clone(), attribute: None });
            let attribute = Some(comparison.attribute.text.clone());
            out.push(Local { span: comparison.attribute.span, binding, kind, attribute });
        }
    }
    let mut tasks = Vec::new();
    formula_tasks(&rule.body, &mut tasks);
    for arg in tasks.iter().flat_map(|t| &t.args) {
        if let Some(observation) = bound(&arg.text) {
            let (binding, kind) = (observation.var.span, observation.kind.text.clone());
            out.push(Local { span: arg.span, binding, kind, attribute: None });
        }
    }
    out.sort_by_key(|l| l.span.start);
}

fn formula_tasks<'f>(formula: &'f Formula, out: &mut Vec<&'f TaskRef>) {
    match &formula.kind {
        FormulaKind::Bool(_) => {}
        FormulaKind::Task(task) => out.push(task),
        FormulaKind::Unary(_, inner) => formula_tasks(inner, out),
        FormulaKind::Binary(_, left, right) => {
            formula_tasks(left, out);
            formula_tasks(right, out);
        }
    }
}
