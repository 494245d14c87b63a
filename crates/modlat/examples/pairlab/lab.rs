//! Experimental methods of the harness.
#![allow(dead_code)]
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};
use modlat::Shape;
use modlat::pointmap::{PointMapOptions, point_map};
use modlat_fmap::nearest_rows;
use modlat_mesh::TriMesh;
use modlat_transfer::PointMap;

pub fn run(method: &str, s: &Shape, t: &Shape) -> (PointMap, String, Vec<(String, f64, PointMap)>) {
    let mut parts = method.split(':');
    let name = parts.next().unwrap();
    let opts: Vec<(String, f64)> = parts
        .map(|p| {
            let mut kv = p.split('=');
            (kv.next().unwrap().to_string(), kv.next().unwrap().parse().unwrap())
        })
        .collect();
    let opt = |k: &str, d: f64| opts.iter().find(|(n, _)| n == k).map_or(d, |(_, v)| *v);
    match name {
        "default" => {
            let r = point_map(s, t, &PointMapOptions::default()).unwrap();
            let c = modlat_match::assess((s.mesh(), s.spectrum()), (t.mesh(), t.spectrum()), r.map.images(), 100, modlat_match::ASSESS_NORMAL_WEIGHT).unwrap();
            (r.map, format!("conf {:.3} fit {:.4} rev {:.3} cov {:.2}", c.value, c.fit, c.reversed, c.coverage), vec![])
        }
        "shells" => {
            let o = ShellOptions {
                k_max: opt("kmax", 100.0) as usize,
                layers: opt("layers", 20.0) as usize,
                feat: opt("feat", 0.25),
                normal: opt("normal", 0.04),
                reg: opt("reg", 0.0),
                intrinsic: opt("intr", 1.0) > 0.0,
                rigid: opt("rigid", 1.0) > 0.0,
                samples: opt("samples", 1000.0) as usize,
                samples_fine: opt("fsamples", 3000.0) as usize,
                top: opt("top", 3.0) as usize,
                select: opt("select", 0.0),
                ivar: opt("ivar", 0.0),
                defw: opt("defw", 0.0),
                keep_map: opt("keep", 0.0) > 0.0,
                cfix: opt("cfix", 1.0) > 0.0,
                feat_coarse: opt("featc", 1.5),
            };
            shells(s, t, &o)
        }
        "match" => {
            let mut o = modlat_match::MatchOptions::default();
            o.k_max = opt("kmax", 100.0) as usize;
            o.refine = opt("top", 2.0) as usize;
            o.smoothness = opt("reg", 0.0);
            o.feature_weight = opt("feat", 0.25);
            o.normal_weight = opt("normal", 0.04);
            o.fine_samples = opt("fsamples", 3000.0) as usize;
            o.coarse_samples = opt("samples", 1000.0) as usize;
            o.extrinsic = opt("rigid", 1.0) > 0.0;
            if opt("ivar", 1.0) == 0.0 {
                o.intrinsic.clear();
            }
            let (m, r) = modlat_match::match_pair((s.mesh(), s.spectrum()), (t.mesh(), t.spectrum()), &o).unwrap();
            let c = r.confidence;
            let hy: String = r.hypotheses.iter().map(|h| format!(" [{} {:.4} {}]", h.name, h.coarse, h.fine.map_or(String::new(), |f| format!("{f:.4}")))).collect();
            let info = hy + &format!(
                "conf {:.3} fit {:.4} rev {:.3} cov {:.2} chosen {} secs {:.2}/{:.2}/{:.2}/{:.2}",
                c.value, c.fit, c.reversed, c.coverage, r.hypotheses[r.chosen].name, r.seconds[0], r.seconds[1], r.seconds[2], r.seconds[3]
            );
            (m, info, vec![])
        }
        other => panic!("unknown method {other}"),
    }
}

#[derive(Clone, Copy, Debug)]
pub struct ShellOptions {
    pub k_max: usize,
    pub layers: usize,
    pub feat: f64,
    pub normal: f64,
    pub reg: f64,
    pub intrinsic: bool,
    pub rigid: bool,
    pub samples: usize,
    pub keep_map: bool,
    pub cfix: bool,
    pub feat_coarse: f64,
    pub samples_fine: usize,
    pub top: usize,
    pub select: f64,
    pub ivar: f64,
    pub defw: f64,
}

type R3 = [[f64; 3]; 3];

/// One shape: its coordinates (centred, unit area), mass, eigenbasis, coefficients of the coordinates.
struct Side3<'a> {
    mesh: &'a TriMesh,
    phi: MatRef<'a, f64>,
    evals: &'a [f64],
    mass: Vec<f64>,
    x: Mat<f64>,
}

