//! Maps across a collection through a consistent latent functional basis
//! per member (modlat-network), with the façade's pairwise point maps
//! ([`crate::pointmap::point_map`], whatever its default method is) as the
//! maps of the graph: [`member_shape`] turns a [`Shape`] into what the
//! network reads, [`pairwise`] computes one edge, and [`Network`] is a
//! whole collection in memory (every member added in order, then solved
//! jointly), for experiments and programs that hold their shapes.
//! [`add_member`], [`sync_dir`] and [`DirPair`] are the same on a collection
//! directory (`modlat collection add|sync|map|transfer`, the Python
//! `Collection`): every member's `shape`, `edges` and `basis` files beside
//! its module, through modlat-collection. The component crate is
//! re-exported as [`crate::consistent`].

use faer::Mat;
use modlat_collection::{CollectionDir, NewFile};
use modlat_latent::ShapeModule;
use modlat_network::{CollectionMap, CollectionTransfer, Edge, Embedded, MemberShape, NetworkOptions};
use modlat_observe::{Observer, Progress};
use modlat_transfer::PointMap;

use crate::pointmap::{PointMapOptions, point_map};
use crate::{Error, Shape};

/// What the network reads of a shape: its eigenpairs, lumped mass and positions.
pub fn member_shape(shape: &Shape) -> Result<MemberShape, Error> {
    let s = shape.spectrum();
    Ok(MemberShape::new(s.evecs.clone(), s.evals.clone(), s.mass.diagonal.clone(), shape.mesh().positions().to_vec())?)
}

/// One edge of the map graph: the pairwise point map `src → dst` by the
/// façade's method `options`, with its seconds.
pub fn pairwise(src: &Shape, dst: &Shape, options: &PointMapOptions) -> Result<(PointMap, f64), Error> {
    let t0 = std::time::Instant::now();
    let r = point_map(src, dst, options)?;
    Ok((r.map, t0.elapsed().as_secs_f64()))
}

/// A collection in memory: the members' spectral data, the edges of the map
/// graph (each new member's pairwise maps to its neighbours among the earlier
/// ones) and every member's latent basis after the joint solve.
#[derive(Debug, Clone)]
pub struct Network {
    /// Member names, in the order given.
    pub names: Vec<String>,
    /// Their spectral data.
    pub shapes: Vec<MemberShape>,
    /// The edges (pairwise maps) of the graph.
    pub edges: Vec<Edge>,
    /// The latent bases (K × m).
    pub bases: Vec<Mat<f64>>,
    /// Per member, the weighted mean residual of its edges.
    pub residuals: Vec<f64>,
    /// Seconds: pairwise maps, joint solve.
    pub seconds: (f64, f64),
}

impl Network {
    /// Builds the graph on `shapes` in the order given (docs/method.md §12),
    /// computes its pairwise maps (in parallel) and solves it jointly.
    pub fn build(
        shapes: &[&Shape],
        options: &NetworkOptions,
        pairwise_options: &PointMapOptions,
        observer: &dyn Observer,
    ) -> Result<Self, Error> {
        use rayon::prelude::*;
        let members: Vec<MemberShape> = shapes.iter().map(|s| member_shape(s)).collect::<Result<_, _>>()?;
        let signatures: Vec<Vec<f64>> = members.iter().map(MemberShape::signature).collect();
        let pairs = modlat_network::map_graph(&signatures, options.near, options.spread);
        let t0 = std::time::Instant::now();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let edges: Vec<Edge> = pairs
            .par_iter()
            .map(|&(a, b)| {
                let (map, _) = pairwise(shapes[a], shapes[b], pairwise_options)?;
                let d = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                observer.progress(&Progress {
                    task: "pairwise maps",
                    done: d as u64,
                    total: Some(pairs.len() as u64),
                    detail: "",
                });
                Ok(Edge { from: a, to: b, map: map.images().to_vec() })
            })
            .collect::<Result<_, Error>>()?;
        let maps_seconds = t0.elapsed().as_secs_f64();
        let refs: Vec<&MemberShape> = members.iter().collect();
        let synced = modlat_network::sync(&refs, &edges, options)?;
        let residuals = member_residuals(members.len(), &edges, &synced.residuals, &synced.weights);
        Ok(Self {
            names: shapes.iter().map(|s| s.name().to_string()).collect(),
            shapes: members,
            edges,
            bases: synced.bases,
            residuals,
            seconds: (maps_seconds, synced.seconds),
        })
    }

