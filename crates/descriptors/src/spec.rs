//! The descriptor spec language: `hks:50,wks:50,curv:50`, with options
//! after `@` (`hks:20@t=[1e-3,1e-1]@scaled`), and the same structure in TOML.
//!
//! Grammar (whitespace around tokens is ignored):
//! ```text
//! spec   := family ("," family)*
//! family := kind ":" count ("@" option)*
//! kind   := hks | wks | sihks | curv | gauss | princ | pca | sdf | agd | gsc | spin
//! option := "t=[" a "," b "]"       times (hks, sihks, curv, gauss, princ, sdf), 0 < a <= b
//!         | "r=[" a "," b "]"       radii, 0 < a <= b: absolute (pca), in units of the
//!                                   mean geodesic distance (gsc), fractions of √area (spin)
//!         | "samples=" n            geodesic sample vertices (agd, gsc), n >= 1
//!         | "e=[" a "," b "]"       log-energies (wks), a <= b
//!         | "sigma=" x              WKS band width (wks), x > 0
//!         | "scaled"                divide HKS by the heat trace (hks)
//!         | "per_octave=" n         SI-HKS samples per doubling of t (sihks)
//! ```
//! TOML: `[[families]]` tables with `kind`, `count` and the same option names
//! (`t = [0.001, 0.1]`, `scaled = true`, …).

use std::fmt;

use crate::DescriptorError;

/// A descriptor family of the spec language.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FamilyKind {
    /// Heat kernel signature.
    Hks,
    /// Wave kernel signature.
    Wks,
    /// Scale-invariant heat kernel signature.
    Sihks,
    /// Multi-scale signed mean curvature.
    Curv,
    /// Multi-scale Gaussian curvature.
    Gauss,
    /// Principal curvatures, curvedness and shape index at several scales
    /// (four columns per scale).
    Princ,
    /// PCA of local neighbourhoods at several radii (three columns per radius).
    Pca,
    /// Shape diameter function at several diffusion times.
    Sdf,
    /// Average geodesic distance, its root mean square and quantiles of the
    /// geodesic distance distribution (one column per count).
    Agd,
    /// Geodesic shape contexts: a 5 distance × 6 normal-angle histogram per
    /// radius (30 columns per radius).
    Gsc,
    /// Spin images: a 10 × 10 image per support radius (100 columns per
    /// radius).
    Spin,
}

impl FamilyKind {
    /// Every kind, in the order of the grammar.
    pub const ALL: [FamilyKind; 11] = [
        FamilyKind::Hks,
        FamilyKind::Wks,
        FamilyKind::Sihks,
        FamilyKind::Curv,
        FamilyKind::Gauss,
        FamilyKind::Princ,
        FamilyKind::Pca,
        FamilyKind::Sdf,
        FamilyKind::Agd,
        FamilyKind::Gsc,
        FamilyKind::Spin,
    ];

