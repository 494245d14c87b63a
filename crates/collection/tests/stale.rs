//! Writes computed from an earlier state of the collection: an add with its
//! member files is refused after a re-solve (another generation) or after a
//! member it could have read was replaced, and goes through when other
//! members were only added meanwhile; a whole-collection rewrite is refused
//! after any add.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{collection_with, module, names, scratch};
use modlat_collection::{CollectionError, NewFile};

fn extra(name: &str, what: &str) -> Vec<NewFile> {
    vec![NewFile { role: "basis".into(), file: format!("{name}.{what}.bin"), bytes: what.as_bytes().to_vec() }]
}

#[test]
fn an_add_goes_through_other_adds_but_not_a_resolve_or_a_replacement() {
    let dir = scratch("stale-add");
    let c = collection_with(&dir, &["a", "b"]);
    // Read, then another writer adds "c": the add of "d" computed from the
    // earlier state still commits (it read none of c's files).
    let seen = c.read().unwrap();
    c.add(&module("c"), "other", false).unwrap();
    c.add_with_files(&module("d"), "test", false, &extra("d", "x"), Some(&seen)).unwrap();
    assert_eq!(names(&dir), ["a", "b", "c", "d"]);
    assert_eq!(c.member_file(&c.read().unwrap(), "d", "basis").unwrap(), b"x");

    // A member it read was replaced meanwhile: refused, nothing written.
    let seen = c.read().unwrap();
    c.add(&module("a"), "again", true).unwrap();
    let err = c.add_with_files(&module("e"), "test", false, &extra("e", "y"), Some(&seen)).unwrap_err();
    assert!(matches!(err, CollectionError::Stale { .. }), "{err}");
    assert!(err.to_string().contains("'a' was replaced"), "{err}");
    assert_eq!(names(&dir), ["a", "b", "c", "d"]);

    // A re-solve committed another generation meanwhile: refused.
    let seen = c.read().unwrap();
    let now = c.read().unwrap();
    c.rewrite(&now, &[("b".to_string(), extra("b", "g1").remove(0))]).unwrap();
    let err = c.add_with_files(&module("e"), "test", false, &extra("e", "y"), Some(&seen)).unwrap_err();
    assert!(err.to_string().contains("generation 1"), "{err}");
    assert_eq!(names(&dir), ["a", "b", "c", "d"]);
    assert!(c.check().unwrap().passed());
}

#[test]
fn a_rewrite_is_refused_after_any_add() {
    let dir = scratch("stale-rewrite");
    let c = collection_with(&dir, &["a", "b"]);
    let seen = c.read().unwrap();
    c.add(&module("c"), "other", false).unwrap();
    let err = c.rewrite(&seen, &[("a".to_string(), extra("a", "g1").remove(0))]).unwrap_err();
    assert!(matches!(err, CollectionError::Stale { .. }), "{err}");
    assert_eq!(c.read().unwrap().generation(), 0);
    // From the current state it commits generation 1.
    let now = c.read().unwrap();
    let next = c.rewrite(&now, &[("a".to_string(), extra("a", "g1").remove(0))]).unwrap();
    assert_eq!(next.generation(), 1);
    assert_eq!(c.member_file(&next, "a", "basis").unwrap(), b"g1");
}