    /// Member `i` ready for maps.
    pub fn embedded(&self, i: usize) -> Result<Embedded<'_>, Error> {
        Ok(Embedded::new(&self.shapes[i], self.bases[i].as_ref(), self.residuals[i])?)
    }

    /// The collection's map from member `i` to member `j`, with its confidence.
    pub fn map(&self, i: usize, j: usize) -> Result<CollectionMap, Error> {
        Ok(modlat_network::collection_map(&self.embedded(i)?, &self.embedded(j)?)?.0)
    }

    /// Functions carried from member `i` to member `j` (a [`crate::Transfer`]).
    pub fn transfer(&self, i: usize, j: usize) -> Result<CollectionTransfer, Error> {
        Ok(CollectionTransfer::new(&self.embedded(i)?, &self.embedded(j)?)?)
    }
}

/// Per member, the weight-averaged residual of the edges that touch it.
pub fn member_residuals(n: usize, edges: &[Edge], residuals: &[f64], weights: &[f64]) -> Vec<f64> {
    let mut sum = vec![0.0; n];
    let mut total = vec![0.0; n];
    for ((e, &r), &w) in edges.iter().zip(residuals).zip(weights) {
        for i in [e.from, e.to] {
            sum[i] += w * r;
            total[i] += w;
        }
    }
    sum.iter().zip(&total).map(|(s, t)| if *t > 0.0 { s / t } else { 0.0 }).collect()
}

/// Role of a member's shape file ([`modlat_network::store::ShapeFile`]).
pub const SHAPE_ROLE: &str = "shape";
/// Role of a member's edges file ([`modlat_network::store::EdgesFile`]).
pub const EDGES_ROLE: &str = "edges";
/// Role of a member's basis file ([`modlat_network::store::BasisFile`]).
pub const BASIS_ROLE: &str = "basis";

/// How many attempts an add or a sync makes when another writer commits first.
const ATTEMPTS: usize = 12;

/// A pause before attempt `attempt` (1-based) of a write another writer
/// overtook: growing, and spread by the process and the time so that writers
/// that collided do not collide again.
fn back_off(attempt: usize) {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    let spread = u64::from(nanos ^ std::process::id().wrapping_mul(2_654_435_761)) % 50;
    std::thread::sleep(std::time::Duration::from_millis(20 * attempt as u64 + spread));
}

/// Whether member `m` has a functional basis (its shape and basis files): a
/// module a repair adopted, or one added without a basis, has none and is
/// left out of the map graph.
fn has_basis(m: &modlat_latent::Member) -> bool {
    [SHAPE_ROLE, BASIS_ROLE, EDGES_ROLE].iter().all(|r| m.files.iter().any(|f| f.role == *r))
}

fn left_out_warning(store: &CollectionDir, names: &[String]) -> Option<String> {
    (!names.is_empty()).then(|| {
        format!(
            "{} member(s) without a functional basis left out of the map graph ({}): `modlat collection add {} MESH --replace` re-adds one with its basis",
            names.len(),
            names.join(", "),
            store.path().display()
        )
    })
}

/// The options of a collection's functional bases: the network's and the
/// pairwise method's (the façade's default point map unless told otherwise).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BasisOptions {
    /// Schedule and neighbour choice (for a new collection; an existing one keeps its own).
    pub network: NetworkOptions,
    /// The pairwise point maps of the edges.
    pub pairwise: PointMapOptions,
}

