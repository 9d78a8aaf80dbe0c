//! The crate's layering, held by a test: each module of `src/` may use only
//! modules of its own or a lower layer, so the stages read in the paper's
//! order and no import circle can come back.
//!
//! The layers, lowest first, are the table below; the crate docs
//! (`src/lib.rs`) and the README's layout describe the same order.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Layers, lowest first: a module may use modules of its own layer (without
/// a cycle) or of any layer before it.
const LAYERS: &[(&str, &[&str])] = &[
    (
        "leaf: constants, numbers, errors, loops",
        &[
            "units",
            "format",
            "error",
            "passes",
            "parallel",
            "exp_table",
            "exp",
            "optimize",
            "stats",
            "settings",
            "provenance",
        ],
    ),
    (
        "stage 1, ingest: file → Run (read once, bounded)",
        &["input", "output", "ingest"],
    ),
    ("simulated runs (make Runs)", &["simulate"]),
    ("stage 2, screening: Run → Screening", &["screening"]),
    ("stage 3, series: Eq. 4 and 6", &["series"]),
    (
        "stage 4, fit: Eq. 7 (least squares; maximum likelihood of the increments)",
        &["fit", "ml"],
    ),
    (
        "stage 5, terms: Eq. 10; Earth rate and lock-in",
        &["terms", "earth"],
    ),
    ("stage 6, uncertainty", &["uncertainty"]),
    (
        "the thermal model: τ_T and ΔSFC(T, Ṫ) on the same Θ",
        &["thermal"],
    ),
    ("stage 7, Allan deviation", &["allan"]),
    ("one run's analysis: stages 3–7", &["analysis"]),
    ("saved models and correction", &["model"]),
    ("the orchestrator", &["pipeline"]),
    ("across runs: test campaigns", &["campaign"]),
    ("the Monte Carlo study", &["validation"]),
    ("planning the next run and watching it", &["plan", "watch"]),
    (
        "presentation: words and pictures",
        &[
            "report",
            "fleet",
            "plot",
            "html",
            "session",
            "campaign_figures",
            "campaign_view",
        ],
    ),
    ("the page's bindings", &["web"]),
];

/// Top-level module of a source file (`src/ingest/plain.rs` → `ingest`).
fn module_of(path: &Path, src: &Path) -> Option<String> {
    let relative = path.strip_prefix(src).ok()?;
    let first = relative.components().next()?.as_os_str().to_str()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (name != "lib" && name != "bin").then(|| name.to_string())
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable") {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The modules a file's code names as `crate::m`, outside comments and
/// outside `#[cfg(test)]` modules (tests may reach across layers).
fn uses(text: &str) -> BTreeSet<String> {
    let code = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    let mut found = BTreeSet::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
        // `use crate::{a, b}` groups.
        if let Some(i) = line.find("crate::{") {
            let group = &line[i + "crate::{".len()..];
            for name in group.split([',', '}']) {
                let name = name.trim().split("::").next().unwrap_or("").trim();
                if !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                    found.insert(name.to_string());
                }
            }
        }
    }
    found
}

#[test]
fn every_module_uses_only_lower_layers_and_no_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let layer_of: BTreeMap<&str, usize> = LAYERS
        .iter()
        .enumerate()
        .flat_map(|(k, (_, modules))| modules.iter().map(move |m| (*m, k)))
        .collect();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut problems = Vec::new();
    for file in &files {
        let Some(module) = module_of(file, &src) else {
            continue;
        };
        let text = std::fs::read_to_string(file).expect("source is readable");
        let Some(&own) = layer_of.get(module.as_str()) else {
            problems.push(format!(
                "{}: module {module} is in no layer",
                file.display()
            ));
            continue;
        };
        for used in uses(&text) {
            if used == module || used == "test_rng" {
                continue;
            }
            match layer_of.get(used.as_str()) {
                Some(&k) if k <= own => {
                    graph.entry(module.clone()).or_default().insert(used);
                }
                Some(&k) => problems.push(format!(
                    "{}: {module} ({}) uses {used} ({}), a higher layer",
                    file.display(),
                    LAYERS[own].0,
                    LAYERS[k].0
                )),
                None => problems.push(format!(
                    "{}: uses crate::{used}, which is in no layer",
                    file.display()
                )),
            }
        }
    }
    // No cycle within a layer: depth-first search for a back edge.
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
        problems: &mut Vec<String>,
    ) {
        match state.get(m) {
            Some(1) => {
                problems.push(format!("import cycle: {} → {m}", path.join(" → ")));
                return;
            }
            Some(2) => return,
            _ => {}
        }
        state.insert(m.to_string(), 1);
        path.push(m.to_string());
        for next in graph.get(m).into_iter().flatten() {
            visit(next, graph, state, path, problems);
        }
        path.pop();
        state.insert(m.to_string(), 2);
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        visit(m, &graph, &mut state, &mut Vec::new(), &mut problems);
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // The check sees the imports at all (it would pass on an empty graph).
    assert!(graph
        .get("pipeline")
        .is_some_and(|u| u.contains("screening")));
    assert!(graph.get("analysis").is_some_and(|u| u.contains("fit")));
}

#[test]
fn the_import_scanner_reads_paths_and_groups_and_skips_comments() {
    let found = uses("use crate::report::sig;\n// crate::web in a comment\nfn f() { crate::fit::x(); }\nuse crate::{a, b::c};\n");
    assert_eq!(
        found.into_iter().collect::<Vec<_>>(),
        ["a", "b", "fit", "report"]
    );
}
