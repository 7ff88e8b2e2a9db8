//! The scene: what the fleet knows of the site at one moment, the robots
//! (type, position) and the feature instances found so far (kind, position,
//! attributes). The `dexter-scene/1` file is what `dexterc plan` reads; it
//! is checked against the fleet model into a [`Site`], which also holds the
//! features the mission's `world` declares as known.
//!
//! Checking never panics and reports every mistake at once, each naming the
//! robot or feature by index and id.

use std::collections::{BTreeMap, BTreeSet};

use dexter_compiler::model::{AttributeType, Model};
use serde::{Deserialize, Serialize};

pub const FORMAT: &str = "dexter-scene/1";

/// A `dexter-scene/1` document, as written.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub format: String,
    #[serde(default)]
    pub name: String,
    /// The robots and where they are; left out, the fleet's robots at their
    /// start positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robots: Option<Vec<SceneRobot>>,
    /// Feature instances found so far (those of the world are added).
    #[serde(default)]
    pub features: Vec<SceneFeature>,
    /// Free-text news and feedback for the context analysis.
    #[serde(default)]
    pub news: Vec<String>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRobot {
    pub id: String,
    #[serde(rename = "type")]
    pub robot_type: String,
    pub position: [f64; 2],
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFeature {
    pub id: String,
    pub kind: String,
    pub position: [f64; 2],
    #[serde(default)]
    pub attributes: BTreeMap<String, serde_json::Value>,
}

/// One robot of the site.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteRobot {
    pub id: String,
    pub robot_type: String,
    pub position: [f64; 2],
}

/// One feature instance of the site.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteFeature {
    pub id: String,
    pub kind: String,
    pub position: [f64; 2],
    pub attributes: BTreeMap<String, serde_json::Value>,
    /// Declared by the mission's `world` rather than found.
    pub known: bool,
}

/// The checked scene together with the world's known features.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Site {
    pub robots: Vec<SiteRobot>,
    pub features: Vec<SiteFeature>,
    pub news: Vec<String>,
}

impl Site {
    /// The feature kinds with at least one instance, sorted.
    pub fn kinds(&self) -> BTreeSet<&str> {
        self.features.iter().map(|f| f.kind.as_str()).collect()
    }

    pub fn instances<'a>(&'a self, kind: &'a str) -> impl Iterator<Item = &'a SiteFeature> + 'a {
        self.features.iter().filter(move |f| f.kind == kind)
    }

    /// The site before anything is found: the fleet at its starts and the
    /// world's known features.
    pub fn initial(model: &Model) -> Site {
        let empty = Scene { format: FORMAT.into(), ..Scene::default() };
        // An empty scene names nothing, so it cannot be wrong.
        empty.check(model).unwrap_or_default()
    }
}

impl Scene {
    pub fn parse(text: &str) -> Result<Scene, String> {
        let scene: Scene = serde_json::from_str(text).map_err(|e| format!("not a scene: {e}"))?;
        if scene.format != FORMAT {
            return Err(format!("format is `{}`, expected `{FORMAT}`", scene.format));
        }
        Ok(scene)
    }