impl BasisOptions {
    /// Eigenpairs a member stores and every pairwise map uses: `k_end` and
    /// at least what the pairwise method wants (as `modlat pointmap`
    /// computes, so that an edge is the map `modlat pointmap` gives).
    pub fn stored_eigenpairs(&self) -> usize {
        self.network.k_end.max(self.pairwise.method.eigenpairs_wanted(&self.pairwise))
    }
}

/// `shape` with only its first `k` eigenpairs (the pairwise method reads the
/// whole spectrum it is given, so both sides of an edge get the same count).
fn truncated(shape: &Shape, k: usize) -> Result<Shape, Error> {
    let s = shape.spectrum();
    if s.evals.len() < k {
        return Err(Error::Config {
            field: "eigenpairs".into(),
            why: format!("{} has {} eigenpairs, a collection member needs {k}", shape.name(), s.evals.len()),
        });
    }
    let spectrum = modlat_laplace::Spectrum {
        evals: s.evals[..k].to_vec(),
        evecs: s.evecs.as_ref().subcols(0, k).to_owned(),
        mass: s.mass.clone(),
        report: s.report.clone(),
    };
    Shape::from_parts(shape.name(), shape.mesh().clone(), spectrum)
}

/// The shape of a member's shape file, for pairwise maps.
fn shape_of(file: &modlat_network::store::ShapeFile) -> Result<Shape, Error> {
    use faer::sparse::Triplet;
    let m = &file.shape;
    let mesh = modlat_mesh::TriMesh::new(m.positions.clone(), file.faces.clone())?;
    let n = m.mass.len();
    let triplets: Vec<Triplet<usize, usize, f64>> = (0..n).map(|i| Triplet::new(i, i, m.mass[i])).collect();
    let matrix = modlat_laplace::SparseMat::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| Error::Config { field: "mass".into(), why: format!("{e:?}") })?;
    let mass = modlat_laplace::Mass { kind: modlat_laplace::MassKind::Barycentric, diagonal: m.mass.clone(), matrix };
    let report = modlat_laplace::EigsReport {
        method: modlat_laplace::EigsMethod::Auto,
        sigma: 0.0,
        block_size: 0,
        restarts: 0,
        solves: 0,
        residuals: Vec::new(),
        below_sigma: None,
        interior_fallback: false,
        factor_nnz: 0,
        factor_seconds: 0.0,
        iterate_seconds: 0.0,
    };
    let spectrum = modlat_laplace::Spectrum { evals: m.evals.clone(), evecs: m.evecs.clone(), mass, report };
    Shape::from_parts(&file.name, mesh, spectrum)
}

fn no_basis(store: &CollectionDir, name: &str) -> Error {
    Error::Collection(modlat_collection::CollectionError::NoFile {
        dir: store.path().to_path_buf(),
        name: name.to_string(),
        role: BASIS_ROLE.to_string(),
        hint: format!(
            " (added by a modlat without functional bases): `modlat collection add {} MESH --replace` re-adds it with one",
            store.path().display()
        ),
    })
}

/// A member's file of `role`, decoded.
fn read_role<T>(
    store: &CollectionDir,
    c: &modlat_latent::Collection,
    name: &str,
    role: &str,
    decode: impl Fn(&[u8]) -> Result<T, modlat_network::NetworkError>,
) -> Result<T, Error> {
    let bytes = match store.member_file(c, name, role) {
        Err(modlat_collection::CollectionError::NoFile { .. }) => return Err(no_basis(store, name)),
        other => other?,
    };
    decode(&bytes).map_err(|e| Error::Config { field: format!("{name}'s {role} file"), why: e.to_string() })
}