impl<'a> Side3<'a> {
    fn new(shape: &'a Shape) -> Self {
        let mesh = shape.mesh();
        let sp = shape.spectrum();
        let area = mesh.total_area();
        let m = &sp.mass.diagonal;
        let total: f64 = m.iter().sum();
        let c = [0, 1, 2].map(|k| mesh.positions().iter().zip(m).map(|(p, w)| w * p[k]).sum::<f64>() / total);
        let s = 1.0 / area.sqrt();
        let x = Mat::from_fn(mesh.n_vertices(), 3, |i, k| (mesh.positions()[i][k] - c[k]) * s);
        // mass of the normalised shape: s² M (so that it sums to 1).
        let mass = m.iter().map(|w| w / total).collect();
        Side3 { mesh, phi: sp.evecs.as_ref(), evals: &sp.evals, mass, x }
    }

    fn n(&self) -> usize {
        self.x.nrows()
    }

    /// Φᵀ M x with the *original* mass normalisation folded into Φ: use raw Φ and the normalised mass
    /// scaled back (Φ is M-orthonormal for the original mass, so Φ Φᵀ M_orig is the projector).
    fn smoothed(&self, coords: MatRef<'_, f64>, weights: &[f64], mass_orig: &[f64]) -> Mat<f64> {
        let kk = weights.len();
        let phi = self.phi.subcols(0, kk);
        let mx = Mat::from_fn(coords.nrows(), 3, |i, k| mass_orig[i] * coords[(i, k)]);
        let mut coef = phi.transpose() * &mx;
        for j in 0..kk {
            for k in 0..3 {
                coef[(j, k)] *= weights[j];
            }
        }
        phi * &coef
    }
}

/// Sigmoid weights of the shell of size k (Eisenberger et al. 2020): 1/(1 + exp(t (j − k))), j = 1..k+9.
fn shell_weights(k: usize, k_avail: usize) -> Vec<f64> {
    let thresh = 10usize;
    let (t, len) = if k >= thresh {
        ((99.0f64).ln() / (thresh as f64 - 1.0), k + thresh - 1)
    } else if k == 1 {
        return vec![1.0];
    } else {
        ((99.0f64).ln() / (k as f64 - 1.0), 2 * k - 1)
    };
    (1..=len.min(k_avail)).map(|j| 1.0 / (1.0 + (t * (j as f64 - k as f64)).exp())).collect()
}

fn vertex_normals(mesh: &TriMesh, pos: MatRef<'_, f64>) -> Mat<f64> {
    let mut n = Mat::<f64>::zeros(pos.nrows(), 3);
    for f in mesh.faces() {
        let p = |v: usize| [pos[(v, 0)], pos[(v, 1)], pos[(v, 2)]];
        let (a, b, c) = (p(f[0]), p(f[1]), p(f[2]));
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
        for &v in f {
            for k in 0..3 {
                n[(v, k)] += cr[k];
            }
        }
    }
    for i in 0..n.nrows() {
        let l = (n[(i, 0)].powi(2) + n[(i, 1)].powi(2) + n[(i, 2)].powi(2)).sqrt();
        if l > 0.0 {
            for k in 0..3 {
                n[(i, k)] /= l;
            }
        }
    }
    n
}

fn fro(m: MatRef<'_, f64>) -> f64 {
    m.norm_l2()
}

/// Weighted Kabsch: R, t minimising Σ w |R a + t − b|², proper rotation.
fn kabsch(a: MatRef<'_, f64>, b: MatRef<'_, f64>, w: &[f64]) -> (R3, [f64; 3]) {
    let ws: f64 = w.iter().sum();
    let ma = [0, 1, 2].map(|k| (0..a.nrows()).map(|i| w[i] * a[(i, k)]).sum::<f64>() / ws);
    let mb = [0, 1, 2].map(|k| (0..b.nrows()).map(|i| w[i] * b[(i, k)]).sum::<f64>() / ws);
    let h = Mat::from_fn(3, 3, |p, q| (0..a.nrows()).map(|i| w[i] * (b[(i, p)] - mb[p]) * (a[(i, q)] - ma[q])).sum::<f64>());
    let svd = h.svd().unwrap();
    let (u, v) = (svd.U(), svd.V());
    let uv = Mat::from_fn(3, 3, |i, j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum::<f64>());
    let det = uv.determinant();
    let d = [1.0, 1.0, if det < 0.0 { -1.0 } else { 1.0 }];
    let r: R3 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| u[(i, k)] * d[k] * v[(j, k)]).sum::<f64>()));
    let t = [0, 1, 2].map(|i| mb[i] - (0..3).map(|j| r[i][j] * ma[j]).sum::<f64>());
    (r, t)
}

fn apply(x: MatRef<'_, f64>, r: &R3, t: [f64; 3]) -> Mat<f64> {
    Mat::from_fn(x.nrows(), 3, |i, k| (0..3).map(|j| r[k][j] * x[(i, j)]).sum::<f64>() + t[k])
}