    /// The spec-language name.
    pub fn name(self) -> &'static str {
        match self {
            FamilyKind::Hks => "hks",
            FamilyKind::Wks => "wks",
            FamilyKind::Sihks => "sihks",
            FamilyKind::Curv => "curv",
            FamilyKind::Gauss => "gauss",
            FamilyKind::Princ => "princ",
            FamilyKind::Pca => "pca",
            FamilyKind::Sdf => "sdf",
            FamilyKind::Agd => "agd",
            FamilyKind::Gsc => "gsc",
            FamilyKind::Spin => "spin",
        }
    }

    /// Columns per unit of a family's count: 4 for `princ` (κ₁, κ₂,
    /// curvedness, shape index per scale), 3 for `pca` (three eigenvalue
    /// ratios per radius), [`crate::DISTANCE_BINS`] × [`crate::ANGLE_BINS`]
    /// for `gsc` (one histogram per radius), [`crate::SPIN_ALPHA_BINS`] ×
    /// [`crate::SPIN_BETA_BINS`] for `spin` (one image per radius), 1
    /// otherwise.
    pub fn columns_per_count(self) -> usize {
        match self {
            FamilyKind::Princ => 4,
            FamilyKind::Pca => 3,
            FamilyKind::Gsc => crate::DISTANCE_BINS * crate::ANGLE_BINS,
            FamilyKind::Spin => crate::SPIN_ALPHA_BINS * crate::SPIN_BETA_BINS,
            _ => 1,
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// One family of a [`DescriptorSpec`]: a kind, a count and optional
/// absolute scales. Options that do not apply to the kind are errors.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilySpec {
    /// The family.
    pub kind: FamilyKind,
    /// Number of columns (frequencies for `sihks`; scales for `princ` and
    /// `pca`, see [`FamilyKind::columns_per_count`]).
    pub count: usize,
    /// Absolute time range `[a, b]`, log-spaced (hks, sihks, curv, gauss).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<[f64; 2]>,
    /// Radii `[a, b]`, log-spaced: absolute neighbourhood radii (pca), in
    /// units of the mean geodesic distance (gsc), fractions of `√area`
    /// (spin).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<[f64; 2]>,
    /// Absolute log-energy range `[a, b]`, evenly spaced (wks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub e: Option<[f64; 2]>,
    /// WKS band width σ (log-energy units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<f64>,
    /// HKS divided by the heat trace.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub scaled: bool,
    /// SI-HKS samples per doubling of time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub per_octave: Option<usize>,
    /// Geodesic sample vertices (agd, gsc).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
}

impl FamilySpec {
    /// `count` columns of `kind` with automatic scales.
    pub fn new(kind: FamilyKind, count: usize) -> Self {
        Self { kind, count, t: None, r: None, e: None, sigma: None, scaled: false, per_octave: None, samples: None }
    }

    /// Checks option applicability and domains; on failure returns the
    /// offending option's name and the reason.
    fn check(&self) -> Result<(), (&'static str, String)> {
        let k = self.kind;
        let kind = k.name();
        if self.count == 0 {
            return Err(("count", "count must be at least 1".into()));
        }
        if let Some([a, b]) = self.t {
            if k == FamilyKind::Wks {
                return Err(("t", "wks takes log-energies e=[a,b], not times".into()));
            }
            if matches!(k, FamilyKind::Pca | FamilyKind::Agd | FamilyKind::Gsc | FamilyKind::Spin) {
                return Err(("t", format!("{kind} takes no times")));
            }
            if !(a > 0.0 && a <= b && b.is_finite()) {
                return Err(("t", format!("time range must satisfy 0 < a <= b < inf, got [{a}, {b}]")));
            }
        }
        if let Some([a, b]) = self.r {
            if !matches!(k, FamilyKind::Pca | FamilyKind::Gsc | FamilyKind::Spin) {
                return Err(("r", format!("{kind} takes no radii (only pca, gsc and spin do)")));
            }
            if !(a > 0.0 && a <= b && b.is_finite()) {
                return Err(("r", format!("radius range must satisfy 0 < a <= b < inf, got [{a}, {b}]")));
            }
        }
        if let Some([a, b]) = self.e {
            if k != FamilyKind::Wks {
                return Err(("e", format!("{kind} takes no energies (only wks does)")));
            }
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return Err(("e", format!("energy range must be finite with a <= b, got [{a}, {b}]")));
            }
            if self.count > 1 && a == b {
                return Err(("e", format!("{} energies need a < b", self.count)));
            }
            if self.sigma.is_none() && self.count == 1 {
                return Err(("e", "one energy gives no step for the variance rule; add @sigma=…".into()));
            }
        }
        if let Some(s) = self.sigma {
            if k != FamilyKind::Wks {
                return Err(("sigma", format!("{kind} takes no sigma (only wks does)")));
            }
            if !(s > 0.0 && s.is_finite()) {
                return Err(("sigma", format!("sigma must be finite and > 0, got {s}")));
            }
        }
        if self.scaled && k != FamilyKind::Hks {
            return Err(("scaled", format!("{kind} has no scaled variant (only hks does)")));
        }
        if let Some(p) = self.per_octave {
            if k != FamilyKind::Sihks {
                return Err(("per_octave", format!("{kind} takes no per_octave (only sihks does)")));
            }
            if p == 0 {
                return Err(("per_octave", "per_octave must be at least 1".into()));
            }
        }
        if let Some(n) = self.samples {
            if !matches!(k, FamilyKind::Agd | FamilyKind::Gsc) {
                return Err(("samples", format!("{kind} takes no samples (only agd and gsc do)")));
            }
            if n == 0 {
                return Err(("samples", "samples must be at least 1".into()));
            }
        }
        Ok(())
    }
}

