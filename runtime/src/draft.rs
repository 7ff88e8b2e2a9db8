//! Natural-language missions: the model is asked for a `.dx` mission over a
//! fleet, the answer is compiled, and the compiler's diagnostics go back
//! until it checks clean (a bounded number of answers). The compiler is the
//! caller's (`check`), so this stays free of IO; a mission is only returned
//! once `check` accepted it, so nothing unchecked reaches the operator.

use dexter_llm::{LlmProvider, Message, Options, Request, Role};

use crate::generate::prompt::render;

pub const PROMPT: &str = include_str!("../prompts/draft.md");
pub const REPAIR: &str = include_str!("../prompts/draft_repair.md");

/// What the caller's compiler said of one answer.
pub enum Checked {
    Clean,
    /// The rendered diagnostics, sent back as they are.
    Errors(String),
}

/// One answer and what became of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Attempt {
    pub answer: u32,
    /// `None` when the answer checked clean.
    pub diagnostics: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Draft {
    /// The checked mission text.
    pub mission: String,
    pub attempts: Vec<Attempt>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum DraftError {
    /// The provider failed or the service refused.
    Provider(String),
    /// No answer checked clean; the last one's diagnostics are kept.
    NotClean { attempts: Vec<Attempt> },
}

/// Models often fence code; the fence is taken off, nothing else changed.
fn unfence(text: &str) -> String {
    format!("{}\n", crate::generate::answer::unfence(text.trim()).trim_end())
}

fn options() -> Options {
    Options { temperature: Some(0.0), timeout_ms: 120_000, ..Options::default() }
}

/// The first request of a draft (for cassettes written by hand).
pub fn first_request(text: &str, fleet: &str, import: &str) -> Request {
    let prompt = render(PROMPT, &[("fleet", fleet.trim()), ("text", text.trim()), ("import", import)]);
    Request { messages: vec![Message::new(Role::User, prompt)], options: options() }
}

/// Asks for a mission until `check` accepts one; at most `max_answers`.
/// `fleet` is the fleet file's text, `import` the path the mission must
/// import it by.
pub fn draft(
    provider: &mut dyn LlmProvider,
    text: &str,
    fleet: &str,
    import: &str,
    max_answers: u32,
    mut check: impl FnMut(&str) -> Checked,
) -> Result<Draft, DraftError> {
    let mut messages = first_request(text, fleet, import).messages;
    let mut attempts = Vec::new();
    for answer in 1..=max_answers.max(1) {
        let request = Request { messages: messages.clone(), options: options() };
        let completion = match provider.complete(&request) {
            Ok(Ok(completion)) => completion,
            Ok(Err(error)) => {
                return Err(DraftError::Provider(format!("the model's service refused: {error}")));
            }
            Err(error) => return Err(DraftError::Provider(error.to_string())),
        };
        let mission = unfence(&completion.content);
        match check(&mission) {
            Checked::Clean => {
                attempts.push(Attempt { answer, diagnostics: None });
                return Ok(Draft { mission, attempts });
            }
            Checked::Errors(diagnostics) => {
                messages.push(Message::new(Role::Assistant, completion.content));
                messages
                    .push(Message::new(Role::User, render(REPAIR, &[("diagnostics", diagnostics.trim())])));
                attempts.push(Attempt { answer, diagnostics: Some(diagnostics) });
            }
        }
    }
    Err(DraftError::NotClean { attempts })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::scripted::Scripted;

    #[test]
    fn diagnostics_go_back_until_the_mission_checks_clean() {
        let mut asked = Vec::new();
        let mut provider = Scripted::new(|r: &Request| {
            asked.push(r.messages.len());
            Ok(if r.messages.len() == 1 {
                "```dx\nbroken\n```".to_string()
            } else {
                "mission ok".to_string()
            })
        });
        let check = |m: &str| {
            if m == "mission ok\n" { Checked::Clean } else { Checked::Errors(format!("E0001 in {m}")) }
        };
        let draft = draft(&mut provider, "put out fires", "robot r {}", "fleet.dx", 3, check).unwrap();
        assert_eq!(draft.mission, "mission ok\n");
        assert_eq!(draft.attempts.len(), 2);
        assert_eq!(draft.attempts[0].diagnostics.as_deref(), Some("E0001 in broken\n"));
        assert_eq!(asked, [1, 3]);
    }

    #[test]
    fn a_mission_that_never_checks_is_not_returned() {
        let mut provider = Scripted::new(|_: &Request| Ok("still broken".to_string()));
        let result = draft(&mut provider, "x", "", "f.dx", 2, |_| Checked::Errors("E0001".into()));
        assert!(matches!(result, Err(DraftError::NotClean { attempts }) if attempts.len() == 2));
    }
}
