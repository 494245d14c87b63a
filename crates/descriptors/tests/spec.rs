//! The spec language, its TOML form, resolution, normalisation and splits.
#![allow(clippy::unwrap_used)]

use faer::Mat;
use modlat_descriptors::{
    Column, DescriptorError, DescriptorSpec, Descriptors, FamilyKind, FamilySpec, Hks, ResolvedFamily, ResolvedSpec,
    Wks, holdout_every,
};
use proptest::prelude::*;

fn spec_error(spec: &str) -> (usize, String, String) {
    match DescriptorSpec::parse(spec) {
        Err(DescriptorError::Spec { position, token, reason, .. }) => (position, token, reason),
        other => panic!("{spec:?} should fail to parse, got {other:?}"),
    }
}

#[test]
fn parses_the_documented_examples() {
    let s = DescriptorSpec::parse("hks:50,wks:50,curv:50").unwrap();
    assert_eq!(s.families.len(), 3);
    assert_eq!(s.families[1], FamilySpec::new(FamilyKind::Wks, 50));
    assert_eq!(s.n_columns(), 150);
    let s = DescriptorSpec::parse(" hks:20@t=[1e-3, 1e-1]@scaled , wks:5@e=[-1,2.5]@sigma=0.3,sihks:6@per_octave=8")
        .unwrap();
    assert_eq!(s.families[0].t, Some([1e-3, 1e-1]));
    assert!(s.families[0].scaled);
    assert_eq!(s.families[1].e, Some([-1.0, 2.5]));
    assert_eq!(s.families[1].sigma, Some(0.3));
    assert_eq!(s.families[2].per_octave, Some(8));
    assert_eq!(s.to_string(), "hks:20@t=[0.001,0.1]@scaled,wks:5@e=[-1.0,2.5]@sigma=0.3,sihks:6@per_octave=8");
}

#[test]
fn parse_errors_point_at_the_offending_token() {
    let cases: &[(&str, usize, &str, &str)] = &[
        ("hkz:5", 0, "hkz", "unknown family"),
        ("hks:5,wks:x", 10, "x", "whole number"),
        ("hks:5, gauss:0", 13, "0", "at least 1"),
        ("hks:5@t=[1,2", 8, "[1,2", "unclosed"),
        ("hks:5@t=1,2]", 11, "]", "unmatched"),
        ("hks:5@e=[1,2]", 6, "e=[1,2]", "no energies"),
        ("wks:5@t=[1,2]", 6, "t=[1,2]", "log-energies"),
        ("hks:5@t=[2,1]", 6, "t=[2,1]", "0 < a <= b"),
        ("hks:5@t=[0.1,nan]", 13, "nan", "finite number"),
        ("hks:5@t=[1,2,3]", 8, "[1,2,3]", "exactly two"),
        ("curv:5@foo", 7, "foo", "unknown option"),
        ("curv:5@scaled", 7, "scaled", "only hks"),
        ("hks:5@scaled@scaled", 13, "scaled", "twice"),
        ("hks:5,,wks:3", 6, "", "empty family"),
        ("hks", 0, "hks", "family:count"),
        ("  ", 0, "  ", "empty spec"),
        ("wks:1@e=[1,1]", 6, "e=[1,1]", "sigma"),
        ("wks:3@sigma=-1", 6, "sigma=-1", "> 0"),
        ("sihks:3@per_octave=0", 8, "per_octave=0", "at least 1"),
        ("hks:3@t", 6, "t", "needs a value"),
    ];
    for &(spec, position, token, reason) in cases {
        let (p, t, r) = spec_error(spec);
        assert_eq!((p, t.as_str()), (position, token), "{spec:?}: {r}");
        assert!(r.contains(reason), "{spec:?}: reason {r:?} should mention {reason:?}");
        // The message shows the spec, the offset and the token.
        let message = DescriptorSpec::parse(spec).unwrap_err().to_string();
        assert!(message.contains(&format!("at byte {position}")), "{message}");
    }
}

