//! The numbers the paper reports (Ganapathi-Subramanian et al., SGP 2018),
//! typed in from its Table 1 and Table 3 for side-by-side comparison.

/// One column of the paper's Table 1 (errors in %).
#[derive(serde::Serialize)]
pub struct Table1Column {
    /// Category name as in TOSCA.
    pub category: &'static str,
    /// SE, ours.
    pub se_ours: f64,
    /// SE, FMaps.
    pub se_fmaps: f64,
    /// CE, ours.
    pub ce_ours: f64,
    /// CE, FMaps.
    pub ce_fmaps: f64,
    /// CE, downsampled → full.
    pub ce_scaled: f64,
    /// CE, full → partial (absent for gorilla).
    pub ce_partial: Option<f64>,
}

/// Table 1 of the paper.
#[allow(clippy::approx_constant)] // 3.14 is the paper's dog SE, not π
pub const TABLE1: [Table1Column; 8] = [
    col("cat", 0.005, 2.85, 0.54, 3.78, 1.05, Some(1.53)),
    col("dog", 0.005, 3.14, 0.47, 4.06, 1.07, Some(1.92)),
    col("michael", 0.007, 3.39, 0.21, 4.37, 1.03, Some(1.04)),
    col("victoria", 0.013, 3.37, 0.18, 4.36, 1.04, Some(1.28)),
    col("horse", 0.281, 2.71, 0.40, 3.41, 1.34, Some(2.18)),
    col("gorilla", 0.076, 1.67, 0.20, 2.55, 0.90, None),
    col("centaur", 0.121, 3.67, 0.27, 4.68, 0.99, Some(1.11)),
    col("wolf", 0.005, 3.38, 0.42, 4.27, 0.89, Some(2.25)),
];

const fn col(
    category: &'static str,
    se_ours: f64,
    se_fmaps: f64,
    ce_ours: f64,
    ce_fmaps: f64,
    ce_scaled: f64,
    ce_partial: Option<f64>,
) -> Table1Column {
    Table1Column { category, se_ours, se_fmaps, ce_ours, ce_fmaps, ce_scaled, ce_partial }
}

/// The paper's Table 1 column of `category`, if it reports one.
pub fn table1(category: &str) -> Option<&'static Table1Column> {
    TABLE1.iter().find(|c| c.category == category)
}

/// Table 3 of the paper: number of shapes and seconds for \[HG13\], ours, ours efficient.
pub const TABLE3: [(usize, f64, f64, f64); 8] = [
    (2, 1.52, 0.018, 0.018),
    (4, 4.76, 0.040, 0.020),
    (8, 18.60, 0.256, 0.039),
    (10, 37.50, 0.500, 0.058),
    (12, 43.32, 0.840, 0.060),
    (14, 60.98, 1.344, 0.082),
    (18, 104.76, 2.844, 0.090),
    (20, 142.20, 3.860, 0.089),
];
