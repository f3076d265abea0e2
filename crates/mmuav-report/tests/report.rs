//! Writes the synthetic report into a temporary folder and checks the page's references and
//! every plot file.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

mod common;

use std::path::Path;

/// Every value of `attr="..."` in the page.
fn attr_values(page: &str, attr: &str) -> Vec<String> {
    let pat = format!("{attr}=\"");
    let mut out = Vec::new();
    let mut rest = page;
    while let Some(i) = rest.find(&pat) {
        let after = &rest[i + pat.len()..];
        let end = after.find('"').expect("unterminated attribute");
        out.push(after[..end].to_string());
        rest = &after[end..];
    }
    out
}

fn check_svg(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    let t = text.trim();
    assert!(
        t.starts_with("<svg") || t.starts_with("<?xml"),
        "{} does not start like an SVG",
        path.display()
    );
    assert!(
        t.ends_with("</svg>"),
        "{} does not end with </svg>",
        path.display()
    );
    assert!(text.len() > 2_000, "{} is trivially small", path.display());
    assert_eq!(text.matches("<svg").count(), 1);
    assert!(
        !text.contains("NaN"),
        "{} has NaN coordinates",
        path.display()
    );
}

#[test]
fn report_has_no_broken_references_and_valid_svgs() {
    let input = common::synthetic_input();
    let dir = tempfile::tempdir().unwrap();
    let summary = mmuav_report::write_report(&input, dir.path()).unwrap();
    let index = dir.path().join("index.html");
    assert_eq!(summary.index, index);
    assert!(index.is_file());
    assert_eq!(summary.sequences, 2);
    // 4 plots with truth, 3 without.
    assert_eq!(summary.plots.len(), 7);

    let page = std::fs::read_to_string(&index).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert!(!page.contains("http://") && !page.contains("https://"));
    assert!(!page.contains("<script"));
    assert!(page.contains("seq0001 &lt;sim&gt;"));
    assert!(page.contains("Ablation"));
    assert!(page.contains("Worst stretches"));
    assert!(page.contains("No truth: not scored, no error plot"));

    let mut referenced = Vec::new();
    for attr in ["src", "href"] {
        for v in attr_values(&page, attr) {
            assert!(!v.contains("://"), "external reference {v}");
            if let Some(anchor) = v.strip_prefix('#') {
                assert!(
                    page.contains(&format!("id=\"{anchor}\"")),
                    "dangling anchor {v}"
                );
                continue;
            }
            assert!(
                !v.starts_with('/') && !v.contains(".."),
                "non-local reference {v}"
            );
            let p = dir.path().join(&v);
            assert!(p.is_file(), "broken reference {v}");
            referenced.push(p);
        }
    }
    for p in &summary.plots {
        assert!(referenced.contains(p), "{} not referenced", p.display());
    }

    let mut n = 0;
    for e in std::fs::read_dir(dir.path().join("plots")).unwrap() {
        let p = e.unwrap().path();
        assert_eq!(p.extension().and_then(|e| e.to_str()), Some("svg"));
        check_svg(&p);
        n += 1;
    }
    assert_eq!(n, 7);
    // No temporary files left behind.
    let top: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(top.len(), 2);
}

/// Radar clutter far from the flight is left out of the top view, and the page says how much.
#[test]
fn far_clutter_is_clipped_from_the_top_view_with_a_count() {
    let mut input = common::synthetic_input();
    let clutter = |i: i64| mmuav_report::SensorDetection {
        t_us: 1_700_000_000_000_000 + i * 1_000_000,
        x: -250.0 + 10.0 * i as f64,
        y: 180.0,
        z: 30.0,
        sensor: "radar".into(),
        score: 0.5,
        used: false,
    };
    input.sequences[0].detections.extend((0..4).map(clutter));
    let dir = tempfile::tempdir().unwrap();
    let summary = mmuav_report::write_report(&input, dir.path()).unwrap();
    let page = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
    assert_eq!(
        page.matches("4 detections outside the frame are not drawn")
            .count(),
        1,
        "{page}"
    );
    // The other sequence has nothing far away.
    assert_eq!(page.matches("outside the frame are not drawn").count(), 1);
    let top = |i: usize| {
        let p = summary
            .plots
            .iter()
            .find(|p| {
                let n = p.file_name().unwrap().to_string_lossy();
                n.starts_with(&format!("{i:03}-")) && n.ends_with("-top.svg")
            })
            .unwrap();
        std::fs::read_to_string(p).unwrap()
    };
    let (a, b) = (top(0), top(1));
    assert!(a.contains("Top view (4 far detections not drawn)"));
    assert!(!b.contains("far detection"));
    // The frame stays on the flight (x from -32 to 48 m): no tick as far out as the clutter.
    for far in [">-250<", ">-200<", ">-150<", ">150<"] {
        assert!(!a.contains(far), "tick {far} in the top view");
    }
}
