//! REP-2016 type hashes (`RIHS01_` and a SHA-256) worked out from `.msg`
//! files. `rmw_zenoh` puts a topic's type hash in its data key, and a C++
//! or Python node subscribes on the key with the hash its own build
//! computed: a publisher whose hash differs is never heard. `ros2-client`
//! 0.12 knows the hashes of a few built-in types only, so the
//! `dexter_msgs` ones are computed here, from the same files a robot's
//! colcon workspace builds.
//!
//! The hash is over a JSON text of the type's description: its fields'
//! names and types (no comments, constants or default values), then the
//! description of every type it nests, directly or not, sorted by name.
//! The text's spacing and key order are part of the hash, as Python's
//! `json.dumps` writes them with `separators=(", ", ": ")`.

use std::collections::BTreeMap;
use std::fmt::Write;

use sha2::{Digest, Sha256};

/// The package's message files, as the repository ships them.
const DEXTER_MSGS: &[(&str, &str)] = &[
    ("Command", include_str!("../../../dexter_msgs/msg/Command.msg")),
    ("Detection", include_str!("../../../dexter_msgs/msg/Detection.msg")),
    ("Plan", include_str!("../../../dexter_msgs/msg/Plan.msg")),
    ("Refusal", include_str!("../../../dexter_msgs/msg/Refusal.msg")),
    ("Run", include_str!("../../../dexter_msgs/msg/Run.msg")),
    ("Status", include_str!("../../../dexter_msgs/msg/Status.msg")),
    ("SubtaskState", include_str!("../../../dexter_msgs/msg/SubtaskState.msg")),
];

/// The hash of `dexter_msgs/msg/{kind}`.
pub fn dexter_msgs(kind: &str) -> Result<String, String> {
    rihs01(&format!("dexter_msgs/msg/{kind}"), &dexter_msgs_text)
}

fn dexter_msgs_text(name: &str) -> Option<String> {
    let kind = name.strip_prefix("dexter_msgs/msg/")?;
    DEXTER_MSGS.iter().find(|(k, _)| *k == kind).map(|(_, text)| text.to_string())
}

/// The hash of the message type `name` (`package/msg/Type`), each type's
/// `.msg` text found by `text`.
pub fn rihs01(name: &str, text: &dyn Fn(&str) -> Option<String>) -> Result<String, String> {
    let digest = Sha256::digest(hashed_json(name, text)?.as_bytes());
    let mut hash = String::from("RIHS01_");
    for byte in digest {
        let _ = write!(hash, "{byte:02x}");
    }
    Ok(hash)
}

/// The JSON text the hash is taken over.
pub fn hashed_json(name: &str, text: &dyn Fn(&str) -> Option<String>) -> Result<String, String> {
    let mut described = BTreeMap::new();
    let mut waiting = vec![name.to_string()];
    while let Some(next) = waiting.pop() {
        if described.contains_key(&next) {
            continue;
        }
        let source = text(&next).ok_or_else(|| format!("no .msg file for `{next}`"))?;
        let fields = fields(&next, &source)?;
        for nested in fields.iter().filter_map(|f| f.nested.as_ref()) {
            if !described.contains_key(nested) && text(nested).is_none() {
                return Err(format!("{next} uses `{nested}`, which has no .msg file"));
            }
            waiting.push(nested.clone());
        }
        described.insert(next, fields);
    }
    let mut json = String::from("{\"type_description\": ");
    describe(&mut json, name, &described[name]);
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, (referenced, fields)) in described.iter().filter(|(n, _)| *n != name).enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        describe(&mut json, referenced, fields);
    }
    json.push_str("]}");
    Ok(json)
}

fn describe(json: &mut String, name: &str, fields: &[Field]) {
    let _ = write!(json, "{{\"type_name\": \"{name}\", \"fields\": [");
    for (i, f) in fields.iter().enumerate() {
        let _ = write!(
            json,
            "{}{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \
             \"nested_type_name\": \"{}\"}}}}",
            if i > 0 { ", " } else { "" },
            f.name,
            f.type_id,
            f.capacity,
            f.string_capacity,
            f.nested.as_deref().unwrap_or(""),
        );
    }
    json.push_str("]}");
}

/// One field as the description names it.
struct Field {
    name: String,
    /// `type_description_interfaces/FieldType`'s id: the element type's,
    /// plus 48 for an array, 96 for a bounded and 144 for an unbounded
    /// sequence.
    type_id: u32,
    /// An array's length or a bounded sequence's bound.
    capacity: u64,
    /// A bounded string's bound.
    string_capacity: u64,
    /// A nested message's full name.
    nested: Option<String>,
}

