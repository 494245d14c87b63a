//! `cargo xtask check-pages`: every number of a generated page is a number
//! of its JSON. Each experiment writes `<name>.md` and `<name>.json` from the
//! same values; a number in the page that no value of the JSON prints as
//! (at the page's precision) was typed by hand or computed by the page alone,
//! and cannot be regenerated. Cheap (no data, no computation): CI runs it on
//! `docs/experiments/`.
//!
//! What counts as a number of the page: a run of digits (with a decimal
//! point, an exponent) that is not part of a word or a name (`fig8_chair`,
//! `L²`, `5k`), outside inline code (`` `hks:50` ``: config text, commands)
//! and link targets, and not the number of a cited figure, table, section or
//! equation (`Figure 8`, `Table 2`, `§4.2`, `Eq. 8`) or the year of a citation
//! (`Wang et al. 2004`). A JSON number matches when it prints as the page's
//! number at the page's precision, itself or a thousand or a million times
//! itself (seconds shown in ms or µs, bytes in kB).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;

use crate::common::workspace_root;

/// Arguments of `cargo xtask check-pages`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Directory of the pages (default: `docs/experiments`).
    #[arg(long)]
    dir: Option<PathBuf>,
}

/// The numbers of a JSON value, each printed at 0 to 6 decimals.
struct Printed {
    strings: HashSet<String>,
    values: Vec<f64>,
}

impl Printed {
    fn of(json: &serde_json::Value) -> Self {
        let mut values = Vec::new();
        collect(json, &mut values);
        let mut strings = HashSet::new();
        let scaled: Vec<f64> = values.iter().flat_map(|&v| [v, 1e3 * v, 1e6 * v, 1e-3 * v]).collect();
        for &v in &scaled {
            for d in 0..=6 {
                strings.insert(format!("{v:.d$}"));
                strings.insert(format!("{v:.d$e}"));
            }
            strings.insert(format!("{v}"));
        }
        Printed { strings, values }
    }

    /// Whether some number of the JSON prints as `token`.
    fn contains(&self, token: &str) -> bool {
        if self.strings.contains(token) {
            return true;
        }
        let Ok(v) = token.parse::<f64>() else { return false };
        // Long decimals and exponents: the value itself.
        self.values.iter().any(|x| (x - v).abs() <= 1e-12 * v.abs().max(1e-300))
    }
}

fn collect(json: &serde_json::Value, out: &mut Vec<f64>) {
    match json {
        serde_json::Value::Number(n) => out.extend(n.as_f64()),
        serde_json::Value::Array(a) => a.iter().for_each(|v| collect(v, out)),
        serde_json::Value::Object(o) => o.values().for_each(|v| collect(v, out)),
        _ => {}
    }
}

/// The page's text without inline code and link targets.
fn prose(markdown: &str) -> String {
    let mut out = String::with_capacity(markdown.len());
    let mut in_code = false;
    let mut chars = markdown.chars().peekable();
    let mut prev = ' ';
    while let Some(c) = chars.next() {
        if c == '`' {
            in_code = !in_code;
            out.push(' ');
        } else if in_code {
            if c == '\n' {
                out.push('\n');
            }
        } else if c == '(' && prev == ']' {
            // A link or image target: skip to the closing parenthesis.
            for d in chars.by_ref() {
                if d == ')' {
                    break;
                }
            }
            out.push(' ');
        } else {
            out.push(c);
        }
        prev = c;
    }
    out
}

