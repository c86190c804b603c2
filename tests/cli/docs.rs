//! The user documentation: a short README, links that lead somewhere, and nothing a reader of the
//! repository cannot follow (a folder outside it, an issue number).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// The README stays an entry point; the user guide in `docs/` holds the rest.
const README_MAX_LINES: usize = 300;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A path as the repository names it.
fn shown(p: &Path) -> String {
    let root = root();
    let p = p.strip_prefix(&root).unwrap_or(p);
    p.components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .collect::<PathBuf>()
        .display()
        .to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// README.md and every Markdown page of `docs/`: the documents whose links must resolve.
fn guide_pages() -> Vec<PathBuf> {
    let docs = root().join("docs");
    let mut pages: Vec<PathBuf> = std::fs::read_dir(&docs)
        .unwrap_or_else(|e| panic!("{}: {e}", docs.display()))
        .map(|e| e.expect("a readable docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    pages.sort();
    pages.insert(0, root().join("README.md"));
    pages
}

/// Every Markdown file of the repository (build output, results and hidden folders left out).
fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.expect("a readable entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            if !name.starts_with('.') && name != "target" && name != "results" {
                markdown_files(&path, out);
            }
        } else if name.ends_with(".md") {
            out.push(path);
        }
    }
}

/// The lines of a Markdown text outside code blocks (fenced, or indented by four spaces after
/// a blank line).
fn prose_lines(text: &str) -> Vec<&str> {
    let mut lines = Vec::new();
    let mut fenced = false;
    let mut indented = false;
    let mut previous_blank = true;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        let blank = line.trim().is_empty();
        if previous_blank && line.starts_with("    ") {
            indented = true;
        } else if !blank && !line.starts_with("    ") {
            indented = false;
        }
        previous_blank = blank;
        if !fenced && !indented {
            lines.push(line);
        }
    }
    lines
}

/// A line without its inline code spans.
fn without_code_spans(line: &str) -> String {
    line.split('`').step_by(2).collect()
}

/// The targets of the inline links `[text](target)` of a Markdown text.
fn link_targets(text: &str) -> Vec<String> {
    let mut targets = Vec::new();
    for line in prose_lines(text) {
        let line = without_code_spans(line);
        let mut rest = line.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            targets.push(after[..end].trim().to_string());
            rest = &after[end..];
        }
    }
    targets
}

/// The anchors GitHub gives a Markdown text's headings: lower case, punctuation dropped, spaces
/// as hyphens, a repeated heading numbered `-1`, `-2`, ...
fn anchors(text: &str) -> HashSet<String> {
    let mut seen = HashSet::new();
    for line in prose_lines(text) {
        let Some(title) = line.strip_prefix('#') else {
            continue;
        };
        let title = title.trim_start_matches('#');
        if !title.starts_with(' ') {
            continue;
        }
        let slug: String = title
            .replace('`', "")
            .trim()
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let mut anchor = slug.clone();
        let mut n = 0;
        while seen.contains(&anchor) {
            n += 1;
            anchor = format!("{slug}-{n}");
        }
        seen.insert(anchor);
    }
    seen
}

/// What is wrong with one relative link of `page`, if anything.
fn broken(page: &Path, target: &str) -> Option<String> {
    let (file, anchor) = match target.split_once('#') {
        Some((f, a)) => (f, Some(a)),
        None => (target, None),
    };
    let path = if file.is_empty() {
        page.to_path_buf()
    } else {
        page.parent().expect("a page has a folder").join(file)
    };
    if !path.exists() {
        return Some(format!("{target}: {} does not exist", shown(&path)));
    }
    let anchor = anchor.filter(|a| !a.is_empty() && path.extension().is_some_and(|x| x == "md"))?;
    (!anchors(&read(&path)).contains(anchor)).then(|| {
        format!(
            "{target}: no heading of {} has the anchor #{anchor}",
            shown(&path)
        )
    })
}

#[test]
fn readme_is_at_most_300_lines() {
    let lines = read(&root().join("README.md")).lines().count();
    assert!(
        lines <= README_MAX_LINES,
        "README.md has {lines} lines, at most {README_MAX_LINES}: move the details into docs/"
    );
}

#[test]
fn every_relative_link_in_the_readme_and_the_guide_resolves() {
    let mut problems = Vec::new();
    for page in guide_pages() {
        for target in link_targets(&read(&page)) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            if let Some(why) = broken(&page, &target) {
                problems.push(format!("{}: {why}", shown(&page)));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "broken links:\n{}",
        problems.join("\n")
    );
}

/// A mention of an issue by number: "issue 16", "issues/16", "Issue #16".
fn names_an_issue(text: &str) -> bool {
    let lower = text.to_lowercase();
    lower.match_indices("issue").any(|(at, _)| {
        let rest = lower[at + "issue".len()..].trim_start_matches('s');
        let rest = rest.trim_start_matches([' ', '#', '/']);
        rest.starts_with(|c: char| c.is_ascii_digit())
    })
}

#[test]
fn no_markdown_file_names_a_folder_outside_the_repository_or_an_issue() {
    let mut files = Vec::new();
    markdown_files(&root(), &mut files);
    assert!(files.len() >= 2, "found the Markdown files: {files:?}");
    let mut problems = Vec::new();
    for file in files {
        for (i, line) in read(&file).lines().enumerate() {
            if line.contains("../shared") {
                problems.push(format!("{}:{}: names ../shared", shown(&file), i + 1));
            }
            if names_an_issue(line) {
                problems.push(format!(
                    "{}:{}: names an issue: {line}",
                    shown(&file),
                    i + 1
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_checks_see_links_anchors_and_issue_numbers() {
    let text = "# A title: `x`\n\n## `ridega run`\n\nSee [b](b.md#c) and `[not](a-link.md)`.\n\n    [code](x.md)\n";
    assert_eq!(link_targets(text), ["b.md#c"]);
    assert!(anchors(text).contains("a-title-x"));
    assert!(anchors(text).contains("ridega-run"));
    assert!(names_an_issue("as in Issue #16"));
    assert!(names_an_issue("see issues/26"));
    assert!(!names_an_issue("no issue here, 16 bits"));
}
