//! The paper's numbers printed under our tables are the paper's: every "x ± y" of the rows of
//! Tables 1-3 in `shared/paper.md` appears, in row order, in the note quoting that table, and
//! every number of the Figure 2 and Figure 3 claims is in the paper's paragraph on that figure.

use nav_experiments::suite::{
    PAPER_FIGURE2, PAPER_FIGURE3, PAPER_FIGURE3_M, PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3,
};

/// The "x ± y" pairs of the tab-separated rows that follow the line starting with `caption`,
/// up to the next blank line.
fn table_values(paper: &str, caption: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut lines = paper
        .lines()
        .skip_while(|l| !l.trim_start().starts_with(caption));
    lines.next().expect("caption found");
    for l in lines.skip_while(|l| l.trim().is_empty()) {
        if l.trim().is_empty() {
            break;
        }
        for cell in l.split('\t').skip(1) {
            if cell.contains('±') {
                out.push(cell.split_whitespace().collect::<Vec<_>>().join(" "));
            }
        }
    }
    out
}

/// Every value of `want` appears in `note` after the previous one.
fn in_order(note: &str, want: &[String]) {
    let mut at = 0;
    for w in want {
        let Some(i) = note[at..].find(w.as_str()) else {
            panic!("`{w}` not found (in order) in: {note}");
        };
        at += i + w.len();
    }
}

/// `shared/paper.md`, or `None` (test skipped) when `shared/` is absent and not required.
fn paper() -> Option<String> {
    let Some(shared) = nav_core::shared_data::shared_dir(env!("CARGO_MANIFEST_DIR")) else {
        assert!(
            std::env::var_os("NAV_REQUIRE_SHARED").is_none(),
            "NAV_REQUIRE_SHARED is set but shared/ is missing"
        );
        eprintln!("skipped: shared/ not found (set NAV_SHARED_DIR)");
        return None;
    };
    Some(std::fs::read_to_string(shared.join("paper.md")).unwrap())
}

/// The numbers of `s` (runs of digits and dots), leaving out the kernel sizes of "3x3" and
/// "5x5".
fn numbers(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let start = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            let kernel = b.get(i) == Some(&b'x') || (start > 0 && b[start - 1] == b'x');
            if !kernel {
                out.push(s[start..i].trim_end_matches('.').to_string());
            }
        } else {
            i += 1;
        }
    }
    out
}

/// The paragraph of `paper` that contains `marker`.
fn paragraph<'a>(paper: &'a str, marker: &str) -> &'a str {
    paper
        .split("\n\n")
        .find(|p| p.contains(marker))
        .unwrap_or_else(|| panic!("no paragraph with `{marker}`"))
}

#[test]
fn quoted_figure_claims_match_the_paper() {
    let Some(paper) = paper() else { return };
    let fig2 = paragraph(&paper, "Kolmogorov-Smirnov test confirmed");
    let want = numbers(PAPER_FIGURE2);
    assert_eq!(want, ["800", "300", "0.01"], "{PAPER_FIGURE2}");
    for n in &want {
        assert!(fig2.contains(n.as_str()), "Figure 2: `{n}` not in: {fig2}");
    }
    let fig3 = paragraph(&paper, "The data presented in Figure 3");
    let d = PAPER_FIGURE3_M;
    let expect = [vec![d.peak.0, d.peak.1], vec![d.plateau], vec![d.cold]];
    for (statement, values) in PAPER_FIGURE3.iter().zip(expect) {
        let got = numbers(statement);
        let values: Vec<String> = values.iter().map(|v| format!("{v:.1}")).collect();
        assert_eq!(
            got, values,
            "the statement and the distances the test uses differ"
        );
        for n in &got {
            assert!(fig3.contains(n.as_str()), "Figure 3: `{n}` not in: {fig3}");
        }
    }
}

#[test]
fn quoted_tables_match_the_paper() {
    let Some(paper) = paper() else { return };
    for (caption, note, rows) in [
        ("Table 1.", PAPER_TABLE1, 16),
        ("Table 2.", PAPER_TABLE2, 9),
        ("Table 3.", PAPER_TABLE3, 9),
    ] {
        let want = table_values(&paper, caption);
        assert_eq!(want.len(), rows, "{caption}: {want:?}");
        in_order(note, &want);
    }
}

#[test]
fn the_reproduction_page_quotes_the_paper() {
    let Some(paper) = paper() else { return };
    for c in &nav_experiments::suite::CLAIMS {
        for n in numbers(c.paper) {
            assert!(
                paper.contains(&n),
                "{} ({}): `{n}` of `{}` is not in paper.md",
                c.what,
                c.source,
                c.paper
            );
        }
    }
}