impl fmt::Display for FamilySpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.kind.name(), self.count)?;
        if let Some([a, b]) = self.t {
            write!(f, "@t=[{a:?},{b:?}]")?;
        }
        if let Some([a, b]) = self.r {
            write!(f, "@r=[{a:?},{b:?}]")?;
        }
        if let Some([a, b]) = self.e {
            write!(f, "@e=[{a:?},{b:?}]")?;
        }
        if let Some(s) = self.sigma {
            write!(f, "@sigma={s:?}")?;
        }
        if self.scaled {
            write!(f, "@scaled")?;
        }
        if let Some(p) = self.per_octave {
            write!(f, "@per_octave={p}")?;
        }
        if let Some(n) = self.samples {
            write!(f, "@samples={n}")?;
        }
        Ok(())
    }
}

/// A descriptor set: families computed side by side, in order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DescriptorSpec {
    /// The families.
    pub families: Vec<FamilySpec>,
}

impl fmt::Display for DescriptorSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, fam) in self.families.iter().enumerate() {
            if i > 0 {
                write!(f, ",")?;
            }
            write!(f, "{fam}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for DescriptorSpec {
    type Err = DescriptorError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// A piece of the spec string and its byte offset.
#[derive(Clone, Copy)]
struct Token<'a> {
    at: usize,
    text: &'a str,
}

impl<'a> Token<'a> {
    /// Trims whitespace, keeping the offset right.
    fn trim(self) -> Self {
        let lead = self.text.len() - self.text.trim_start().len();
        Token { at: self.at + lead, text: self.text.trim() }
    }

    fn split_once(self, c: char) -> Option<(Token<'a>, Token<'a>)> {
        let i = self.text.find(c)?;
        Some((Token { at: self.at, text: &self.text[..i] }, Token { at: self.at + i + 1, text: &self.text[i + 1..] }))
    }
}

struct Parser<'a> {
    spec: &'a str,
}

impl<'a> Parser<'a> {
    fn error(&self, token: Token<'_>, reason: impl Into<String>) -> DescriptorError {
        DescriptorError::Spec {
            spec: self.spec.to_string(),
            position: token.at,
            token: token.text.to_string(),
            reason: reason.into(),
        }
    }

    /// Splits `token` at `sep` outside square brackets.
    fn split_top(&self, token: Token<'a>, sep: char) -> Result<Vec<Token<'a>>, DescriptorError> {
        let mut parts = Vec::new();
        let (mut depth, mut start, mut open_at) = (0i32, 0usize, 0usize);
        for (i, c) in token.text.char_indices() {
            match c {
                '[' => {
                    if depth == 0 {
                        open_at = i;
                    }
                    depth += 1;
                }
                ']' => {
                    depth -= 1;
                    if depth < 0 {
                        let t = Token { at: token.at + i, text: "]" };
                        return Err(self.error(t, "unmatched ']'"));
                    }
                }
                c if c == sep && depth == 0 => {
                    parts.push(Token { at: token.at + start, text: &token.text[start..i] });
                    start = i + c.len_utf8();
                }
                _ => {}
            }
        }
        if depth != 0 {
            let t = Token { at: token.at + open_at, text: &token.text[open_at..] };
            return Err(self.error(t, "unclosed '['"));
        }
        parts.push(Token { at: token.at + start, text: &token.text[start..] });
        Ok(parts)
    }

    fn number(&self, token: Token<'_>) -> Result<f64, DescriptorError> {
        let t = token.trim();
        match t.text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(t, "expected a finite number")),
        }
    }

    fn range(&self, token: Token<'a>) -> Result<[f64; 2], DescriptorError> {
        let t = token.trim();
        let inner = t.text.strip_prefix('[').and_then(|s| s.strip_suffix(']'));
        let Some(inner) = inner else {
            return Err(self.error(t, "expected a range [a,b]"));
        };
        let inner = Token { at: t.at + 1, text: inner };
        let parts = self.split_top(inner, ',')?;
        match parts.as_slice() {
            [a, b] => Ok([self.number(*a)?, self.number(*b)?]),
            _ => Err(self.error(t, "expected exactly two numbers [a,b]")),
        }
    }

    fn family(&self, token: Token<'a>) -> Result<FamilySpec, DescriptorError> {
        let token = token.trim();
        if token.text.is_empty() {
            return Err(self.error(token, "empty family (stray ',')"));
        }
        let mut parts = self.split_top(token, '@')?.into_iter();
        let head = parts.next().unwrap_or(token).trim();
        let Some((kind_tok, count_tok)) = head.split_once(':') else {
            return Err(self.error(head, "expected family:count, e.g. hks:50"));
        };
        let (kind_tok, count_tok) = (kind_tok.trim(), count_tok.trim());
        let names: Vec<&str> = FamilyKind::ALL.iter().map(|k| k.name()).collect();
        let kind = FamilyKind::from_name(kind_tok.text)
            .ok_or_else(|| self.error(kind_tok, format!("unknown family (expected one of {})", names.join(", "))))?;
        let count =
            count_tok.text.parse::<usize>().map_err(|_| self.error(count_tok, "expected a whole number of columns"))?;
        let mut fam = FamilySpec::new(kind, count);
        let mut where_is: Vec<(&'static str, Token<'a>)> = vec![("count", count_tok)];
        for opt in parts {
            let opt = opt.trim();
            let (key, value) = match opt.split_once('=') {
                Some((k, v)) => (k.trim(), Some(v)),
                None => (opt, None),
            };
            let seen = |name: &str| where_is.iter().any(|(n, _)| *n == name);
            let name: &'static str = match (key.text, value) {
                ("t", Some(v)) => {
                    fam.t = Some(self.range(v)?);
                    "t"
                }
                ("e", Some(v)) => {
                    fam.e = Some(self.range(v)?);
                    "e"
                }
                ("r", Some(v)) => {
                    fam.r = Some(self.range(v)?);
                    "r"
                }
                ("sigma", Some(v)) => {
                    fam.sigma = Some(self.number(v)?);
                    "sigma"
                }
                ("per_octave", Some(v)) => {
                    let v = v.trim();
                    fam.per_octave = Some(v.text.parse().map_err(|_| self.error(v, "expected a whole number"))?);
                    "per_octave"
                }
                ("samples", Some(v)) => {
                    let v = v.trim();
                    fam.samples = Some(v.text.parse().map_err(|_| self.error(v, "expected a whole number"))?);
                    "samples"
                }
                ("scaled", None) => {
                    fam.scaled = true;
                    "scaled"
                }
                ("scaled", Some(_)) => return Err(self.error(opt, "scaled is a flag: write @scaled")),
                ("t" | "r" | "e" | "sigma" | "per_octave" | "samples", None) => {
                    return Err(self.error(opt, format!("{} needs a value, e.g. {}=…", key.text, key.text)));
                }
                _ => {
                    return Err(self.error(
                        key,
                        "unknown option (expected t=[a,b], r=[a,b], e=[a,b], sigma=x, scaled, per_octave=n, samples=n)",
                    ));
                }
            };
            if seen(name) {
                return Err(self.error(opt, format!("option {name} given twice")));
            }
            where_is.push((name, opt));
        }
        fam.check().map_err(|(name, reason)| {
            let at = where_is.iter().find(|(n, _)| *n == name).map_or(token, |(_, t)| *t);
            self.error(at, reason)
        })?;
        Ok(fam)
    }
}