fn principal_axes(x: MatRef<'_, f64>, w: &[f64]) -> R3 {
    let cov = Mat::from_fn(3, 3, |a, b| (0..x.nrows()).map(|i| w[i] * x[(i, a)] * x[(i, b)]).sum::<f64>());
    let eig = cov.self_adjoint_eigen(Side::Lower).unwrap();
    let u = eig.U();
    [2, 1, 0].map(|j| [u[(0, j)], u[(1, j)], u[(2, j)]])
}

fn hcat(parts: &[MatRef<'_, f64>]) -> Mat<f64> {
    let n = parts[0].nrows();
    let total: usize = parts.iter().map(|p| p.ncols()).sum();
    let mut out = Mat::zeros(n, total);
    let mut c0 = 0;
    for p in parts {
        for j in 0..p.ncols() {
            for i in 0..n {
                out[(i, c0 + j)] = p[(i, j)];
            }
        }
        c0 += p.ncols();
    }
    out
}

fn scaled(m: MatRef<'_, f64>, s: f64) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| s * m[(i, j)])
}

fn rows_of(m: MatRef<'_, f64>, idx: &[usize]) -> Mat<f64> {
    Mat::from_fn(idx.len(), m.ncols(), |i, j| m[(idx[i], j)])
}

/// Nearest orthogonal matrix (U Vᵀ of the SVD).
fn orthogonalize(c: &Mat<f64>) -> Mat<f64> {
    let svd = c.svd().unwrap();
    svd.U() * svd.V().transpose()
}

struct State {
    /// deformation coefficients (k × 3) in the source basis.
    tau: Mat<f64>,
    /// functional map (kk × kk) from source basis to target basis: Φ_X C ≈ Π Φ_Y.
    c: Option<Mat<f64>>,
    fwd: Vec<usize>,
    bwd: Vec<usize>,
    cfixed: bool,
}

/// One layer of size k: embeddings, NN both ways, τ and C updates. Returns the objective.
fn layer(
    src: &Side3,
    dst: &Side3,
    xs: MatRef<'_, f64>,
    mass_s: &[f64],
    mass_d: &[f64],
    st: &mut State,
    k: usize,
    o: &ShellOptions,
) -> f64 {
    let kmax = src.phi.ncols().min(dst.phi.ncols());
    let w = shell_weights(k, kmax);
    let kk = w.len();
    let sx = src.smoothed(xs, &w, mass_s);
    let sy = dst.smoothed(dst.x.as_ref(), &w, mass_d);
    let kt = st.tau.nrows().min(k);
    let morph = &sx + src.phi.subcols(0, kt) * st.tau.as_ref().subrows(0, kt);
    let nx = vertex_normals(src.mesh, morph.as_ref());
    let ny = vertex_normals(dst.mesh, sy.as_ref());
    let damping = if k > 10 { o.normal } else { 0.0 };
    let an = damping * fro(sy.as_ref()) / fro(ny.as_ref()).max(1e-12);
    let mut ps = vec![morph.clone(), scaled(nx.as_ref(), an)];
    let mut pd = vec![sy.clone(), scaled(ny.as_ref(), an)];
    if let Some(c) = &st.c {
        let kc = c.nrows().min(kk);
        let kf = k.min(c.ncols());
        let fx = src.phi.subcols(0, kc) * c.as_ref().submatrix(0, 0, kc, kf);
        let fy = dst.phi.subcols(0, kf).to_owned();
        let fw = if k <= 20 { o.feat_coarse } else { o.feat };
        let b = fw * fro(sy.as_ref()) / fro(fy.as_ref()).max(1e-12);
        let fxw = Mat::from_fn(fx.nrows(), kf, |i, j| b * w[j] * fx[(i, j)]);
        let fyw = Mat::from_fn(fy.nrows(), kf, |i, j| b * w[j] * fy[(i, j)]);
        ps.push(fxw);
        pd.push(fyw);
    }
    let es = hcat(&ps.iter().map(|m| m.as_ref()).collect::<Vec<_>>());
    let ed = hcat(&pd.iter().map(|m| m.as_ref()).collect::<Vec<_>>());
    st.fwd = nearest_rows(es.as_ref(), ed.as_ref()).unwrap();
    st.bwd = nearest_rows(ed.as_ref(), es.as_ref()).unwrap();
    // Objective: mean area-weighted product distance (xyz + normals).
    let dist = |i: usize, j: usize| -> f64 {
        let mut d = 0.0;
        for c in 0..6 {
            d += (es[(i, c)] - ed[(j, c)]).powi(2);
        }
        d.sqrt()
    };
    let obj = 0.5
        * ((0..src.n()).map(|i| src.mass[i] * dist(i, st.fwd[i])).sum::<f64>()
            + (0..dst.n()).map(|j| dst.mass[j] * dist(st.bwd[j], j)).sum::<f64>());
    // τ: least squares over both directions' pairs.
    let pairs_s: Vec<usize> = (0..src.n()).chain(st.bwd.iter().copied()).collect();
    let pairs_d: Vec<usize> = st.fwd.iter().copied().chain(0..dst.n()).collect();
    let phi_p = rows_of(src.phi.subcols(0, k), &pairs_s);
    let mut g = phi_p.transpose() * &phi_p;
    if o.reg > 0.0 {
        let l1 = src.evals[1].max(1e-12);
        let scale = g.norm_l2() / (k as f64).sqrt();
        for j in 0..k {
            g[(j, j)] += o.reg * scale * src.evals[j].max(0.0) / l1;
        }
    }
    let resid = Mat::from_fn(pairs_s.len(), 3, |p, c| sy[(pairs_d[p], c)] - sx[(pairs_s[p], c)]);
    let rhs = phi_p.transpose() * &resid;
    let llt = g.llt(Side::Lower);
    st.tau = match llt {
        Ok(l) => l.solve(&rhs),
        Err(_) => g.partial_piv_lu().solve(&rhs),
    };
    // C: least squares Φ_X(P) C ≈ Φ_Y(Q), weighted by source area, then orthogonalised.
    let kc = kk;
    let wsq: Vec<f64> = pairs_s.iter().map(|&i| src.mass[i].sqrt()).collect();
    let a = Mat::from_fn(pairs_s.len(), kc, |p, j| wsq[p] * src.phi[(pairs_s[p], j)]);
    let bm = Mat::from_fn(pairs_s.len(), kc, |p, j| wsq[p] * dst.phi[(pairs_d[p], j)]);
    let ata = a.transpose() * &a;
    let atb = a.transpose() * &bm;
    let c = match ata.llt(Side::Lower) {
        Ok(l) => l.solve(&atb),
        Err(_) => ata.partial_piv_lu().solve(&atb),
    };
    if !(st.cfixed && k <= 20) {
        st.c = Some(orthogonalize(&c));
    }
    obj
}

/// τ and C fitted to the correspondences (i, map[i]) at shell size k.
fn init_from_map(
    src: &Side3,
    dst: &Side3,
    xs: MatRef<'_, f64>,
    mass_s: &[f64],
    mass_d: &[f64],
    st: &mut State,
    map: &[usize],
    k: usize,
) {
    let kmax = src.phi.ncols().min(dst.phi.ncols());
    let w = shell_weights(k, kmax);
    let kk = w.len();
    let sx = src.smoothed(xs, &w, mass_s);
    let sy = dst.smoothed(dst.x.as_ref(), &w, mass_d);
    let pairs_s: Vec<usize> = (0..src.n()).collect();
    let phi_p = rows_of(src.phi.subcols(0, k), &pairs_s);
    let g = phi_p.transpose() * &phi_p;
    let resid = Mat::from_fn(pairs_s.len(), 3, |p, c| sy[(map[p], c)] - sx[(pairs_s[p], c)]);
    let rhs = phi_p.transpose() * &resid;
    st.tau = g.partial_piv_lu().solve(&rhs);
    let wsq: Vec<f64> = pairs_s.iter().map(|&i| src.mass[i].sqrt()).collect();
    let a = Mat::from_fn(pairs_s.len(), kk, |p, j| wsq[p] * src.phi[(pairs_s[p], j)]);
    let bm = Mat::from_fn(pairs_s.len(), kk, |p, j| wsq[p] * dst.phi[(map[p], j)]);
    let c = (a.transpose() * &a).partial_piv_lu().solve(&(a.transpose() * &bm));
    st.c = Some(orthogonalize(&c));
}

fn schedule(k_max: usize, layers: usize) -> Vec<usize> {
    let mut ks: Vec<usize> = (6..=20).collect();
    if k_max > 20 {
        let hi = ((k_max - 20) as f64).powf(0.25);
        for i in 1..=layers {
            let v = 1.0 + (hi - 1.0) * i as f64 / layers as f64;
            let k = 20 + v.powi(4).round() as usize;
            if k > *ks.last().unwrap() {
                ks.push(k.min(k_max));
            }
        }
    }
    ks
}

/// Euclidean farthest-point samples (deterministic: starts at the vertex farthest from the centroid).
fn fps(x: MatRef<'_, f64>, count: usize) -> Vec<usize> {
    let n = x.nrows();
    if count == 0 || count >= n {
        return (0..n).collect();
    }
    let d2 = |i: usize, j: usize| (0..3).map(|c| (x[(i, c)] - x[(j, c)]).powi(2)).sum::<f64>();
    let c = [0, 1, 2].map(|k| (0..n).map(|i| x[(i, k)]).sum::<f64>() / n as f64);
    let first = (0..n)
        .max_by(|&a, &b| {
            let da: f64 = (0..3).map(|k| (x[(a, k)] - c[k]).powi(2)).sum();
            let db: f64 = (0..3).map(|k| (x[(b, k)] - c[k]).powi(2)).sum();
            da.total_cmp(&db)
        })
        .unwrap_or(0);
    let mut dist: Vec<f64> = (0..n).map(|i| d2(i, first)).collect();
    let mut out = vec![first];
    while out.len() < count {
        let next = (0..n).max_by(|&a, &b| dist[a].total_cmp(&dist[b])).unwrap_or(0);
        out.push(next);
        for i in 0..n {
            let d = d2(i, next);
            if d < dist[i] {
                dist[i] = d;
            }
        }
    }
    out.sort_unstable();
    out
}

/// Everything one side needs across layers.
struct Prep<'a> {
    mesh: &'a TriMesh,
    phi: MatRef<'a, f64>,
    evals: &'a [f64],
    mass_orig: &'a [f64],
    /// normalised mass (sums to 1)
    w: Vec<f64>,
    /// Φᵀ M x of the normalised coordinates (K × 3)
    coef: Mat<f64>,
}

