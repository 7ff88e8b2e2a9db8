//! The JSON answer of stage IV (and of the one-shot prompt), as written by
//! the model: strategies of subtasks that name robot types, skills, targets
//! and each other by string. Nothing here is checked beyond its shape;
//! `validate` resolves the names against the fleet model.

use serde::{Deserialize, Serialize};

/// The JSON Schema stage IV asks for (sent as a hint where the provider
/// supports it; the answer is checked by `validate` either way).
pub const SCHEMA: &str = include_str!("../../prompts/sequences.schema.json");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub strategies: Vec<AnswerStrategy>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnswerStrategy {
    #[serde(default)]
    pub description: String,
    pub subtasks: Vec<AnswerSubtask>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnswerSubtask {
    pub id: String,
    pub robot_type: String,
    pub skill: String,
    /// A feature type, `null` for wherever the robot is, or `[x, y]`.
    #[serde(default)]
    pub target: Option<AnswerTarget>,
    /// Another subtask's id, or `null`.
    #[serde(default)]
    pub same_robot_as: Option<String>,
    #[serde(default)]
    pub dependencies: Vec<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AnswerTarget {
    Feature(String),
    Position([f64; 2]),
}

/// Reads an answer. Models often wrap JSON in a Markdown code fence; the
/// fence is taken off, nothing else is forgiven. The error is serde's, with
/// line and column, worded for the model to act on.
pub fn parse(text: &str) -> Result<Answer, String> {
    let body = unfence(text.trim());
    serde_json::from_str::<Answer>(body)
        .map_err(|e| format!("the answer is not JSON of the requested form: {e}"))
}

/// The text inside a Markdown code fence, or the text itself.
pub fn unfence(text: &str) -> &str {
    let Some(rest) = text.strip_prefix("```") else {
        return text;
    };
    // Drop the info string (`json`) up to the end of the first line.
    let rest = rest.split_once('\n').map_or("", |(_, body)| body);
    rest.trim_end().strip_suffix("```").unwrap_or(rest).trim()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fenced_and_bare_answers_read_the_same() {
        let bare = r#"{"strategies": [{"description": "d", "subtasks": [
            {"id": "a", "robot_type": "r", "skill": "s", "target": "fire"},
            {"id": "b", "robot_type": "r", "skill": "s", "target": [1, 2], "same_robot_as": "a", "dependencies": ["a"]}]}]}"#;
        let fenced = format!("```json\n{bare}\n```");
        assert_eq!(parse(bare).unwrap(), parse(&fenced).unwrap());
        let answer = parse(bare).unwrap();
        let b = &answer.strategies[0].subtasks[1];
        assert_eq!(b.target, Some(AnswerTarget::Position([1.0, 2.0])));
        assert_eq!(b.same_robot_as.as_deref(), Some("a"));
    }

    #[test]
    fn malformed_answers_say_where() {
        let error = parse("{\"strategies\": [").unwrap_err();
        assert!(error.contains("line 1"), "{error}");
        let error = parse(r#"{"strategies": [{"subtasks": [{"id": "a"}]}]}"#).unwrap_err();
        assert!(error.contains("robot_type"), "{error}");
    }

    #[test]
    fn the_schema_is_json() {
        let schema: serde_json::Value = serde_json::from_str(SCHEMA).unwrap();
        assert_eq!(schema["required"][0], "strategies");
    }
}