    /// Checks the scene against the fleet model: robot types and feature
    /// kinds declared, positions finite and inside the world, ids unique,
    /// attributes declared with values of their type.
    pub fn check(&self, model: &Model) -> Result<Site, Vec<String>> {
        let mut errors = Vec::new();
        let mut ids = BTreeSet::new();
        let mut site = Site { news: self.news.clone(), ..Site::default() };
        let inside = |what: &str, p: [f64; 2], errors: &mut Vec<String>| {
            if !p.iter().all(|c| c.is_finite()) {
                errors.push(format!("{what}: the position is not finite"));
            } else if let Some(world) = &model.world
                && (p[0] < 0.0 || p[1] < 0.0 || p[0] > world.width || p[1] > world.height)
            {
                errors.push(format!(
                    "{what}: ({}, {}) is outside the world ({} m x {} m)",
                    p[0], p[1], world.width, world.height
                ));
            }
        };
        match &self.robots {
            None => {
                for robot in &model.robots {
                    for (i, start) in robot.starts.iter().enumerate() {
                        site.robots.push(SiteRobot {
                            id: format!("{}_{}", robot.name, i + 1),
                            robot_type: robot.name.clone(),
                            position: [start.0, start.1],
                        });
                    }
                }
            }
            Some(robots) => {
                for (i, robot) in robots.iter().enumerate() {
                    let what = format!("robot {} (`{}`)", i + 1, robot.id);
                    if !ids.insert(robot.id.clone()) {
                        errors.push(format!("{what}: the id is used twice"));
                    }
                    if !model.robots.iter().any(|r| r.name == robot.robot_type) {
                        errors.push(format!(
                            "{what}: unknown robot type `{}`; the fleet has {}",
                            robot.robot_type,
                            list(model.robots.iter().map(|r| r.name.as_str()))
                        ));
                    }
                    inside(&what, robot.position, &mut errors);
                    site.robots.push(SiteRobot {
                        id: robot.id.clone(),
                        robot_type: robot.robot_type.clone(),
                        position: robot.position,
                    });
                }
            }
        }
        if let Some(world) = &model.world {
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            for known in &world.known {
                let n = counts.entry(&known.kind).or_default();
                *n += 1;
                let attributes = known
                    .attributes
                    .iter()
                    .map(|(name, value)| (name.clone(), attribute_json(value)))
                    .collect();
                site.features.push(SiteFeature {
                    id: format!("{}_{n}", known.kind),
                    kind: known.kind.clone(),
                    position: [known.position.0, known.position.1],
                    attributes,
                    known: true,
                });
            }
        }
        for feature in &site.features {
            ids.insert(feature.id.clone());
        }
        for (i, feature) in self.features.iter().enumerate() {
            let what = format!("feature {} (`{}`)", i + 1, feature.id);
            if !ids.insert(feature.id.clone()) {
                errors.push(format!("{what}: the id is used twice (the world's known features are numbered `kind_1`, `kind_2`, ...)"));
            }
            inside(&what, feature.position, &mut errors);
            match model.features.iter().find(|f| f.name == feature.kind) {
                None => errors.push(format!(
                    "{what}: unknown feature kind `{}`; the mission declares {}",
                    feature.kind,
                    list(model.features.iter().map(|f| f.name.as_str()))
                )),
                Some(declared) => {
                    for (name, value) in &feature.attributes {
                        match declared.attributes.iter().find(|a| &a.name == name) {
                            None => {
                                errors.push(format!("{what}: `{}` has no attribute `{name}`", feature.kind))
                            }
                            Some(attribute) => {
                                if let Err(expected) = value_fits(&attribute.ty, value) {
                                    errors.push(format!(
                                        "{what}: attribute `{name}` is {value}, expected {expected}"
                                    ));
                                }
                            }
                        }
                    }
                }
            }
            site.features.push(SiteFeature {
                id: feature.id.clone(),
                kind: feature.kind.clone(),
                position: feature.position,
                attributes: feature.attributes.clone(),
                known: false,
            });
        }
        if errors.is_empty() { Ok(site) } else { Err(errors) }
    }
}

fn list<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let names: Vec<String> = names.map(|n| format!("`{n}`")).collect();
    if names.is_empty() { "none".into() } else { names.join(", ") }
}

/// Attribute values in a scene are JSON: a string for an enumeration
/// variant, a boolean, or a number in SI units (m, s, m/s).
fn value_fits(ty: &AttributeType, value: &serde_json::Value) -> Result<(), String> {
    let fits = match ty {
        AttributeType::Enum(variants) => value.as_str().is_some_and(|v| variants.iter().any(|w| w == v)),
        AttributeType::Bool => value.is_boolean(),
        AttributeType::Int => value.is_i64() || value.is_u64(),
        AttributeType::Number | AttributeType::Length | AttributeType::Duration | AttributeType::Speed => {
            value.as_f64().is_some_and(f64::is_finite)
        }
    };
    if fits {
        return Ok(());
    }
    Err(match ty {
        AttributeType::Enum(variants) => format!("one of {}", list(variants.iter().map(String::as_str))),
        AttributeType::Bool => "true or false".into(),
        AttributeType::Int => "a whole number".into(),
        _ => "a number in SI units".into(),
    })
}

fn attribute_json(value: &dexter_compiler::model::AttributeValue) -> serde_json::Value {
    use dexter_compiler::model::AttributeValue;
    match value {
        AttributeValue::Bool(b) => serde_json::Value::Bool(*b),
        AttributeValue::Number(n) => {
            serde_json::Number::from_f64(*n).map_or(serde_json::Value::Null, Into::into)
        }
        AttributeValue::Variant(v) => serde_json::Value::String(v.clone()),
    }
}
