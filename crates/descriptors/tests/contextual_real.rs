//! The geodesic and spin-image families on real meshes: every column of
//! `agd:11,gsc:9,spin:3` varies over the shape (min-max normalisation
//! accepts it), on the fixture wolf and on a PSB mesh (when the shared data
//! is present).
#![allow(clippy::unwrap_used)]

mod common;

use modlat_descriptors::{DescriptorInput, DescriptorSpec};
use modlat_mesh::TriMesh;

const SPEC: &str = "agd:11,gsc:9,spin:3";

fn check(mesh: &TriMesh, what: &str) {
    let spec = DescriptorSpec::parse(SPEC).unwrap();
    let (d, resolved) = spec.compute(&DescriptorInput::new().with_mesh(mesh)).unwrap();
    assert_eq!((d.len(), resolved.n_columns()), (581, 581), "{what}");
    let n = d.normalized_min_max().unwrap_or_else(|e| panic!("{what}: {e}"));
    // Not a one-vertex spike either: every column is above a tenth of its
    // range on at least 10 vertices. (Some are rare on purpose: on the
    // machined Bearing the small spin image's bin straight above the vertex
    // is reached across narrow gaps only, on under 1 % of the vertices.)
    for j in 0..n.len() {
        let above = n.values.col(j).iter().filter(|&&x| x > 0.1).count();
        assert!(above >= 10, "{what}: column {} on {above} vertices", n.columns[j].name);
    }
}

#[test]
fn every_column_varies_on_the_fixture_wolf() {
    let path = common::fixtures().join("wolf0.off");
    check(&modlat_io::read_mesh(&path).unwrap(), "wolf0");
}

#[test]
fn every_column_varies_on_a_psb_mesh() {
    let Some(data) = common::data_dir() else { return };
    let path = data.join("psb/Bearing/344.off");
    common::require_data(path.is_file(), &path);
    if path.is_file() {
        check(&modlat_io::read_mesh(&path).unwrap(), "psb Bearing/344");
    }
}
