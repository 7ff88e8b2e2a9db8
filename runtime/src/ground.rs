//! From the layered DAG and a scene to an `mrta-sched/1` scheduling
//! problem: which task instances the scene calls for, and each strategy
//! grounded to feature instances.
//!
//! Task instances: the nominal tasks once each, and one instance per
//! binding of a reactive rule whose observations the scene has and whose
//! conditions hold (`on fire f => eventually extinguish(f)` gives one
//! `extinguish(fire_1)` per fire). Grounding a strategy is the scheduler's
//! choice, not the model's: for each feature type a strategy targets, the
//! two instances nearest the task's own feature (or the fleet, for a task
//! without one) are offered, and every combination (at most
//! [`MAX_GROUNDINGS`] per strategy) becomes an alternative strategy of the
//! instance, so the scheduler picks the reservoir with the least makespan.
//! A subtask without a target happens where its robot was (the subtask it
//! follows), at the end place of its skill (`to K`), or at the task's
//! feature.
//! Skills are qualified by robot type ([`typed_skill`]), so the scheduler
//! gives each subtask a robot of the type its strategy names.
//! Task relations: the task DAG's precedences and exclusions between every
//! pair of instances of the two types, and each `prioritize` between the
//! instances whose features meet its conditions.

use std::collections::{BTreeMap, BTreeSet};

use dexter_compiler::dag::{OTHER_TASK, RelationKind, TaskDag, TaskNode};
use dexter_compiler::model::{AttributeValue, Condition, Formula, Model, TaskId};
use dexter_compiler::syntax::CompareOp;

use crate::generate::layered::TaskRelation;
use crate::generate::{Target, TaskStrategies};
use crate::scene::{Site, SiteFeature};
use crate::schedule::problem::{
    Instance, PrecedenceKind, PrecedenceSpec, RobotSpec, StrategySpec, SubtaskSpec, TaskSpec,
};

/// Feature instances offered per targeted type.
pub const NEAREST: usize = 2;
/// Alternatives one strategy may become by grounding.
pub const MAX_GROUNDINGS: usize = 4;

/// One task to do in this scene.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct TaskInstance {
    pub task: TaskId,
    /// Index into the site's features of the instance's feature.
    pub feature: Option<usize>,
    /// `extinguish(fire_1)`, or the task's name.
    pub name: String,
}

/// The task DAG's relations between task types, by name.
pub fn relations(dag: &TaskDag) -> Vec<TaskRelation> {
    dag.graph
        .edge_indices()
        .filter_map(|e| {
            let (a, b) = dag.graph.edge_endpoints(e)?;
            let (from, to) = (&dag.graph[a], &dag.graph[b]);
            let kind = match dag.graph[e].kind {
                RelationKind::Precedence => "precedence",
                RelationKind::Exclusion => "exclusion",
                // Priorities are grounded from their conditions; together
                // means one instant, which no schedule of durations meets.
                RelationKind::Priority | RelationKind::Together => return None,
            };
            let plain = |n: &TaskNode| n.instance.is_none() && n.task != OTHER_TASK;
            (plain(from) && plain(to) && from.task != to.task).then(|| TaskRelation {
                from: from.task.clone(),
                to: to.task.clone(),
                kind: kind.into(),
            })
        })
        .collect()
}

/// One way a reactive rule holds in the scene: its observation variables
/// bound to site features (indices), and the task instances it asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RuleBinding {
    /// The rule, 0-based in the mission's order.
    pub rule: usize,
    pub features: Vec<usize>,
    pub tasks: Vec<TaskInstance>,
}

/// Every binding of every rule whose conditions hold, in rule then site
/// order.
pub fn rule_bindings(model: &Model, site: &Site) -> Vec<RuleBinding> {
    let Some(mission) = &model.mission else { return Vec::new() };
    let mut out = Vec::new();
    for (index, rule) in mission.rules.iter().enumerate() {
        let mut atoms = Vec::new();
        atoms_of(&rule.body, &mut atoms);
        for binding in bindings(site, &rule.observations) {
            if !rule.condition.iter().all(|c| holds(c, &binding, site)) {
                continue;
            }
            let tasks = atoms
                .iter()
                .map(|(task, args)| {
                    let declared = &model.tasks[task.0 as usize];
                    let feature = args.first().and_then(|var| binding.get(var.as_str()).copied());
                    let name = match feature {
                        Some(f) => format!("{}({})", declared.name, site.features[f].id),
                        None => declared.name.clone(),
                    };
                    TaskInstance { task: *task, feature, name }
                })
                .collect();
            let features =
                rule.observations.iter().filter_map(|(_, var)| binding.get(var.as_str()).copied()).collect();
            out.push(RuleBinding { rule: index, features, tasks });
        }
    }
    out
}