/// The numbers of a page's prose and tables, with their line numbers.
fn numbers(markdown: &str) -> Vec<(usize, String)> {
    let cited = ["Figure", "Fig", "Fig.", "Figs", "Figs.", "Table", "Tables", "§", "Eq.", "Eqs.", "Section"];
    let mut out = Vec::new();
    for (n, line) in prose(markdown).lines().enumerate() {
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let starts = chars[i].is_ascii_digit()
                && (i == 0 || !(chars[i - 1].is_alphanumeric() || matches!(chars[i - 1], '_' | '.' | '²' | '³')));
            if !starts {
                i += 1;
                continue;
            }
            let begin = i;
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
            if i + 1 < chars.len() && chars[i] == '.' && chars[i + 1].is_ascii_digit() {
                i += 1;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
            }
            if i + 1 < chars.len() && chars[i] == 'e' && (chars[i + 1].is_ascii_digit() || chars[i + 1] == '-') {
                let save = i;
                i += 1;
                if chars[i] == '-' {
                    i += 1;
                }
                let digits = i;
                while i < chars.len() && chars[i].is_ascii_digit() {
                    i += 1;
                }
                if i == digits {
                    i = save;
                }
            }
            // Part of a word or a name (5k, 3D, fig8_x): not a number.
            if i < chars.len() && (chars[i].is_alphabetic() || chars[i] == '_') {
                while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                    i += 1;
                }
                continue;
            }
            let before: String = chars[..begin].iter().collect();
            let before = before.trim_end();
            if cited.iter().any(|c| before.ends_with(c)) {
                // `§4.2`, `Table 2` and the like, and a sub-number (`Fig. 4.2`).
                continue;
            }
            // The year of a citation: `Wang et al. 2004`, `Sharp & Crane 2020`.
            let year = i - begin == 4 && matches!(chars[begin], '1' | '2');
            let after_name = before.split_whitespace().last().is_some_and(|w| {
                w == "al." || (w.chars().next().is_some_and(char::is_uppercase) && w.chars().all(char::is_alphabetic))
            });
            if year && after_name {
                continue;
            }
            let mut token: String = chars[begin..i].iter().collect();
            if begin > 0 && matches!(chars[begin - 1], '-' | '−') && (begin < 2 || !chars[begin - 2].is_alphanumeric())
            {
                token.insert(0, '-');
            }
            out.push((n + 1, token));
        }
    }
    out
}

/// The numbers of `markdown` that no number of `json` prints as.
fn unmatched(markdown: &str, json: &serde_json::Value) -> Vec<(usize, String)> {
    let printed = Printed::of(json);
    numbers(markdown)
        .into_iter()
        .filter(|(_, t)| !printed.contains(t) && !printed.contains(t.trim_start_matches('-')))
        .collect()
}

/// Runs the check on every page of the directory that has a JSON beside it.
pub fn run(args: &CheckArgs) -> Result<()> {
    let dir = args.dir.clone().unwrap_or_else(|| workspace_root().join("docs").join("experiments"));
    let mut pages: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "md") && p.with_extension("json").is_file())
        .collect();
    pages.sort();
    if pages.is_empty() {
        bail!("no page with its JSON in {}", dir.display());
    }
    let mut problems = Vec::new();
    for page in &pages {
        let bad = check_page(page)?;
        let name = page.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        println!(
            "{name}: {}",
            if bad.is_empty() {
                "every number is in its JSON".to_string()
            } else {
                format!("{} numbers not in its JSON", bad.len())
            }
        );
        problems.extend(bad.into_iter().map(|(line, t)| format!("{name}:{line}: {t}")));
    }
    if !problems.is_empty() {
        bail!("numbers of the pages that their JSON does not hold:\n{}", problems.join("\n"));
    }
    Ok(())
}

fn check_page(page: &Path) -> Result<Vec<(usize, String)>> {
    let markdown = std::fs::read_to_string(page).with_context(|| format!("reading {}", page.display()))?;
    let path = page.with_extension("json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    Ok(unmatched(&markdown, &json))
}

#[cfg(test)]
mod tests {
    use super::{numbers, unmatched};

    #[test]
    fn the_numbers_of_a_page_are_its_prose_and_cells_but_not_names_code_or_citations() {
        let page = "# Table 2 (§4.2, Fig. 6)\n\nSE 16.44 % over `hks:50` on faust_5k, L² norm, 3D; \
                    ![x](fig8_x.png) −0.5 and 1e-3 (Wang et al. 2004, Sharp & Crane 2020).\n| a | 0.148 | 19 |\n";
        let got: Vec<String> = numbers(page).into_iter().map(|(_, t)| t).collect();
        assert_eq!(got, vec!["16.44", "-0.5", "1e-3", "0.148", "19"]);
    }

    #[test]
    fn a_number_is_matched_at_the_page_precision_and_a_typed_one_is_not() {
        let json =
            serde_json::json!({ "se": 16.4449, "rows": [{ "n": 19 }, { "ridge": 0.001 }], "neg": -0.5, "c": 41.3 });
        let page = "SE 16.44 % (16.4, 16), 19 categories, ridge 1e-3 and 0.001, -0.5, cond 4.1e1; typed 0.71.\n";
        let bad: Vec<String> = unmatched(page, &json).into_iter().map(|(_, t)| t).collect();
        assert_eq!(bad, vec!["0.71"]);
    }
}
