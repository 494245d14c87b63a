//! [`Collection`]: the manifest of a set of shape modules sharing one
//! descriptor spec. The crate opens no files: the manifest is JSON text and the
//! modules are `.mlsm` bytes; `modlat collection` keeps them in a directory.

use crate::{LatentError, ModuleOptions, ShapeModule};

/// File name of the manifest inside a collection directory.
pub const MANIFEST: &str = "collection.json";

/// File name of the append-only manifest ([`Collection::header_line`] then one
/// [`Collection::member_line`] per shape) inside a collection directory.
pub const MANIFEST_LOG: &str = "collection.jsonl";

/// One member of a collection, as listed in the manifest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Member {
    /// Shape name (unique in the collection).
    pub name: String,
    /// Module file name (`<name>.mlsm`).
    pub file: String,
    /// Where the shape came from (e.g. the mesh path).
    pub source: String,
    /// |V|.
    pub n_vertices: usize,
    /// Dictionary rank r.
    pub rank: usize,
    /// cond(E); infinite for a singular E. Written as a JSON number when
    /// finite and as the string `"inf"` otherwise (JSON has no infinity), so
    /// every value reads back.
    #[serde(with = "any_f64")]
    pub cond: f64,
}

/// Serde for an `f64` that may be infinite or NaN: finite values as JSON
/// numbers, the others as the strings `"inf"`, `"-inf"`, `"nan"`. `null` (what
/// a plain `f64` field gives a non-finite value in serde_json) reads as
/// infinity, so manifests written that way still open.
mod any_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Option::<Repr>::deserialize(d)? {
            Some(Repr::Number(v)) => Ok(v),
            Some(Repr::Text(t)) => match t.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                other => {
                    Err(serde::de::Error::custom(format!("'{other}' is not a number, \"inf\", \"-inf\" or \"nan\"")))
                }
            },
            None => Ok(f64::INFINITY),
        }
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Manifest {
    format: String,
    version: u32,
    spec: String,
    options: ModuleOptions,
    members: Vec<Member>,
}

/// The manifest of a collection: one descriptor spec, one set of build
/// options, and the members in the order they were added. Adding a shape
/// records only that shape; every module is built from its own shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Collection {
    manifest: Manifest,
}

impl Collection {
    /// An empty collection.
    pub fn new(spec: &str, options: &ModuleOptions) -> Self {
        Self {
            manifest: Manifest {
                format: "modlat-collection".into(),
                version: 1,
                spec: spec.to_string(),
                options: *options,
                members: Vec::new(),
            },
        }
    }

    /// Parses a manifest written by [`Collection::to_json`].
    pub fn from_json(text: &str) -> Result<Self, LatentError> {
        let manifest: Manifest =
            serde_json::from_str(text).map_err(|e| LatentError::Collection { what: format!("bad manifest: {e}") })?;
        if manifest.format != "modlat-collection" || manifest.version != 1 {
            return Err(LatentError::Collection {
                what: format!(
                    "manifest format '{}' v{} is not modlat-collection v1",
                    manifest.format, manifest.version
                ),
            });
        }
        Ok(Self { manifest })
    }

    /// The first line of the append-only manifest (JSON Lines): format,
    /// spec and options, no members. Adding a shape then appends one
    /// [`Collection::member_line`], so the cost of an add does not grow with
    /// the collection (the pretty [`Collection::to_json`] is rewritten whole).
    pub fn header_line(&self) -> String {
        let header = Manifest { format: "modlat-collection-log".into(), members: Vec::new(), ..self.manifest.clone() };
        // Serialising plain data cannot fail.
        serde_json::to_string(&header).unwrap_or_default() + "\n"
    }

    /// One member as a line of the append-only manifest.
    pub fn member_line(member: &Member) -> String {
        serde_json::to_string(member).unwrap_or_default() + "\n"
    }