/// The task instances the scene calls for: `nominal` once each, then the
/// responses of every rule binding that holds, in site order.
pub fn instances(model: &Model, site: &Site, nominal: &[TaskId]) -> Vec<TaskInstance> {
    instances_of(model, nominal, &rule_bindings(model, site))
}

/// [`instances`] from bindings computed already.
pub fn instances_of(model: &Model, nominal: &[TaskId], bindings: &[RuleBinding]) -> Vec<TaskInstance> {
    let mut out = BTreeSet::new();
    for &task in nominal {
        out.insert(TaskInstance { task, feature: None, name: model.tasks[task.0 as usize].name.clone() });
    }
    for binding in bindings {
        out.extend(binding.tasks.iter().cloned());
    }
    // Sorted by task, then feature: the order of declarations and the site.
    out.into_iter().collect()
}

fn atoms_of(formula: &Formula, out: &mut Vec<(TaskId, Vec<String>)>) {
    match formula {
        Formula::Bool(_) => {}
        Formula::Task(atom) => out.push((atom.task, atom.args.clone())),
        Formula::Not(a) | Formula::Next(a) | Formula::Always(a) | Formula::Eventually(a) => atoms_of(a, out),
        Formula::And(a, b)
        | Formula::Or(a, b)
        | Formula::Implies(a, b)
        | Formula::Equiv(a, b)
        | Formula::Until(a, b)
        | Formula::Release(a, b)
        | Formula::WeakUntil(a, b)
        | Formula::StrongRelease(a, b) => {
            atoms_of(a, out);
            atoms_of(b, out);
        }
    }
}

/// Every assignment of site features to a rule's observation variables.
fn bindings<'a>(site: &Site, observations: &'a [(String, String)]) -> Vec<BTreeMap<&'a str, usize>> {
    let mut all = vec![BTreeMap::new()];
    for (kind, var) in observations {
        let candidates: Vec<usize> =
            (0..site.features.len()).filter(|&i| site.features[i].kind == *kind).collect();
        all = all
            .into_iter()
            .flat_map(|b| {
                candidates.iter().map(move |&i| {
                    let mut b = b.clone();
                    b.insert(var.as_str(), i);
                    b
                })
            })
            .collect();
    }
    all
}

fn holds(condition: &Condition, binding: &BTreeMap<&str, usize>, site: &Site) -> bool {
    let Some(&f) = binding.get(condition.var.as_str()) else { return false };
    feature_meets(&site.features[f], condition)
}

/// Whether some `prioritize` clause ranks the instance: its task is that
/// of a class, and its feature meets the class's conditions.
pub fn ranked(model: &Model, site: &Site, instance: &TaskInstance) -> bool {
    let Some(mission) = &model.mission else { return false };
    let meets = |class: &dexter_compiler::model::TaskClass| {
        class.task == instance.task
            && instance.feature.map_or(class.condition.is_empty(), |f| {
                class.condition.iter().all(|c| feature_meets(&site.features[f], c))
            })
    };
    mission.priorities.iter().any(|p| meets(&p.high) || meets(&p.low))
}

/// An absent attribute meets no condition: an unknown severity is not
/// `severe`.
fn feature_meets(feature: &SiteFeature, condition: &Condition) -> bool {
    let Some(value) = feature.attributes.get(&condition.attribute) else { return false };
    let ordering = match (&condition.value, value) {
        (AttributeValue::Number(want), v) => v.as_f64().and_then(|x| x.partial_cmp(want)),
        (AttributeValue::Bool(want), serde_json::Value::Bool(b)) => Some(b.cmp(want)),
        (AttributeValue::Variant(want), serde_json::Value::String(s)) => {
            // Variants are only equal or not.
            if s == want { Some(std::cmp::Ordering::Equal) } else { None }
        }
        _ => None,
    };
    use std::cmp::Ordering::*;
    match (condition.op, ordering) {
        (CompareOp::Eq, o) => o == Some(Equal),
        (CompareOp::Ne, o) => o != Some(Equal),
        (CompareOp::Lt, o) => o == Some(Less),
        (CompareOp::Le, o) => matches!(o, Some(Less | Equal)),
        (CompareOp::Gt, o) => o == Some(Greater),
        (CompareOp::Ge, o) => matches!(o, Some(Greater | Equal)),
    }
}