impl<'a> Prep<'a> {
    fn new(shape: &'a Shape) -> Self {
        let side = Side3::new(shape);
        let sp = shape.spectrum();
        let m = &sp.mass.diagonal;
        let mx = Mat::from_fn(side.n(), 3, |i, k| m[i] * side.x[(i, k)]);
        let coef = sp.evecs.transpose() * &mx;
        Prep { mesh: shape.mesh(), phi: sp.evecs.as_ref(), evals: &sp.evals, mass_orig: m, w: side.mass, coef }
    }
    fn n(&self) -> usize {
        self.phi.nrows()
    }
    /// Smoothed shell (all vertices) with weights, rotated by r and shifted by t.
    fn shell(&self, weights: &[f64], r: &R3, t: [f64; 3]) -> Mat<f64> {
        let kk = weights.len();
        let c = Mat::from_fn(kk, 3, |j, k| weights[j] * (0..3).map(|q| r[k][q] * self.coef[(j, q)]).sum::<f64>());
        let mut out = self.phi.subcols(0, kk) * &c;
        for i in 0..out.nrows() {
            for k in 0..3 {
                out[(i, k)] += t[k];
            }
        }
        out
    }
}

#[derive(Clone)]
pub struct Hyp {
    pub name: String,
    pub r: R3,
    pub t: [f64; 3],
    pub c: Option<Mat<f64>>,
}