#[test]
fn toml_form_round_trips_and_is_checked() {
    let s = DescriptorSpec::parse("hks:20@t=[0.001,0.1]@scaled,wks:50,curv:50@t=[1e-4,1e-2]").unwrap();
    let text = s.to_toml().unwrap();
    assert!(text.contains("[[families]]"), "{text}");
    assert_eq!(DescriptorSpec::from_toml(&text).unwrap(), s);
    let written =
        "[[families]]\nkind = \"hks\"\ncount = 10\nt = [0.01, 1.0]\n\n[[families]]\nkind = \"gauss\"\ncount = 4\n";
    let s = DescriptorSpec::from_toml(written).unwrap();
    assert_eq!(s.to_string(), "hks:10@t=[0.01,1.0],gauss:4");
    let err = DescriptorSpec::from_toml("[[families]]\nkind = \"hks\"\ncount = 3\nsigma = 0.2\n").unwrap_err();
    assert!(err.to_string().contains("only wks"), "{err}");
    let err = DescriptorSpec::from_toml("[[families]]\nkind = \"hks\"\ncount = 3\nbogus = 1\n").unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");
    let err = DescriptorSpec::from_toml("[[families]]\nkind = \"hkx\"\ncount = 3\n").unwrap_err();
    assert!(err.to_string().contains("hkx"), "{err}");
}