/// What [`add_member`] did.
#[derive(Debug, Clone)]
pub struct MemberAdded {
    /// The commit.
    pub added: modlat_collection::Added,
    /// The members it was linked to.
    pub neighbours: Vec<String>,
    /// Their weights in the vote on the pairwise maps (first size).
    pub weights: Vec<f64>,
    /// How many of them agreed (weight ≥ ½).
    pub agreeing: usize,
    /// Seconds of the pairwise maps and of the solve.
    pub seconds: (f64, f64),
}

/// Adds `shape` (whose module is `module`) to a collection directory with its
/// functional basis: its pairwise maps to the members [`modlat_network::choose_neighbours`]
/// picks, its basis solved with every other basis fixed ([`modlat_network::add`]),
/// and its `shape`, `edges` and `basis` files committed with the module. An
/// add that another writer overtakes is recomputed (a few times at most).
pub fn add_member(
    store: &CollectionDir,
    shape: &Shape,
    module: &ShapeModule,
    source: &str,
    replace: bool,
    options: &BasisOptions,
    observer: &dyn Observer,
) -> Result<MemberAdded, Error> {
    use modlat_network::store::{BasisFile, EdgeRecord, EdgesFile, ShapeFile, basis_file, edges_file, shape_file};
    use rayon::prelude::*;
    let mut attempt = 0;
    loop {
        attempt += 1;
        let c = store.read()?;
        let name = shape.name();
        let (others, without): (Vec<&modlat_latent::Member>, Vec<&modlat_latent::Member>) =
            c.members().iter().filter(|m| m.name != name).partition(|m| has_basis(m));
        let left_out: Vec<String> = without.iter().map(|m| m.name.clone()).collect();
        let bases: Vec<BasisFile> = others
            .iter()
            .map(|m| read_role(store, &c, &m.name, BASIS_ROLE, BasisFile::from_bytes))
            .collect::<Result<_, _>>()?;
        let network = bases.first().map_or(options.network, |b| b.options);
        let opts = BasisOptions { network, pairwise: options.pairwise.clone() };
        let k = opts.stored_eigenpairs();
        let new = truncated(shape, k)?;
        let member = member_shape(&new)?;
        let signature = member.signature();
        let signatures: Vec<Vec<f64>> = bases.iter().map(|b| b.signature.clone()).collect();
        let chosen = modlat_network::choose_neighbours(&signature, &signatures, network.near, network.spread);
        let files: Vec<ShapeFile> = chosen
            .iter()
            .map(|&j| read_role(store, &c, &others[j].name, SHAPE_ROLE, ShapeFile::from_bytes))
            .collect::<Result<_, _>>()?;
        let t0 = std::time::Instant::now();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let maps: Vec<(PointMap, f64)> = files
            .par_iter()
            .map(|f| {
                let target = shape_of(f)?;
                let r = pairwise(&new, &target, &opts.pairwise)?;
                let d = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                observer.progress(&Progress {
                    task: "pairwise maps",
                    done: d as u64,
                    total: Some(files.len() as u64),
                    detail: "",
                });
                Ok(r)
            })
            .collect::<Result<_, Error>>()?;
        let pairwise_seconds = t0.elapsed().as_secs_f64();
        let fixed: Vec<modlat_network::Fixed<'_>> = chosen
            .iter()
            .zip(&files)
            .map(|(&j, f)| modlat_network::Fixed { shape: &f.shape, basis: bases[j].basis.as_ref() })
            .collect();
        let edges: Vec<modlat_network::AddEdge> = maps
            .iter()
            .enumerate()
            .map(|(i, (m, _))| modlat_network::AddEdge { to: i, map: m.images().to_vec() })
            .collect();
        let solved = modlat_network::add(&member, &fixed, &edges, &network)?;
        let total: f64 = solved.weights.iter().sum::<f64>();
        let residual = if total > 0.0 {
            solved.weights.iter().zip(&solved.residuals).map(|(w, r)| w * r).sum::<f64>() / total
        } else {
            0.0
        };
        let neighbours: Vec<String> = chosen.iter().map(|&j| others[j].name.clone()).collect();
        let shape_bytes =
            ShapeFile { name: name.to_string(), shape: member, faces: new.mesh().faces().to_vec() }.to_bytes()?;
        let edge_records: Vec<EdgeRecord> = maps
            .iter()
            .zip(&neighbours)
            .map(|((m, s), to)| {
                let target_shape = c
                    .member(to)
                    .ok()
                    .and_then(|m| m.files.iter().find(|f| f.role == SHAPE_ROLE))
                    .map(|f| f.checksum.clone())
                    .unwrap_or_default();
                EdgeRecord { to: to.clone(), map: m.images().to_vec(), seconds: *s, target_shape }
            })
            .collect();
        let edges_bytes = EdgesFile { name: name.to_string(), edges: edge_records }.to_bytes()?;
        let basis_bytes = BasisFile {
            name: name.to_string(),
            generation: c.generation(),
            options: network,
            basis: solved.basis,
            residual,
            signature,
        }
        .to_bytes();
        let new_files = [
            NewFile { role: SHAPE_ROLE.into(), file: shape_file(name), bytes: shape_bytes },
            NewFile { role: EDGES_ROLE.into(), file: edges_file(name), bytes: edges_bytes },
            NewFile { role: BASIS_ROLE.into(), file: basis_file(name, c.generation()), bytes: basis_bytes },
        ];
        match store.add_with_files(module, source, replace, &new_files, Some(&c)) {
            Err(modlat_collection::CollectionError::Stale { .. }) if attempt < ATTEMPTS => back_off(attempt),
            Err(e) => return Err(e.into()),
            Ok(mut added) => {
                added.warnings.extend(left_out_warning(store, &left_out));
                return Ok(MemberAdded {
                    added,
                    neighbours,
                    weights: solved.input_weights,
                    agreeing: solved.agreeing,
                    seconds: (pairwise_seconds, solved.seconds),
                });
            }
        }
    }
}