struct Run {
    tau: Mat<f64>,
    c: Option<Mat<f64>>,
    cfixed: bool,
    fwd: Vec<usize>,
    obj: f64,
}

const ID: R3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// One layer on the index sets `ss` (source) and `sd` (target). Updates τ and C; returns the objective.
fn layer2(src: &Prep, dst: &Prep, h: &Hyp, run: &mut Run, k: usize, ss: &[usize], sd: &[usize], o: &ShellOptions, final_map: bool) {
    let kmax = src.phi.ncols().min(dst.phi.ncols());
    let w = shell_weights(k, kmax);
    let kk = w.len();
    let sx = src.shell(&w, &h.r, h.t);
    let sy = dst.shell(&w, &ID, [0.0; 3]);
    let kt = run.tau.nrows().min(k);
    let morph = &sx + src.phi.subcols(0, kt) * run.tau.as_ref().subrows(0, kt);
    let nx = vertex_normals(src.mesh, morph.as_ref());
    let ny = vertex_normals(dst.mesh, sy.as_ref());
    let damping = if k > 10 { o.normal } else { 0.0 };
    let scale_y = fro(sy.as_ref()) / (sy.nrows() as f64).sqrt();
    let an = damping * scale_y;
    if std::env::var_os("MATCH_DEBUG").is_some() {
        eprintln!("LAB k {k} scale {scale_y:.5} tau {} norm_sx {:.4} norm_sy {:.4}", run.tau.nrows(), sx.norm_l2(), sy.norm_l2());
    }
    let (fx, fy, kf) = match &run.c {
        Some(c) => {
            let kc = c.nrows().min(kk);
            let kf = k.min(c.ncols());
            let fx = src.phi.subcols(0, kc) * c.as_ref().submatrix(0, 0, kc, kf);
            let fw = if k <= 20 { o.feat_coarse } else { o.feat };
            let fy_norm = (kf as f64 / dst.n() as f64).sqrt(); // rough rms of Φ columns: unnormalised rows
            let _ = fy_norm;
            let rms_y = fro(dst.phi.subcols(0, kf)) / (dst.n() as f64).sqrt();
            let b = fw * scale_y / rms_y.max(1e-12);
            (Some(fx), Some(b), kf)
        }
        None => (None, None, 0),
    };
    let dims = 6 + kf;
    let emb_s = |idx: &[usize]| {
        Mat::from_fn(idx.len(), dims, |p, c| {
            let i = idx[p];
            if c < 3 {
                morph[(i, c)]
            } else if c < 6 {
                an * nx[(i, c - 3)]
            } else {
                fy.unwrap_or(0.0) * w[c - 6] * fx.as_ref().map_or(0.0, |f| f[(i, c - 6)])
            }
        })
    };
    let emb_d = |idx: &[usize]| {
        Mat::from_fn(idx.len(), dims, |p, c| {
            let j = idx[p];
            if c < 3 {
                sy[(j, c)]
            } else if c < 6 {
                an * ny[(j, c - 3)]
            } else {
                fy.unwrap_or(0.0) * w[c - 6] * dst.phi[(j, c - 6)]
            }
        })
    };
    if final_map {
        let all_s: Vec<usize> = (0..src.n()).collect();
        let all_d: Vec<usize> = (0..dst.n()).collect();
        run.fwd = nearest_rows(emb_s(&all_s).as_ref(), emb_d(&all_d).as_ref()).unwrap();
        return;
    }
    let (es, ed) = (emb_s(ss), emb_d(sd));
    let fwd: Vec<usize> = nearest_rows(es.as_ref(), ed.as_ref()).unwrap();
    let bwd: Vec<usize> = nearest_rows(ed.as_ref(), es.as_ref()).unwrap();
    let dist = |p: usize, q: usize| -> f64 { (0..6).map(|c| (es[(p, c)] - ed[(q, c)]).powi(2)).sum::<f64>().sqrt() };
    if std::env::var_os("MATCH_DEBUG").is_some() {
        eprintln!("LAB there {:.5}", (0..ss.len()).map(|p| dist(p, fwd[p])).sum::<f64>() / ss.len() as f64);
    }
    run.obj = 0.5
        * ((0..ss.len()).map(|p| dist(p, fwd[p])).sum::<f64>() / ss.len() as f64
            + (0..sd.len()).map(|q| dist(bwd[q], q)).sum::<f64>() / sd.len() as f64)
        / scale_y;
    if o.defw > 0.0 && kt > 0 {
        let disp = &morph - &sx;
        let rms = ((0..disp.nrows()).map(|i| src.w[i] * (disp[(i, 0)].powi(2) + disp[(i, 1)].powi(2) + disp[(i, 2)].powi(2))).sum::<f64>()).sqrt();
        run.obj += o.defw * rms / scale_y;
    }
    let pairs_s: Vec<usize> = ss.iter().copied().chain(bwd.iter().map(|&p| ss[p])).collect();
    let pairs_d: Vec<usize> = fwd.iter().map(|&q| sd[q]).chain(sd.iter().copied()).collect();
    let phi_p = rows_of(src.phi.subcols(0, k), &pairs_s);
    let mut g = phi_p.transpose() * &phi_p;
    if o.reg > 0.0 {
        let l1 = src.evals[1].max(1e-12);
        let scale = (0..k).map(|j| g[(j, j)]).sum::<f64>() / k as f64;
        for j in 0..k {
            g[(j, j)] += o.reg * scale * src.evals[j].max(0.0) / l1;
        }
    }
    let resid = Mat::from_fn(pairs_s.len(), 3, |p, c| sy[(pairs_d[p], c)] - sx[(pairs_s[p], c)]);
    let rhs = phi_p.transpose() * &resid;
    run.tau = match g.llt(Side::Lower) {
        Ok(l) => l.solve(&rhs),
        Err(_) => g.partial_piv_lu().solve(&rhs),
    };
    if !(run.cfixed && k <= 20) {
        let a = rows_of(src.phi.subcols(0, kk), &pairs_s);
        let bm = rows_of(dst.phi.subcols(0, kk), &pairs_d);
        let ata = a.transpose() * &a;
        let atb = a.transpose() * &bm;
        let c = match ata.llt(Side::Lower) {
            Ok(l) => l.solve(&atb),
            Err(_) => ata.partial_piv_lu().solve(&atb),
        };
        run.c = Some(orthogonalize(&c));
    }
    run.fwd = pairs_d[..ss.len()].to_vec();
}