fn family_strategy() -> impl Strategy<Value = FamilySpec> {
    let range = (1e-6f64..1e3, 1.0f64..100.0).prop_map(|(a, r)| [a, a * r]);
    (
        0usize..5,
        1usize..80,
        proptest::option::of(range),
        any::<bool>(),
        proptest::option::of(0.01f64..2.0),
        proptest::option::of(1usize..40),
    )
        .prop_map(|(k, count, t, flag, sigma, per_octave)| {
            let kind = FamilyKind::ALL[k];
            let mut f = FamilySpec::new(kind, count);
            match kind {
                FamilyKind::Wks => {
                    f.e = t.map(|[a, b]| [a.ln(), b.ln() + 1.0]);
                    f.sigma = sigma;
                    // One energy in an explicit range has no step for the
                    // variance rule: the parser rightly asks for a σ then.
                    if count == 1 && f.e.is_some() && f.sigma.is_none() {
                        f.sigma = Some(0.5);
                    }
                }
                FamilyKind::Hks => {
                    f.t = t;
                    f.scaled = flag;
                }
                FamilyKind::Sihks => {
                    f.t = t;
                    f.per_octave = per_octave;
                }
                _ => f.t = t,
            }
            f
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn display_and_toml_round_trip(families in proptest::collection::vec(family_strategy(), 1..5)) {
        let spec = DescriptorSpec { families };
        prop_assert_eq!(DescriptorSpec::parse(&spec.to_string()).unwrap(), spec.clone());
        prop_assert_eq!(DescriptorSpec::from_toml(&spec.to_toml().unwrap()).unwrap(), spec);
    }
}

#[test]
fn explicit_ranges_resolve_without_any_input() {
    let s = DescriptorSpec::parse("hks:3@t=[0.01,1],wks:3@e=[0,2],curv:2@t=[0.1,0.4]").unwrap();
    let r = s.resolve(&Default::default()).unwrap();
    let ResolvedFamily::Hks(h) = &r.families[0] else { panic!() };
    for (a, b) in h.times.iter().zip([0.01, 0.1, 1.0]) {
        assert!((a - b).abs() < 1e-12 * b);
    }
    let ResolvedFamily::Wks(w) = &r.families[1] else { panic!() };
    assert_eq!(w.energies, vec![0.0, 1.0, 2.0]);
    assert!((w.sigma - 7.0).abs() < 1e-12, "variance rule: 7 × step 1");
    let ResolvedFamily::Curv(c) = &r.families[2] else { panic!() };
    assert!((c.times[1] - 0.4).abs() < 1e-12);
    // JSON round trip of the resolved parameters.
    let json = serde_json::to_string(&r).unwrap();
    assert!(json.contains("\"kind\":\"hks\""), "{json}");
    let back: ResolvedSpec = serde_json::from_str(&json).unwrap();
    assert_eq!(back, r);
    // Auto scales need their input; the message says which.
    let err = DescriptorSpec::parse("wks:3").unwrap().resolve(&Default::default()).unwrap_err();
    assert!(err.to_string().contains("wks needs a spectrum"), "{err}");

    // Interleaved scales lie strictly between the training scales.
    let test = r.interleaved();
    let ResolvedFamily::Hks(ht) = &test.families[0] else { panic!() };
    assert_eq!(ht.times.len(), 2);
    assert!(ht.times[0] > h.times[0] && ht.times[0] < h.times[1] && ht.times[1] < h.times[2]);
    let ResolvedFamily::Wks(wt) = &test.families[1] else { panic!() };
    assert_eq!(wt.energies, vec![0.5, 1.5]);
    assert_eq!(test.n_columns(), 5);
}

fn toy(columns: Vec<Vec<f64>>, names: &[&str]) -> Descriptors {
    let n = columns[0].len();
    let values = Mat::from_fn(n, columns.len(), |i, j| columns[j][i]);
    Descriptors::new(values, names.iter().map(|s| Column::named("toy", *s)).collect()).unwrap()
}

#[test]
fn min_max_normalisation_and_its_errors() {
    let d = toy(vec![vec![1.0, 3.0, 2.0], vec![-5.0, 5.0, 0.0]], &["a", "b"]);
    let n = d.normalized_min_max().unwrap();
    assert_eq!(n.values.col(0).iter().copied().collect::<Vec<_>>(), vec![0.0, 1.0, 0.5]);
    assert_eq!(n.values.col(1).iter().copied().collect::<Vec<_>>(), vec![0.0, 1.0, 0.5]);

    let d = toy(vec![vec![1.0, 3.0, 2.0], vec![0.25, 0.25, 0.25]], &["a", "hks[t=1]"]);
    let err = d.normalized_min_max().unwrap_err();
    assert_eq!(err, DescriptorError::ConstantColumn { index: 1, column: "hks[t=1]".into(), value: 0.25 });
    assert!(err.to_string().contains("hks[t=1]"));
    // Constant up to round-off is constant too.
    let d = toy(vec![vec![1.0, 1.0 + 1e-15, 1.0]], &["c"]);
    assert!(matches!(d.normalized_min_max(), Err(DescriptorError::ConstantColumn { .. })));

    let d = toy(vec![vec![1.0, 3.0, 2.0], vec![1.0, f64::NAN, 2.0]], &["a", "b"]);
    let err = d.normalized_min_max().unwrap_err();
    assert_eq!(err, DescriptorError::NonFinite { index: 1, column: "b".into(), vertex: 1 });
}

#[test]
fn concat_select_and_holdout() {
    let a = toy(vec![vec![1.0, 2.0], vec![3.0, 4.0]], &["a0", "a1"]);
    let b = toy(vec![vec![5.0, 6.0]], &["b0"]);
    let c = Descriptors::concat(&[a.clone(), b]).unwrap();
    assert_eq!(c.names(), ["a0", "a1", "b0"]);
    assert_eq!(c.values[(1, 2)], 6.0);
    let s = c.select(&[2, 0]).unwrap();
    assert_eq!(s.names(), ["b0", "a0"]);
    assert_eq!(s.values[(0, 1)], 1.0);
    assert!(matches!(c.select(&[3]), Err(DescriptorError::ColumnOutOfRange { index: 3, n_columns: 3 })));
    let short = toy(vec![vec![1.0]], &["s"]);
    assert!(Descriptors::concat(&[a, short]).is_err());

    // Every 5th column of each family held out, counted per family.
    let mut columns: Vec<Column> = (0..12).map(|i| Column::new("hks", &[("t", i as f64)])).collect();
    columns.extend((0..7).map(|i| Column::new("wks", &[("e", i as f64)])));
    let split = holdout_every(&columns, 5, 2).unwrap();
    assert_eq!(split.test, vec![2, 7, 14]);
    assert_eq!(split.train.len() + split.test.len(), 19);
    assert!(split.train.iter().all(|i| !split.test.contains(i)));
    assert!(holdout_every(&columns, 1, 0).is_err());
    assert!(holdout_every(&columns, 5, 5).is_err());
}

#[test]
fn column_names_are_short_and_params_exact() {
    let c = Column::new("hks", &[("t", 154.4875)]);
    assert_eq!(c.name, "hks[t=154.5]");
    assert_eq!(c.params["t"], 154.4875);
    assert_eq!(Column::new("wks", &[("e", -2.0), ("sigma", 0.125)]).name, "wks[e=-2,sigma=0.125]");
    assert_eq!(Column::new("hks", &[("t", 2.5e-7)]).name, "hks[t=2.500e-7]");
    let _ = (Hks { times: vec![], scaled: false }, Wks { energies: vec![], sigma: 1.0 });
}