/// The problem, and the task instances that could not be planned (no
/// strategy applies, or a targeted feature type has no instance).
#[derive(Clone, Debug)]
pub struct Grounding {
    pub instance: Instance,
    /// The task instance of each task of `instance`, in order.
    pub tasks: Vec<TaskInstance>,
    pub unplanned: Vec<(TaskInstance, String)>,
}

/// A strategy names the robot type of each subtask, and `mrta-sched/1`
/// only matches skills: so a skill is offered, and asked for, together with
/// its robot type (`suppression_uav/spray_water`).
pub fn typed_skill(robot_type: &str, skill: &str) -> String {
    format!("{robot_type}/{skill}")
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

pub fn ground(
    model: &Model,
    site: &Site,
    strategies: &[TaskStrategies],
    tasks: &[TaskInstance],
    relations: &[TaskRelation],
) -> Grounding {
    let robots: Vec<RobotSpec> = site
        .robots
        .iter()
        .filter_map(|r| {
            let declared = model.robots.iter().find(|t| t.name == r.robot_type)?;
            Some(RobotSpec {
                id: r.id.clone(),
                start: r.position,
                speed: declared.speed,
                skills: declared
                    .skills
                    .iter()
                    .map(|s| typed_skill(&declared.name, &model.skills[s.0 as usize].name))
                    .collect(),
            })
        })
        .collect();
    let centre = if robots.is_empty() {
        [0.0, 0.0]
    } else {
        let n = robots.len() as f64;
        [
            robots.iter().map(|r| r.start[0]).sum::<f64>() / n,
            robots.iter().map(|r| r.start[1]).sum::<f64>() / n,
        ]
    };
    let mut specs = Vec::new();
    let mut planned = Vec::new();
    let mut unplanned = Vec::new();
    for instance in tasks {
        let name = &model.tasks[instance.task.0 as usize].name;
        let Some(generated) = strategies.iter().find(|s| s.task == *name) else {
            unplanned.push((instance.clone(), "no strategies were generated for it".into()));
            continue;
        };
        let anchor = instance.feature.map_or(centre, |f| site.features[f].position);
        let mut alternatives = Vec::new();
        for (index, strategy) in generated.strategies.iter().enumerate() {
            alternatives.extend(ground_strategy(model, site, instance, index, strategy, anchor));
        }
        if alternatives.is_empty() {
            let why = if generated.strategies.is_empty() {
                "no strategy applies in this scene"
            } else {
                "every strategy targets a feature type with no instance"
            };
            unplanned.push((instance.clone(), why.into()));
            continue;
        }
        specs.push(TaskSpec { id: instance.name.clone(), strategies: alternatives });
        planned.push(instance.clone());
    }
    let mut precedences = BTreeSet::new();
    let mut exclusions = BTreeSet::new();
    let type_of = |i: usize| &model.tasks[planned[i].task.0 as usize].name;
    for relation in relations {
        for a in (0..planned.len()).filter(|&a| *type_of(a) == relation.from) {
            for b in (0..planned.len()).filter(|&b| *type_of(b) == relation.to && b != a) {
                match relation.kind.as_str() {
                    "precedence" => {
                        precedences.insert((a, b));
                    }
                    "exclusion" => {
                        exclusions.insert((a.min(b), a.max(b)));
                    }
                    _ => {}
                }
            }
        }
    }
    if let Some(mission) = &model.mission {
        for priority in &mission.priorities {
            let meets = |i: usize, class: &dexter_compiler::model::TaskClass| {
                planned[i].task == class.task
                    && planned[i].feature.map_or(class.condition.is_empty(), |f| {
                        class.condition.iter().all(|c| feature_meets(&site.features[f], c))
                    })
            };
            for a in (0..planned.len()).filter(|&a| meets(a, &priority.high)) {
                for b in (0..planned.len()).filter(|&b| b != a && meets(b, &priority.low)) {
                    precedences.insert((a, b));
                }
            }
        }
    }
    let instance = Instance {
        format: "mrta-sched/1".into(),
        name: "dexterc plan".into(),
        robots,
        tasks: specs,
        task_precedences: precedences
            .into_iter()
            .map(|(before, after)| PrecedenceSpec { before, after, kind: PrecedenceKind::StartStart })
            .collect(),
        task_exclusions: exclusions.into_iter().map(|(a, b)| [a, b]).collect(),
        meta: None,
    };
    Grounding { instance, tasks: planned, unplanned }
}

/// The alternatives one strategy becomes: one per combination of the
/// nearest instances of the feature types it targets.
fn ground_strategy(
    model: &Model,
    site: &Site,
    instance: &TaskInstance,
    index: usize,
    strategy: &crate::generate::Strategy,
    anchor: [f64; 2],
) -> Vec<StrategySpec> {
    let skill_of = |name: &str| model.skills.iter().find(|k| k.name == name);
    let mut kinds: Vec<String> = Vec::new();
    for sub in &strategy.subtasks {
        let kind = match &sub.target {
            Target::Feature(kind) => Some(kind.clone()),
            Target::None => skill_of(&sub.skill).and_then(|k| k.to.clone()),
            _ => None,
        };
        if let Some(kind) = kind
            && !kinds.contains(&kind)
        {
            kinds.push(kind);
        }
    }
    let mut choices: Vec<Vec<(String, usize)>> = vec![Vec::new()];
    for kind in &kinds {
        let mut near: Vec<usize> =
            (0..site.features.len()).filter(|&i| site.features[i].kind == *kind).collect();
        near.sort_by(|&a, &b| {
            distance(site.features[a].position, anchor)
                .total_cmp(&distance(site.features[b].position, anchor))
        });
        near.truncate(NEAREST);
        choices = choices
            .into_iter()
            .flat_map(|c| {
                near.iter().map(move |&i| {
                    let mut c = c.clone();
                    c.push((kind.clone(), i));
                    c
                })
            })
            .take(MAX_GROUNDINGS)
            .collect();
    }
    let n = strategy.subtasks.len();
    choices
        .into_iter()
        .map(|choice| {
            let at = |kind: &str| choice.iter().find(|(k, _)| k == kind).map(|&(_, i)| &site.features[i]);
            let suffix: Vec<&str> = choice.iter().map(|&(_, i)| site.features[i].id.as_str()).collect();
            let mut locations: Vec<Option<[f64; 2]>> = vec![None; n];
            // Resolve in rounds: a subtask without a place takes its
            // predecessor's, which may itself be resolved in a later round.
            for _ in 0..=n {
                for (i, sub) in strategy.subtasks.iter().enumerate() {
                    if locations[i].is_some() {
                        continue;
                    }
                    locations[i] = match &sub.target {
                        Target::Instance => Some(anchor),
                        Target::Position(p) => Some(*p),
                        Target::Feature(kind) => at(kind).map(|f| f.position),
                        Target::None => match skill_of(&sub.skill).and_then(|k| k.to.as_deref()) {
                            Some(kind) => at(kind).map(|f| f.position),
                            None => match sub.same_robot_as.or(sub.after.first().copied()) {
                                Some(j) => locations[j],
                                None => Some(anchor),
                            },
                        },
                    };
                }
            }
            let subtasks = strategy
                .subtasks
                .iter()
                .enumerate()
                .map(|(i, sub)| SubtaskSpec {
                    id: format!(
                        "{}/{}{}/{}",
                        instance.name,
                        index + 1,
                        if suffix.is_empty() { String::new() } else { format!("[{}]", suffix.join(",")) },
                        sub.id
                    ),
                    skill: typed_skill(&sub.robot_type, &sub.skill),
                    duration: skill_of(&sub.skill).map_or(0.0, |k| k.duration),
                    location: locations[i].unwrap_or(anchor),
                    after: sub.after.clone(),
                    same_robot_as: sub.same_robot_as.into_iter().collect(),
                })
                .collect();
            let label = if strategy.description.is_empty() {
                format!("strategy {}", index + 1)
            } else {
                strategy.description.clone()
            };
            let id = if suffix.is_empty() { label } else { format!("{label} [{}]", suffix.join(", ")) };
            StrategySpec { id, subtasks }
        })
        .collect()
}