/// C (kk × kk, Φ_X C ≈ Π Φ_Y) of a point map src → dst.
fn c_of_map(src: &Prep, dst: &Prep, img: &[usize], kk: usize) -> Mat<f64> {
    let kk = kk.min(src.phi.ncols()).min(dst.phi.ncols());
    let a = src.phi.subcols(0, kk);
    let m = src.mass_orig;
    let b = Mat::from_fn(src.n(), kk, |p, j| m[p] * dst.phi[(img[p], j)]);
    orthogonalize(&(a.transpose() * &b))
}

pub fn shells(s: &Shape, t: &Shape, o: &ShellOptions) -> (PointMap, String, Vec<(String, f64, PointMap)>) {
    let src = Prep::new(s);
    let dst = Prep::new(t);
    let xs = Side3::new(s).x;
    let xd = Side3::new(t).x;
    let mut hyps: Vec<Hyp> = Vec::new();
    let mut info0 = String::new();
    let mut diag0: Vec<(String, f64, PointMap)> = Vec::new();
    if o.rigid {
        let (ax, ay) = (principal_axes(xs.as_ref(), &src.w), principal_axes(xd.as_ref(), &dst.w));
        for signs in 0..8u32 {
            let sg = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
            let r: R3 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| ay[k][i] * sg[k] * ax[k][j]).sum::<f64>()));
            let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
            if det > 0.0 {
                hyps.push(Hyp { name: format!("pa{signs}"), r, t: [0.0; 3], c: None });
            }
        }
    }
    if o.intrinsic || o.cfix {
        let ti = std::time::Instant::now();
        let m = point_map(s, t, &PointMapOptions::default()).unwrap().map;
        info0 = format!("[intr {:.2}s] ", ti.elapsed().as_secs_f64());
        let img = m.images();
        let b = rows_of(xd.as_ref(), img);
        let (rot, tr) = kabsch(xs.as_ref(), b.as_ref(), &src.w);
        if o.intrinsic {
            hyps.push(Hyp { name: "intr".into(), r: rot, t: tr, c: None });
        }
        if o.cfix {
            hyps.push(Hyp { name: "intrC".into(), r: rot, t: tr, c: Some(c_of_map(&src, &dst, img, 29)) });
        }
    }
    if o.ivar > 0.0 {
        for (vi, (kf, ow)) in [(30usize, 0.1f64), (50, 0.1), (30, 0.5), (50, 0.5), (20, 0.1)].iter().enumerate() {
            let pipeline = modlat_fmap::PipelineOptions {
                energy: modlat_fmap::FmapEnergy { k_source: *kf, k_target: *kf, orientation: *ow, ..Default::default() },
                zoomout: None,
                ..Default::default()
            };
            let (m, _) = modlat_fmap::point_map_between((s.mesh(), s.spectrum()), (t.mesh(), t.spectrum()), &pipeline).unwrap();
            let img = m.images();
            let b = rows_of(xd.as_ref(), img);
            let (rot, tr) = kabsch(xs.as_ref(), b.as_ref(), &src.w);
            hyps.push(Hyp { name: format!("iv{vi}"), r: rot, t: tr, c: Some(c_of_map(&src, &dst, img, 29)) });
            diag0.push((format!("iv{vi}raw"), 0.0, m));
        }
    }
    let ks = schedule(o.k_max, o.layers);
    let coarse: Vec<usize> = ks.iter().copied().filter(|&k| k <= 20).collect();
    let fine: Vec<usize> = ks.iter().copied().filter(|&k| k > 20).collect();
    let ssc = fps(xs.as_ref(), o.samples);
    let sdc = fps(xd.as_ref(), o.samples);
    let mut info = info0;
    let mut diag = diag0;
    let t_coarse = std::time::Instant::now();
    let mut runs: Vec<(Hyp, Run)> = Vec::new();
    for h in &hyps {
        let mut run = Run { tau: Mat::zeros(0, 3), c: h.c.clone(), cfixed: h.c.is_some(), fwd: vec![], obj: 0.0 };
        for &k in &coarse {
            layer2(&src, &dst, h, &mut run, k, &ssc, &sdc, o, false);
        }
        info.push_str(&format!("{}={:.4} ", h.name, run.obj));
        runs.push((h.clone(), run));
    }
    info.push_str(&format!("[coarse {:.2}s] ", t_coarse.elapsed().as_secs_f64()));
    runs.sort_by(|a, b| a.1.obj.total_cmp(&b.1.obj));
    runs.truncate(o.top.max(1));
    let ssf = fps(xs.as_ref(), o.samples_fine);
    let sdf = fps(xd.as_ref(), o.samples_fine);
    let last = *ks.last().unwrap();
    let mut finals: Vec<(f64, String, Vec<usize>)> = Vec::new();
    for (h, mut run) in runs {
        let tf = std::time::Instant::now();
        run.cfixed = false;
        for &k in &fine {
            layer2(&src, &dst, &h, &mut run, k, &ssf, &sdf, o, false);
        }
        let fobj = run.obj;
        layer2(&src, &dst, &h, &mut run, last, &ssf, &sdf, o, true);
        let (rf, _) = reversed_fraction(s.mesh(), t.mesh(), &run.fwd);
        let score = match o.select as usize {
            0 => fobj,
            1 => rf,
            _ => fobj * (1.0 + 20.0 * rf),
        };
        diag.push((format!("{}F", h.name), fobj, PointMap::new(run.fwd.clone(), dst.n()).unwrap()));
        finals.push((score, h.name.clone(), run.fwd));
        info.push_str(&format!("[fine {:.2}s] ", tf.elapsed().as_secs_f64()));
    }
    finals.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (_, name, fwd) = finals.swap_remove(0);
    info.push_str(&format!("-> {name}"));
    (PointMap::new(fwd, dst.n()).unwrap(), info, diag)
}

