//! Held-out descriptors carried from one TOSCA wolf to another through the
//! latent space, scored against the identity ground truth (the two poses
//! share their vertex order).
//!
//! `cargo run --release -p modlat --example transfer_wolves`

use modlat::descriptors::holdout_every;
use modlat::eval::{Correspondence, ErrorSummary, relative_errors_percent};
use modlat::{Method, Shape, Transfer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = Shape::load(modlat::fixture("wolf0.off"), 200)?;
    let b = Shape::load(modlat::fixture("wolf1.off"), 200)?;
    // Scales resolved once, on the source, and reused on the target.
    let spec = a.resolve("hks:50,wks:50,curv:50")?;
    let (da, db) = (a.descriptors(&spec)?, b.descriptors(&spec)?);
    // Every 5th descriptor is held out of training.
    let split = holdout_every(&da.columns, 5, 2)?;
    let method = Method::default();
    let names = |d: &modlat::Descriptors| split.train.iter().map(|&c| d.columns[c].name.clone()).collect();
    let key = modlat::spec_key(&spec) + "/train";
    let (ma, _) = method.module.build("wolf0", &key, names(&da), Shape::columns(&da, &split.train).as_ref())?;
    let (mb, _) = method.module.build("wolf1", &key, names(&db), Shape::columns(&db, &split.train).as_ref())?;
    let transfer = modlat::transfer(&ma, &mb, &method)?;
    let test = Shape::columns(&da, &split.test);
    let moved = transfer.transfer(test.as_ref())?;
    let truth = Shape::columns(&db, &split.test);
    let errors = relative_errors_percent(
        moved.values.as_ref(),
        truth.as_ref(),
        test.as_ref(),
        &Correspondence::identity(a.n_vertices()),
    )?;
    let summary = ErrorSummary::of(&errors)?;
    println!(
        "{} held-out descriptors wolf0 -> wolf1 ({}): cross-error mean {:.2} %, median {:.2} %, max {:.2} %",
        errors.len(),
        transfer.method(),
        summary.mean,
        summary.median,
        summary.max
    );
    Ok(())
}