/// What [`sync_dir`] did.
#[derive(Debug, Clone)]
pub struct DirSynced {
    /// The generation committed.
    pub generation: u64,
    /// Members and edges solved.
    pub members: usize,
    /// Edges used.
    pub edges: usize,
    /// Edges left out (their target was replaced since the map was computed).
    pub stale_edges: usize,
    /// Edges whose input weight was below ½ (maps the graph outvoted).
    pub outvoted: usize,
    /// Seconds of the joint solve.
    pub seconds: f64,
    /// Members left out (no functional basis), if any.
    pub warning: Option<String>,
}

/// Re-solves every member's basis jointly ([`modlat_network::sync`]) from the
/// stored pairwise maps and commits them as the next generation
/// ([`CollectionDir::rewrite`]); an add that commits meanwhile makes it start over.
pub fn sync_dir(store: &CollectionDir) -> Result<DirSynced, Error> {
    use modlat_network::store::{BasisFile, EdgesFile, ShapeFile, basis_file};
    let mut attempt = 0;
    loop {
        attempt += 1;
        let c = store.read()?;
        let (with, without): (Vec<&modlat_latent::Member>, Vec<&modlat_latent::Member>) =
            c.members().iter().partition(|m| has_basis(m));
        let names: Vec<String> = with.iter().map(|m| m.name.clone()).collect();
        let left_out: Vec<String> = without.iter().map(|m| m.name.clone()).collect();
        if names.is_empty() {
            return Err(Error::Config {
                field: "collection".into(),
                why: format!("no members with a functional basis to solve ({} without)", left_out.len()),
            });
        }
        let bases: Vec<BasisFile> = names
            .iter()
            .map(|n| read_role(store, &c, n, BASIS_ROLE, BasisFile::from_bytes))
            .collect::<Result<_, _>>()?;
        let network = bases[0].options;
        let shapes: Vec<ShapeFile> = names
            .iter()
            .map(|n| read_role(store, &c, n, SHAPE_ROLE, ShapeFile::from_bytes))
            .collect::<Result<_, _>>()?;
        let index: std::collections::HashMap<&str, usize> =
            names.iter().enumerate().map(|(i, n)| (n.as_str(), i)).collect();
        let mut edges = Vec::new();
        let mut stale = 0;
        for (i, n) in names.iter().enumerate() {
            let file = read_role(store, &c, n, EDGES_ROLE, EdgesFile::from_bytes)?;
            for e in file.edges {
                let current = c
                    .member(&e.to)
                    .ok()
                    .and_then(|m| m.files.iter().find(|f| f.role == SHAPE_ROLE))
                    .map(|f| f.checksum.clone());
                match index.get(e.to.as_str()) {
                    Some(&j) if current.as_deref() == Some(e.target_shape.as_str()) => {
                        edges.push(Edge { from: i, to: j, map: e.map })
                    }
                    _ => stale += 1,
                }
            }
        }
        let refs: Vec<&MemberShape> = shapes.iter().map(|s| &s.shape).collect();
        let synced = modlat_network::sync(&refs, &edges, &network)?;
        let residuals = member_residuals(names.len(), &edges, &synced.residuals, &synced.weights);
        let generation = c.generation() + 1;
        let files: Vec<(String, NewFile)> = names
            .iter()
            .zip(synced.bases)
            .zip(&residuals)
            .zip(&bases)
            .map(|(((n, basis), &residual), old)| {
                let bytes = BasisFile {
                    name: n.clone(),
                    generation,
                    options: network,
                    basis,
                    residual,
                    signature: old.signature.clone(),
                }
                .to_bytes();
                (n.clone(), NewFile { role: BASIS_ROLE.into(), file: basis_file(n, generation), bytes })
            })
            .collect();
        match store.rewrite(&c, &files) {
            Err(modlat_collection::CollectionError::Stale { .. }) if attempt < ATTEMPTS => back_off(attempt),
            Err(e) => return Err(e.into()),
            Ok(_) => {
                return Ok(DirSynced {
                    generation,
                    members: names.len(),
                    edges: edges.len(),
                    stale_edges: stale,
                    outvoted: synced.input_weights.iter().filter(|&&w| w < 0.5).count(),
                    seconds: synced.seconds,
                    warning: left_out_warning(store, &left_out),
                });
            }
        }
    }
}