/// Fraction of the source area (over faces whose image is a proper triangle) whose image
/// triangle is oriented against the target's normals: ≈ 0 for an orientation-preserving map,
/// ≈ 1 for a mirror map, the flipped share for a partial flip.
pub fn reversed_fraction(src: &TriMesh, dst: &TriMesh, images: &[usize]) -> (f64, f64) {
    let pd = dst.positions();
    let pos = Mat::from_fn(pd.len(), 3, |i, k| pd[i][k]);
    let n = vertex_normals(dst, pos.as_ref());
    let (mut rev, mut det, mut total) = (0.0, 0.0, 0.0);
    for (f, face) in src.faces().iter().enumerate() {
        let a = src.face_area(f);
        total += a;
        let [i, j, k] = face.map(|v| images[v]);
        if i == j || j == k || i == k {
            continue;
        }
        let (p, q, r) = (pd[i], pd[j], pd[k]);
        let e1 = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        let e2 = [r[0] - p[0], r[1] - p[1], r[2] - p[2]];
        let cr = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
        let s: f64 = (0..3).map(|c| cr[c] * (n[(i, c)] + n[(j, c)] + n[(k, c)])).sum();
        det += a;
        if s < 0.0 {
            rev += a;
        }
    }
    (if det > 0.0 { rev / det } else { f64::NAN }, det / total)
}

