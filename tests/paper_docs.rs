//! The README's summary of the paper's claims is `rig paper`'s own table: the lines between
//! README.md's `paper-claims` markers are the claims table of docs/paper/results.md, which
//! `rig paper` writes and `scripts/update-docs` copies (docs/design.md §10). This needs no run;
//! `scripts/check-docs` (called by scripts/test) also checks results.md against a fresh
//! `rig paper`.

use std::path::Path;

const BEGIN: &str = "<!-- paper-claims:begin -->";
const END: &str = "<!-- paper-claims:end -->";

fn read(rel: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The claims table of a results.md: from its `| # |` header row through the table's last row.
fn results_claims(text: &str) -> Vec<&str> {
    text.lines()
        .skip_while(|l| !l.starts_with("| # |"))
        .take_while(|l| l.starts_with('|'))
        .collect()
}

/// The non-blank lines between the README's markers, which must appear once each, in order.
fn readme_claims(text: &str) -> Result<Vec<&str>, String> {
    let lines: Vec<&str> = text.lines().collect();
    let find = |marker: &str| -> Result<usize, String> {
        let at: Vec<usize> = (0..lines.len()).filter(|&i| lines[i] == marker).collect();
        match at[..] {
            [i] => Ok(i),
            _ => Err(format!(
                "README.md has the line `{marker}` {} times, not once",
                at.len()
            )),
        }
    };
    let (b, e) = (find(BEGIN)?, find(END)?);
    if b > e {
        return Err(format!("README.md's `{END}` comes before `{BEGIN}`"));
    }
    Ok(lines[b + 1..e]
        .iter()
        .copied()
        .filter(|l| !l.trim().is_empty())
        .collect())
}

#[test]
fn readme_claims_table_is_the_one_rig_paper_wrote() {
    let results = read("docs/paper/results.md");
    let want = results_claims(&results);
    // The header, the separator and at least one claim.
    assert!(
        want.len() >= 3,
        "docs/paper/results.md has no claims table (a `| # |` header): run scripts/update-docs"
    );
    let readme = read("README.md");
    let got = readme_claims(&readme).unwrap_or_else(|e| panic!("{e}"));
    if got != want {
        let mut diff = String::new();
        for i in 0..want.len().max(got.len()) {
            let (w, g) = (want.get(i), got.get(i));
            if w != g {
                diff.push_str(&format!(
                    "line {}:\n  results.md: {}\n  README.md:  {}\n",
                    i + 1,
                    w.unwrap_or(&"(none)"),
                    g.unwrap_or(&"(none)")
                ));
            }
        }
        panic!(
            "README.md's claims table (between the paper-claims markers) is not \
             docs/paper/results.md's; run scripts/update-docs\n{diff}"
        );
    }
}

#[test]
fn the_markers_are_found_once_each_and_in_order() {
    let ok = format!("a\n{BEGIN}\n\n| # |\n|---|\n\n{END}\nb\n");
    assert_eq!(readme_claims(&ok).unwrap(), ["| # |", "|---|"]);
    let twice = format!("{BEGIN}\n{END}\n{BEGIN}\n");
    assert!(readme_claims(&twice).unwrap_err().contains("2 times"));
    let reversed = format!("{END}\n{BEGIN}\n");
    assert!(readme_claims(&reversed).unwrap_err().contains("before"));
    let results = "# t\n\ntext\n\n| # | claim |\n|---|---|\n| 1 | x |\n\n## more\n| a |\n";
    assert_eq!(
        results_claims(results),
        ["| # | claim |", "|---|---|", "| 1 | x |"]
    );
}

/// The cells of a Markdown table row, with `\|` inside a cell kept as text.
fn cells(row: &str) -> Vec<String> {
    let inner = row.trim().trim_start_matches('|').trim_end_matches('|');
    inner
        .replace("\\|", "\u{1}")
        .split('|')
        .map(|c| c.trim().replace('\u{1}', "|"))
        .collect()
}

/// Issue 15's target: with our robust options the paper's six claims still hold. The table is
/// `rig paper --set improved`'s, and `scripts/check-docs` (in scripts/test) fails when
/// docs/paper/improved.md is not what a fresh run writes, so this reads a current verdict.
#[test]
fn the_improved_set_keeps_every_claim_of_the_paper() {
    let text = read("docs/paper/improved.md");
    let table = results_claims(&text);
    let header = cells(
        table
            .first()
            .expect("docs/paper/improved.md has no claims table"),
    );
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
    };
    let robust = col("our robust options");
    // The verdict is the column right of each set's figure.
    let (paper_ok, robust_ok) = (col("the paper's parameters") + 1, robust + 1);
    assert_eq!(header[robust_ok], "reproduced");
    let rows: Vec<Vec<String>> = table.iter().skip(2).map(|r| cells(r)).collect();
    assert_eq!(rows.len(), 6, "six claims, got {rows:?}");
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row {r:?}");
        assert_eq!(
            r[robust_ok], "yes",
            "claim {} does not hold with the robust options: {}",
            r[0], r[robust]
        );
        assert_eq!(
            r[paper_ok], "yes",
            "claim {} with the paper's parameters",
            r[0]
        );
    }
}

#[test]
fn table_cells_keep_escaped_bars() {
    assert_eq!(
        cells("| 1 | \\|z\\| 0.98 | yes |"),
        ["1", "|z| 0.98", "yes"]
    );
}
