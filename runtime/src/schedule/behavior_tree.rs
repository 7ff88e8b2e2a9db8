//! A plan as behavior trees: each robot's local plan as one BehaviorTree.CPP
//! v4 tree, all in one document (Groot2 opens it; BehaviorTree.CPP registers
//! every tree of it and instantiates a robot's by its id).
//!
//! A robot's tree is a `Sequence`: for each of its subtasks in plan order,
//! a `MoveTo` its location (a robot goes at once, as the run sends it), the
//! waits that release it there, and a `RunSkill`.
//! The waits are the run's own release rules (see `run::execute`): the
//! subtasks of its strategy it comes `after` that another robot does,
//! finished; the tasks its task must follow, started (start-start) or
//! finished (end-start); the exclusion partners the plan puts first,
//! finished. Task waits stand before the first subtask of the task the robot
//! does. The node types are declared in `TreeNodesModel`, so Groot2 shows
//! their ports; a robot's executor implements them.

use std::fmt::Write as _;

use super::problem::Problem;
use super::solution::Plan;

/// The document for a plan; `title` goes in a comment at the top.
pub fn to_xml(problem: &Problem, plan: &Plan, title: &str) -> String {
    let mut robot_of = vec![usize::MAX; problem.subtasks.len()];
    let mut start = vec![f64::INFINITY; problem.subtasks.len()];
    for (r, entries) in plan.robots.iter().enumerate() {
        for &(j, s) in entries {
            robot_of[j] = r;
            start[j] = s;
        }
    }
    // When each task first starts in the plan: what exclusions are ordered by.
    let mut task_start = vec![f64::INFINITY; problem.tasks.len()];
    for (j, subtask) in problem.subtasks.iter().enumerate() {
        task_start[subtask.task] = task_start[subtask.task].min(start[j]);
    }
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(out, "<!-- {} -->", comment(title));
    out.push_str("<root BTCPP_format=\"4\">\n");
    for (r, robot) in problem.robots.iter().enumerate() {
        let _ = writeln!(out, "  <BehaviorTree ID=\"{}\">", attr(&robot.id));
        let entries = plan.robots.get(r).map(Vec::as_slice).unwrap_or(&[]);
        if entries.is_empty() {
            out.push_str("    <AlwaysSuccess name=\"idle\"/>\n");
        } else {
            out.push_str("    <Sequence>\n");
        }
        let mut tasks_begun: Vec<usize> = Vec::new();
        for &(j, at) in entries {
            let subtask = &problem.subtasks[j];
            let task = &problem.tasks[subtask.task];
            let [x, y] = subtask.location;
            let _ = writeln!(out, "      <MoveTo x=\"{x}\" y=\"{y}\"/>");
            if !tasks_begun.contains(&subtask.task) {
                tasks_begun.push(subtask.task);
                for &before in &task.start_after_start {
                    wait_task(&mut out, &problem.tasks[before].id, "started");
                }
                let mut finished: Vec<usize> = task.start_after_end.clone();
                // The partners the plan starts first; a tie goes by task order.
                let own = (task_start[subtask.task], subtask.task);
                finished.extend(task.excluded.iter().filter(|&&other| (task_start[other], other) < own));
                finished.sort_unstable();
                finished.dedup();
                for before in finished {
                    wait_task(&mut out, &problem.tasks[before].id, "finished");
                }
            }
            for &a in &subtask.after {
                if robot_of[a] != r {
                    let by = problem.robots.get(robot_of[a]).map_or("?", |r| r.id.as_str());
                    let _ = writeln!(
                        out,
                        "      <WaitSubtask subtask=\"{}\" robot=\"{}\" until=\"finished\"/>",
                        attr(&problem.subtasks[a].id),
                        attr(by)
                    );
                }
            }
            let _ = writeln!(
                out,
                "      <RunSkill skill=\"{}\" subtask=\"{}\" task=\"{}\" duration=\"{}\" planned_start=\"{:.3}\"/>",
                attr(&problem.skills[subtask.skill]),
                attr(&subtask.id),
                attr(&task.id),
                subtask.duration,
                at
            );
        }
        if !entries.is_empty() {
            out.push_str("    </Sequence>\n");
        }
        out.push_str("  </BehaviorTree>\n");
    }
    out.push_str(NODE_MODELS);
    out.push_str("</root>\n");
    out
}

fn wait_task(out: &mut String, task: &str, until: &str) {
    let _ = writeln!(out, "      <WaitTask task=\"{}\" until=\"{until}\"/>", attr(task));
}

const NODE_MODELS: &str = r#"  <TreeNodesModel>
    <Action ID="MoveTo">
      <input_port name="x" type="double">metres, east</input_port>
      <input_port name="y" type="double">metres, north</input_port>
    </Action>
    <Action ID="RunSkill">
      <input_port name="skill" type="std::string">the skill the robot performs</input_port>
      <input_port name="subtask" type="std::string">the subtask's id in the plan</input_port>
      <input_port name="task" type="std::string">the task instance it belongs to</input_port>
      <input_port name="duration" type="double">nominal seconds</input_port>
      <input_port name="planned_start" type="double">seconds from the plan's start</input_port>
    </Action>
    <Action ID="WaitSubtask">
      <input_port name="subtask" type="std::string">another robot's subtask</input_port>
      <input_port name="robot" type="std::string">the robot doing it</input_port>
      <input_port name="until" type="std::string">finished</input_port>
    </Action>
    <Action ID="WaitTask">
      <input_port name="task" type="std::string">a task instance</input_port>
      <input_port name="until" type="std::string">started or finished</input_port>
    </Action>
  </TreeNodesModel>
"#;

/// Text for an XML attribute value in double quotes.
fn attr(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 has no control characters, not even as references.
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// Text for a comment: no `--` inside.
fn comment(text: &str) -> String {
    text.replace("--", "- -")
}