/// Mean |d_X(a, b) − d_Y(T a, T b)| / √area_Y over pairs of `count` farthest-point samples of the
/// source (edge-graph distances), and the mean d_X for scale.
pub fn geodesic_distortion(src: &TriMesh, dst: &TriMesh, images: &[usize], count: usize) -> f64 {
    let gx = modlat_geodesic::EdgeGraph::new(src);
    let gy = modlat_geodesic::EdgeGraph::new(dst);
    let p = src.positions();
    let x = Mat::from_fn(p.len(), 3, |i, k| p[i][k]);
    let samples = fps(x.as_ref(), count);
    let imgs: Vec<usize> = samples.iter().map(|&s| images[s]).collect();
    let dx = gx.distances_from_each(&samples).unwrap();
    let dy = gy.distances_from_each(&imgs).unwrap();
    let (mut sum, mut n) = (0.0, 0.0);
    for a in 0..samples.len() {
        for b in 0..a {
            sum += (dx[(samples[b], a)] - dy[(imgs[b], a)]).abs();
            n += 1.0;
        }
    }
    sum / n / dst.total_area().sqrt()
}

/// Scale-invariant HKS (times t·λ₁ ∈ {0.5 … 50}), each column divided by its area-weighted mean.
pub fn hks_si(shape: &Shape) -> Mat<f64> {
    let sp = shape.spectrum();
    let n = sp.evecs.nrows();
    let k = sp.evals.len();
    let l1 = sp.evals.iter().copied().find(|&l| l > 1e-8).unwrap_or(1.0);
    let ts: Vec<f64> = (0..8).map(|i| 0.5 * 100f64.powf(i as f64 / 7.0) / l1).collect();
    let m = &sp.mass.diagonal;
    let total: f64 = m.iter().sum();
    let mut out = Mat::zeros(n, ts.len());
    for (c, &t) in ts.iter().enumerate() {
        for i in 0..n {
            out[(i, c)] = (0..k).map(|j| (-sp.evals[j].max(0.0) * t).exp() * sp.evecs[(i, j)].powi(2)).sum::<f64>();
        }
        let mean: f64 = (0..n).map(|i| m[i] * out[(i, c)]).sum::<f64>() / total;
        for i in 0..n {
            out[(i, c)] /= mean;
        }
    }
    out
}

/// Area-weighted mean of |log(h_X(i) / h_Y(T i))| over the columns.
pub fn hks_mismatch(hx: &Mat<f64>, hy: &Mat<f64>, mass: &[f64], images: &[usize]) -> f64 {
    let total: f64 = mass.iter().sum();
    let mut s = 0.0;
    for i in 0..hx.nrows() {
        let mut d = 0.0;
        for c in 0..hx.ncols() {
            d += (hx[(i, c)].max(1e-12) / hy[(images[i], c)].max(1e-12)).ln().abs();
        }
        s += mass[i] * d / hx.ncols() as f64;
    }
    s / total
}