/// The ids of `type_description_interfaces/FieldType`.
const NESTED: u32 = 1;
const BOUNDED_STRING: u32 = 21;
const BOUNDED_WSTRING: u32 = 22;
const ARRAY: u32 = 48;
const BOUNDED_SEQUENCE: u32 = 96;
const UNBOUNDED_SEQUENCE: u32 = 144;

fn primitive(name: &str) -> Option<u32> {
    Some(match name {
        "int8" => 2,
        // `char` is the old spelling of `uint8`.
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// The fields of `name`'s `.msg` text, in order. A message with none gets
/// the one placeholder field every ROS 2 generator gives it.
fn fields(name: &str, source: &str) -> Result<Vec<Field>, String> {
    let package = name.split('/').next().unwrap_or_default();
    let mut fields = Vec::new();
    for (number, line) in source.lines().enumerate() {
        let line = line.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let Some((kind, rest)) = line.split_once(char::is_whitespace) else {
            return Err(format!("{name}, line {}: `{line}` is not `type name`", number + 1));
        };
        // `type NAME=value` (spaces allowed around `=`) is a constant, not part
        // of the description; after a field's name comes its default value.
        if rest.split_once('=').is_some_and(|(before, _)| !before.trim().contains(char::is_whitespace)) {
            continue;
        }
        let field = rest.split_whitespace().next().unwrap_or_default();
        let field_line = |why: &str| format!("{name}, line {}: {why} in `{line}`", number + 1);
        let (element, mut type_id, capacity) = match kind.split_once('[') {
            None => (kind, 0, 0),
            Some((element, bound)) => {
                let bound = bound.strip_suffix(']').ok_or_else(|| field_line("an unclosed `[`"))?;
                let size = |digits: &str| digits.parse::<u64>().map_err(|_| field_line("a bad array size"));
                match bound {
                    "" => (element, UNBOUNDED_SEQUENCE, 0),
                    _ => match bound.strip_prefix("<=") {
                        Some(digits) => (element, BOUNDED_SEQUENCE, size(digits)?),
                        None => (element, ARRAY, size(bound)?),
                    },
                }
            }
        };
        let mut string_capacity = 0;
        let mut nested = None;
        if let Some((string, bound)) = element.split_once("<=") {
            type_id += match string {
                "string" => BOUNDED_STRING,
                "wstring" => BOUNDED_WSTRING,
                _ => return Err(field_line("a bound on a type that is not a string")),
            };
            string_capacity = bound.parse().map_err(|_| field_line("a bad string bound"))?;
        } else if let Some(id) = primitive(element) {
            type_id += id;
        } else {
            type_id += NESTED;
            nested = Some(match element.split_once('/') {
                Some((other, kind)) => format!("{other}/msg/{kind}"),
                None => format!("{package}/msg/{element}"),
            });
        }
        fields.push(Field { name: field.to_string(), type_id, capacity, string_capacity, nested });
    }
    if fields.is_empty() {
        fields.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            type_id: 3,
            capacity: 0,
            string_capacity: 0,
            nested: None,
        });
    }
    Ok(fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Message files by full name, as a test gives them.
    fn files(files: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let files: BTreeMap<String, String> =
            files.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
        move |name| files.get(name).cloned()
    }

    // The two published hashes below are what ROS 2 Jazzy's own generator
    // gives (its installed `share/*/msg/*.json`), as robots and bridges in
    // the field use them in their keys: an oracle apart from this code.

    #[test]
    fn std_msgs_string_has_its_published_hash() {
        let text =
            files(&[("std_msgs/msg/String", "# This was originally provided as an example.\nstring data\n")]);
        assert_eq!(
            hashed_json("std_msgs/msg/String", &text).unwrap(),
            "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": [{\"name\": \"data\", \
             \"type\": {\"type_id\": 17, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
        assert_eq!(
            rihs01("std_msgs/msg/String", &text).unwrap(),
            "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
    }

    #[test]
    fn a_nesting_type_has_its_published_hash() {
        let text = files(&[
            ("geometry_msgs/msg/Twist", "# velocity\n\nVector3  linear\nVector3  angular\n"),
            ("geometry_msgs/msg/Vector3", "# a vector\nfloat64 x\nfloat64 y\nfloat64 z\n"),
        ]);
        assert_eq!(
            rihs01("geometry_msgs/msg/Twist", &text).unwrap(),
            "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
    }

    #[test]
    fn a_type_nesting_one_of_another_package_has_its_published_hash() {
        let text = files(&[
            (
                "rcl_interfaces/msg/Log",
                "##\n## Severity level constants\n##\nbyte DEBUG=10\nbyte INFO=20\n\n\
                 # Timestamp when this message was generated by the node.\nbuiltin_interfaces/Time stamp\n\
                 uint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line\n",
            ),
            ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
        ]);
        assert_eq!(
            rihs01("rcl_interfaces/msg/Log", &text).unwrap(),
            "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac"
        );
    }

    /// Changing a `.msg` file changes its hash, and every robot must build
    /// the package again: this test names the hashes robots have now.
    #[test]
    fn the_dexter_msgs_hashes_change_only_on_purpose() {
        let now = [
            ("Plan", "RIHS01_62cf1b5c03395e04d1d4a39074d16031f7f67154b07df6f58a9c3b1a35749340"),
            ("Run", "RIHS01_a4b8bd39175cc5ec382ae3bda7305712843f73314397aace30733d7cbb061401"),
            ("Status", "RIHS01_fd87fe23221bb3bb80afd1aa4a4918ae6f243c50698e7719ecec775d47531332"),
        ];
        for (kind, hash) in now {
            assert_eq!(dexter_msgs(kind).unwrap(), hash, "{kind}");
        }
    }

    #[test]
    fn comments_constants_and_defaults_do_not_count_but_fields_do() {
        let plain = files(&[("p/msg/A", "uint8 kind\nstring[] names\n")]);
        let dressed = files(&[(
            "p/msg/A",
            "# about A\nuint8 ONE=1\nuint8 TWO = 2\nuint8 THREE =3\nuint8 kind 4  # defaulted\n\nstring[] names\n",
        )]);
        let base = rihs01("p/msg/A", &plain).unwrap();
        assert_eq!(rihs01("p/msg/A", &dressed).unwrap(), base);
        for changed in
            ["string[] names\nuint8 kind\n", "uint8 kind\nstring[] name\n", "uint16 kind\nstring[] names\n"]
        {
            assert_ne!(rihs01("p/msg/A", &files(&[("p/msg/A", changed)])).unwrap(), base, "{changed}");
        }
    }

    #[test]
    fn field_types_get_their_ids_and_bounds() {
        let text = files(&[
            ("p/msg/A", "string<=8 s\nfloat32[3] v\nB[<=4] bs\nq/C c\nint64[] n\n"),
            ("p/msg/B", ""),
            ("q/msg/C", "bool on\n"),
        ]);
        let json = hashed_json("p/msg/A", &text).unwrap();
        for expected in [
            "{\"name\": \"s\", \"type\": {\"type_id\": 21, \"capacity\": 0, \"string_capacity\": 8",
            "{\"name\": \"v\", \"type\": {\"type_id\": 58, \"capacity\": 3,",
            "{\"name\": \"bs\", \"type\": {\"type_id\": 97, \"capacity\": 4, \"string_capacity\": 0, \
             \"nested_type_name\": \"p/msg/B\"}}",
            "\"nested_type_name\": \"q/msg/C\"",
            "{\"name\": \"n\", \"type\": {\"type_id\": 152,",
            // Referenced types sorted by name; an empty message gets its placeholder.
            "\"referenced_type_descriptions\": [{\"type_name\": \"p/msg/B\", \"fields\": [{\"name\": \
             \"structure_needs_at_least_one_member\", \"type\": {\"type_id\": 3,",
            "]}, {\"type_name\": \"q/msg/C\"",
        ] {
            assert!(json.contains(expected), "{expected}\nnot in\n{json}");
        }
        assert!(hashed_json("p/msg/A", &files(&[("p/msg/A", "D d\n")])).unwrap_err().contains("p/msg/D"));
        assert!(hashed_json("p/msg/A", &files(&[("p/msg/A", "int8[x y\n")])).is_err());
    }

    #[test]
    fn every_dexter_message_has_a_hash_and_nested_ones_are_referenced() {
        let mut hashes = std::collections::BTreeSet::new();
        for (kind, _) in DEXTER_MSGS {
            let hash = dexter_msgs(kind).unwrap();
            assert!(hash.starts_with("RIHS01_") && hash.len() == 71, "{hash}");
            hashes.insert(hash);
        }
        assert_eq!(hashes.len(), DEXTER_MSGS.len());
        let status = hashed_json("dexter_msgs/msg/Status", &dexter_msgs_text).unwrap();
        let referenced = status.split("\"referenced_type_descriptions\"").nth(1).unwrap();
        for nested in ["Command", "Detection", "Refusal", "SubtaskState"] {
            assert!(referenced.contains(&format!("\"type_name\": \"dexter_msgs/msg/{nested}\"")), "{nested}");
        }
    }
}