    /// Parses an append-only manifest ([`Collection::header_line`] followed
    /// by member lines; blank lines are skipped). Names must be unique.
    pub fn from_lines(text: &str) -> Result<Self, LatentError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let Some((_, first)) = lines.next() else {
            return Err(LatentError::Collection { what: "empty manifest".into() });
        };
        let mut manifest: Manifest = serde_json::from_str(first)
            .map_err(|e| LatentError::Collection { what: format!("bad manifest header: {e}") })?;
        if manifest.format != "modlat-collection-log" || manifest.version != 1 {
            return Err(LatentError::Collection {
                what: format!(
                    "manifest format '{}' v{} is not modlat-collection-log v1",
                    manifest.format, manifest.version
                ),
            });
        }
        manifest.format = "modlat-collection".into();
        let mut collection = Self { manifest };
        let mut seen = std::collections::HashSet::new();
        for (i, line) in lines {
            let member: Member = serde_json::from_str(line)
                .map_err(|e| LatentError::Collection { what: format!("manifest line {}: {e}", i + 1) })?;
            if !seen.insert(member.name.clone()) {
                return Err(LatentError::Collection {
                    what: format!("manifest line {}: shape '{}' listed twice", i + 1, member.name),
                });
            }
            collection.manifest.members.push(member);
        }
        Ok(collection)
    }

    /// The manifest as pretty JSON.
    pub fn to_json(&self) -> String {
        // Serialising plain data cannot fail.
        serde_json::to_string_pretty(&self.manifest).unwrap_or_default()
    }

    /// The descriptor spec every member shares.
    pub fn spec(&self) -> &str {
        &self.manifest.spec
    }

    /// The build options every member uses.
    pub fn options(&self) -> &ModuleOptions {
        &self.manifest.options
    }

    /// The members, in the order they were added.
    pub fn members(&self) -> &[Member] {
        &self.manifest.members
    }

    /// The member called `name`.
    pub fn member(&self, name: &str) -> Result<&Member, LatentError> {
        self.members()
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| LatentError::Collection { what: format!("no shape named '{name}' in the collection") })
    }

    /// Whether a shape called `name` could be added: non-empty, file-safe
    /// (`[A-Za-z0-9._-]`, no leading dot) and not yet a member. Callers check
    /// it before the expensive part (spectrum, descriptors, module build).
    pub fn check_new_name(&self, name: &str) -> Result<(), LatentError> {
        let valid = !name.is_empty()
            && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            && !name.starts_with('.');
        if !valid {
            return Err(LatentError::Collection {
                what: format!("shape name '{name}' must be non-empty [A-Za-z0-9._-]"),
            });
        }
        if self.members().iter().any(|m| m.name == name) {
            return Err(LatentError::Collection {
                what: format!("a shape named '{name}' is already in the collection"),
            });
        }
        Ok(())
    }

    /// Records a built module (its spec checked, its name unique and file-safe)
    /// and returns the `.mlsm` bytes to store under [`Member::file`].
    pub fn add(&mut self, module: &ShapeModule, source: &str) -> Result<(Member, Vec<u8>), LatentError> {
        if module.spec() != self.spec() {
            return Err(LatentError::SpecMismatch { left: module.spec().to_string(), right: self.spec().to_string() });
        }
        let name = module.name();
        self.check_new_name(name)?;
        let member = Member {
            name: name.to_string(),
            file: format!("{name}.mlsm"),
            source: source.to_string(),
            n_vertices: module.n_vertices(),
            rank: module.dictionary().rank(),
            cond: module.operator().cond(),
        };
        self.manifest.members.push(member.clone());
        Ok((member, module.to_bytes()))
    }

    /// Reads a member's module from its bytes, checking it is that member and of this spec.
    pub fn module_from_bytes(&self, name: &str, bytes: &[u8]) -> Result<ShapeModule, LatentError> {
        let member = self.member(name)?;
        let module = ShapeModule::from_bytes(bytes, Some(self.spec()))?;
        if module.name() != member.name {
            return Err(LatentError::Collection {
                what: format!("{} holds shape '{}', not '{}'", member.file, module.name(), member.name),
            });
        }
        Ok(module)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_append_only_manifest_reads_back_what_was_appended() {
        let mut c = Collection::new("hks:4", &ModuleOptions::default());
        let mut text = c.header_line();
        assert!(Collection::from_lines(&text).unwrap().members().is_empty());
        for (k, name) in ["a", "b", "c"].iter().enumerate() {
            let m = Member {
                name: name.to_string(),
                file: format!("{name}.mlsm"),
                source: format!("mesh {k}"),
                n_vertices: 10 + k,
                rank: 3,
                cond: if k == 1 { f64::INFINITY } else { 2.5 },
            };
            text.push_str(&Collection::member_line(&m));
            c.manifest.members.push(m);
        }
        assert_eq!(text.lines().count(), 4, "one line per member after the header");
        assert_eq!(Collection::from_lines(&text).unwrap(), c);
        // A repeated member and a pretty manifest are refused.
        let twice = text.clone() + &Collection::member_line(&c.members()[0]);
        assert!(Collection::from_lines(&twice).is_err());
        assert!(Collection::from_lines(&c.to_json()).is_err());
        assert!(Collection::from_lines("").is_err());
    }

    /// An infinite cond(E) (a singular E) was written as JSON `null`, and the
    /// manifest then failed to parse ("invalid type: null, expected f64"): one
    /// such member made the whole collection unreadable.
    #[test]
    fn member_with_infinite_cond_round_trips_through_the_manifest() {
        let mut c = Collection::new("spec", &ModuleOptions::default());
        let member = |name: &str, cond: f64| Member {
            name: name.into(),
            file: format!("{name}.mlsm"),
            source: "test".into(),
            n_vertices: 10,
            rank: 3,
            cond,
        };
        c.manifest.members.push(member("singular", f64::INFINITY));
        c.manifest.members.push(member("fine", 213.602_928_003_559_24));
        c.manifest.members.push(member("tiny", 1.0 + f64::EPSILON));
        let text = c.to_json();
        assert!(text.contains("\"cond\": \"inf\"") && !text.contains("\"cond\": null"), "{text}");
        let back = Collection::from_json(&text).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.member("singular").unwrap().cond, f64::INFINITY);
        // Finite values stay JSON numbers, bit for bit.
        assert_eq!(back.member("fine").unwrap().cond.to_bits(), 213.602_928_003_559_24f64.to_bits());
        // A NaN reads back as NaN; a manifest written with `null` opens (as infinity).
        c.manifest.members[0].cond = f64::NAN;
        assert!(Collection::from_json(&c.to_json()).unwrap().members()[0].cond.is_nan());
        let legacy = text.replacen("\"inf\"", "null", 1);
        assert_eq!(Collection::from_json(&legacy).unwrap().member("singular").unwrap().cond, f64::INFINITY);
        assert!(Collection::from_json(&text.replacen("\"inf\"", "\"big\"", 1)).is_err());
    }
}
