//! [`Collection`]: the manifest of a set of shape modules sharing one
//! descriptor spec. The crate opens no files: the manifest is JSON text and the
//! modules are `.mlsm` bytes; `modlat collection` keeps them in a directory.

use crate::{LatentError, ModuleOptions, ShapeModule};

/// File name of the manifest inside a collection directory.
pub const MANIFEST: &str = "collection.json";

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
    /// cond(E).
    pub cond: f64,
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