/// Two members of a collection directory ready for maps (their shape and basis files read).
#[derive(Debug, Clone)]
pub struct DirPair {
    shapes: [modlat_network::store::ShapeFile; 2],
    bases: [modlat_network::store::BasisFile; 2],
}

impl DirPair {
    /// Reads members `src` and `dst`.
    pub fn read(store: &CollectionDir, src: &str, dst: &str) -> Result<Self, Error> {
        use modlat_network::store::{BasisFile, ShapeFile};
        let c = store.read()?;
        let s = |n: &str| read_role(store, &c, n, SHAPE_ROLE, ShapeFile::from_bytes);
        let b = |n: &str| read_role(store, &c, n, BASIS_ROLE, BasisFile::from_bytes);
        Ok(Self { shapes: [s(src)?, s(dst)?], bases: [b(src)?, b(dst)?] })
    }

    fn embedded(&self, i: usize) -> Result<Embedded<'_>, Error> {
        Ok(Embedded::new(&self.shapes[i].shape, self.bases[i].basis.as_ref(), self.bases[i].residual)?)
    }

    /// The collection's map `src → dst` with its cycle consistency and confidence.
    pub fn map(&self) -> Result<CollectionMap, Error> {
        Ok(modlat_network::collection_map(&self.embedded(0)?, &self.embedded(1)?)?.0)
    }

    /// Functions carried from `src` to `dst` along the collection's map `dst → src`.
    pub fn transfer(&self) -> Result<CollectionTransfer, Error> {
        Ok(CollectionTransfer::new(&self.embedded(0)?, &self.embedded(1)?)?)
    }
}
