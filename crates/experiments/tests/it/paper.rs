//! The paper's numbers printed under our tables are the paper's: every "x ± y" of the rows of
//! Tables 1-3 in `shared/paper.md` appears, in row order, in the note quoting that table.

use nav_experiments::suite::{PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3};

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

#[test]
fn quoted_tables_match_the_paper() {
    let Some(shared) = nav_core::shared_data::shared_dir(env!("CARGO_MANIFEST_DIR")) else {
        assert!(
            std::env::var_os("NAV_REQUIRE_SHARED").is_none(),
            "NAV_REQUIRE_SHARED is set but shared/ is missing"
        );
        eprintln!("skipped: shared/ not found (set NAV_SHARED_DIR)");
        return;
    };
    let paper = std::fs::read_to_string(shared.join("paper.md")).unwrap();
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