impl DescriptorSpec {
    /// Parses the spec language (see the module docs). Errors name the
    /// offending token and its byte offset.
    pub fn parse(spec: &str) -> Result<Self, DescriptorError> {
        let parser = Parser { spec };
        let whole = Token { at: 0, text: spec };
        if spec.trim().is_empty() {
            return Err(parser.error(whole, "empty spec (expected e.g. hks:50,wks:50,curv:50)"));
        }
        let families =
            parser.split_top(whole, ',')?.into_iter().map(|t| parser.family(t)).collect::<Result<Vec<_>, _>>()?;
        Ok(Self { families })
    }

    /// Reads the TOML form (`[[families]]` tables), with the same checks.
    pub fn from_toml(text: &str) -> Result<Self, DescriptorError> {
        let spec: Self = toml::from_str(text).map_err(|e| DescriptorError::Toml(e.to_string()))?;
        spec.check()?;
        Ok(spec)
    }

    /// The TOML form.
    pub fn to_toml(&self) -> Result<String, DescriptorError> {
        toml::to_string(self).map_err(|e| DescriptorError::Toml(e.to_string()))
    }

    /// Checks every family (what [`DescriptorSpec::parse`] checks, for specs
    /// built in code or read from TOML).
    pub fn check(&self) -> Result<(), DescriptorError> {
        if self.families.is_empty() {
            return Err(DescriptorError::Toml("no families".into()));
        }
        for (i, fam) in self.families.iter().enumerate() {
            fam.check().map_err(|(name, reason)| DescriptorError::BadParameter {
                family: format!("family {i} ({}), option {name}", fam.kind.name()),
                reason,
            })?;
        }
        Ok(())
    }

    /// Total number of columns the spec asks for.
    pub fn n_columns(&self) -> usize {
        self.families.iter().map(|f| f.count * f.kind.columns_per_count()).sum()
    }
}
