//! The policy: which modules each event kind re-runs, the delay threshold,
//! the verification gates and the LLM budget. Unsaid entries keep the
//! paper's defaults.

use super::Checker;
use super::names::said_twice;
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{EventKind, Gate, Module, Policy};
use crate::source::{FileId, Span};
use crate::syntax::{self, EventPhrase, Ident, Item, PolicyEntry};
use crate::units::Dimension;

impl Checker<'_> {
    pub(super) fn policy(&mut self, items: &[(FileId, &Item)]) {
        let policies: Vec<&syntax::Policy> = items
            .iter()
            .filter_map(|(_, item)| if let Item::Policy(p) = item { Some(p) } else { None })
            .collect();
        let head = |p: &syntax::Policy| Span::new(p.span.file, p.span.start, p.span.start + "policy".len());
        for extra in policies.iter().skip(1) {
            self.push(said_twice(head(extra), head(policies[0]), "a policy"));
        }
        let Some(policy) = policies.first() else {
            return;
        };
        let mut out = Policy::default();
        let mut said: Vec<(EventKind, Span)> = Vec::new();
        let mut verify_span: Option<Span> = None;
        let mut budget_span: Option<Span> = None;
        for entry in &policy.entries {
            match entry {
                PolicyEntry::On { event, modules, .. } => {
                    let (kind, span) = match event {
                        EventPhrase::Delay(quantity, span) => {
                            if let Some(seconds) =
                                self.positive(quantity, Dimension::Duration, "the delay threshold")
                            {
                                out.delay_threshold = seconds;
                            }
                            (EventKind::SubtaskDelay, *span)
                        }
                        EventPhrase::Words(words, span) => match self.event_kind(words, *span) {
                            Some(kind) => (kind, *span),
                            None => continue,
                        },
                    };
                    if let Some((_, first)) = said.iter().find(|(k, _)| *k == kind) {
                        let text = self.ws.sources.text(span).to_string();
                        self.push(said_twice(span, *first, &format!("event `{text}`")));
                        continue;
                    }
                    said.push((kind, span));
                    let modules: Vec<Module> = self
                        .once_each(modules, "module")
                        .into_iter()
                        .filter_map(|m| self.module(m))
                        .collect();
                    if let Some(slot) = out.events.iter_mut().find(|(k, _)| *k == kind) {
                        slot.1 = modules;
                    }
                }
                PolicyEntry::Verify { gates, span } => {
                    if let Some(first) = verify_span {
                        self.push(said_twice(*span, first, "`verify`"));
                        continue;
                    }
                    verify_span = Some(*span);
                    out.verify =
                        self.once_each(gates, "gate").into_iter().filter_map(|g| self.gate(g)).collect();
                }
                PolicyEntry::Budget { queries, span } => {
                    if let Some(first) = budget_span {
                        self.push(said_twice(*span, first, "`llm budget`"));
                        continue;
                    }
                    budget_span = Some(*span);
                    out.llm_budget = self.positive_count(queries, "the LLM budget");
                }
            }
        }
        self.model.policy = out;
    }

    fn event_kind(&mut self, words: &[Ident], span: Span) -> Option<EventKind> {
        let phrase = words.iter().map(|w| w.text.as_str()).collect::<Vec<_>>().join(" ");
        let phrases = EventKind::ALL.iter().filter(|(kind, _)| *kind != EventKind::SubtaskDelay);
        if let Some((kind, _)) = phrases.clone().find(|(_, text)| *text == phrase) {
            return Some(*kind);
        }
        let phrases = phrases.map(|(_, text)| *text);
        let mut diagnostic = Diagnostic::new(
            Code::UnknownEvent,
            span,
            format!("unknown event kind `{phrase}`"),
            "not an event kind",
        );
        diagnostic = match crate::suggest::closest(&phrase, phrases) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None => diagnostic.with_help(
                "events are: new task instance, new priority instance, new task type, new feature type, new feature instance, delay over <duration>, subtask status, robot failure",
            ),
        };
        self.push(diagnostic);
        None
    }

    fn module(&mut self, name: &Ident) -> Option<Module> {
        let found = Module::ALL.iter().find(|(_, text)| *text == name.text).map(|(m, _)| *m);
        if found.is_none() {
            self.unknown_module(name, Module::ALL.iter().map(|(_, t)| *t).collect(), "modules");
        }
        found
    }

    fn gate(&mut self, name: &Ident) -> Option<Gate> {
        let found = Gate::ALL.iter().find(|(_, text)| *text == name.text).map(|(g, _)| *g);
        if found.is_none() {
            self.unknown_module(name, Gate::ALL.iter().map(|(_, t)| *t).collect(), "verification gates");
        }
        found
    }

    fn unknown_module(&mut self, name: &Ident, known: Vec<&str>, what: &str) {
        let mut diagnostic = Diagnostic::new(
            Code::UnknownModule,
            name.span,
            format!("unknown module `{}`", name.text),
            "not a module",
        );
        diagnostic = match crate::suggest::closest(&name.text, known.iter().copied()) {
            Some(close) => {
                diagnostic.with_help(format!("did you mean `{close}`? {what} are {}", known.join(", ")))
            }
            None => diagnostic.with_help(format!("{what} are {}", known.join(", "))),
        };
        self.push(diagnostic);
    }
}
