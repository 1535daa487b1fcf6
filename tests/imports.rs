//! The layering rule: no import circle in `src/`, between files or between the rooms of any
//! folder (its files and sub-folders, each taken whole). Every `use` and every path in the code
//! that names a module of the crate (`crate::…`, `super::…`, `self::…`, or a child module) is an
//! arrow from the file it is written in to the file that defines that module; `mod` lines are
//! not arrows. The files are parsed with `syn`, so comments and strings never count.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use syn::visit::Visit;

/// A module of the crate: its path (`["sensor", "lidar"]`) and the file that holds it.
struct Modules {
    file_of: BTreeMap<Vec<String>, PathBuf>,
}

/// The module path of a source file under `src/` (`src/sensor/lidar/mod.rs` → `sensor::lidar`).
fn module_path(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> =
        std::fs::read_dir(dir).expect("readable src/").map(|e| e.expect("entry").path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// Collects the module paths a file names, resolved against the module they are written in.
struct Uses<'a> {
    modules: &'a Modules,
    /// The module being read (the file's, then any inline `mod` within it).
    here: Vec<String>,
    /// Inline modules of the file (declared with a body), so that their paths resolve.
    found: BTreeSet<Vec<String>>,
}

impl Uses<'_> {
    /// The absolute path `segments` names from the current module, if it names the crate's.
    fn absolute(&self, segments: &[String]) -> Option<Vec<String>> {
        let first = segments.first()?;
        let mut path = match first.as_str() {
            "crate" => Vec::new(),
            "self" => self.here.clone(),
            "super" => {
                let mut p = self.here.clone();
                let mut rest = segments;
                while rest.first().is_some_and(|s| s == "super") {
                    p.pop();
                    rest = &rest[1..];
                }
                p.extend(rest.iter().cloned());
                return Some(p);
            }
            _ => {
                // A child module named without `self::` (2018 paths).
                let mut child = self.here.clone();
                child.push(first.clone());
                if self.modules.file_of.contains_key(&child) {
                    self.here.clone()
                } else {
                    return None;
                }
            }
        };
        let skip = usize::from(first == "crate" || first == "self");
        path.extend(segments[skip..].iter().cloned());
        Some(path)
    }

    fn record(&mut self, segments: &[String]) {
        if let Some(p) = self.absolute(segments) {
            self.found.insert(p);
        }
    }

    fn walk_tree(&mut self, prefix: &mut Vec<String>, tree: &syn::UseTree) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.walk_tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                prefix.push(n.ident.to_string());
                self.record(&prefix.clone());
                prefix.pop();
            }
            syn::UseTree::Rename(r) => {
                prefix.push(r.ident.to_string());
                self.record(&prefix.clone());
                prefix.pop();
            }
            syn::UseTree::Glob(_) => self.record(&prefix.clone()),
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.walk_tree(prefix, t);
                }
            }
        }
    }
}

impl<'ast> Visit<'ast> for Uses<'_> {
    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        self.walk_tree(&mut Vec::new(), &u.tree);
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segments: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
        if segments.len() > 1 {
            self.record(&segments);
        }
        syn::visit::visit_path(self, p);
    }

    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        if m.content.is_some() {
            self.here.push(m.ident.to_string());
            syn::visit::visit_item_mod(self, m);
            self.here.pop();
        }
    }

    fn visit_macro(&mut self, m: &'ast syn::Macro) {
        // Paths inside macro calls (`format!`, `matches!`…) are tokens; read those of the crate.
        let text = m.tokens.to_string().replace(' ', "");
        for (i, _) in text.match_indices("crate::") {
            let tail: String =
                text[i..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
            let segments: Vec<String> = tail.split("::").filter(|s| !s.is_empty()).map(String::from).collect();
            self.record(&segments);
        }
        syn::visit::visit_macro(self, m);
    }
}

/// The file that defines the longest module prefix of `path`.
fn resolve(modules: &Modules, path: &[String]) -> Option<PathBuf> {
    (0..=path.len()).rev().find_map(|n| modules.file_of.get(&path[..n]).cloned())
}

/// Arrows between the files of `src/`: file → the files it imports.
fn arrows(root: &Path) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let files: Vec<PathBuf> = files.into_iter().filter(|f| f.file_name().is_some_and(|n| n != "main.rs")).collect();
    let mut modules = Modules { file_of: BTreeMap::new() };
    for f in &files {
        let rel = f.strip_prefix(root.join("src")).expect("under src/").to_path_buf();
        modules.file_of.insert(module_path(&rel), rel);
    }
    let mut out = BTreeMap::new();
    for f in &files {
        let rel = f.strip_prefix(root.join("src")).expect("under src/").to_path_buf();
        let text = std::fs::read_to_string(f).expect("readable source");
        let ast = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let mut uses = Uses { modules: &modules, here: module_path(&rel), found: BTreeSet::new() };
        uses.visit_file(&ast);
        let targets: BTreeSet<PathBuf> =
            uses.found.iter().filter_map(|p| resolve(&modules, p)).filter(|t| *t != rel).collect();
        out.insert(rel, targets);
    }
    out
}

/// Strongly connected components of more than one node (Tarjan), each sorted.
fn circles<N: Ord + Clone>(graph: &BTreeMap<N, BTreeSet<N>>) -> Vec<Vec<N>> {
    struct State<N> {
        index: BTreeMap<N, usize>,
        low: BTreeMap<N, usize>,
        stack: Vec<N>,
        on: BTreeSet<N>,
        out: Vec<Vec<N>>,
    }
    fn strong<N: Ord + Clone>(v: &N, g: &BTreeMap<N, BTreeSet<N>>, s: &mut State<N>) {
        let i = s.index.len();
        s.index.insert(v.clone(), i);
        s.low.insert(v.clone(), i);
        s.stack.push(v.clone());
        s.on.insert(v.clone());
        for w in g.get(v).into_iter().flatten() {
            if !s.index.contains_key(w) {
                strong(w, g, s);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).expect("visited");
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().expect("on the stack");
                s.on.remove(&w);
                comp.push(w.clone());
                if w == *v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s =
        State { index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), on: BTreeSet::new(), out: Vec::new() };
    for v in graph.keys() {
        if !s.index.contains_key(v) {
            strong(v, graph, &mut s);
        }
    }
    s.out
}

/// The room of `file` among the children of folder `dir` (a file, or the sub-folder holding
/// it), or `None` when the file is not under `dir`.
fn room(dir: &Path, file: &Path) -> Option<PathBuf> {
    let rest = file.strip_prefix(dir).ok()?;
    let first = rest.iter().next()?;
    Some(dir.join(first))
}

fn describe<N: std::fmt::Debug>(found: &[Vec<N>], graph: &BTreeMap<N, BTreeSet<N>>) -> String
where
    N: Ord,
{
    let mut s = String::new();
    for c in found {
        s.push_str(&format!("circle of {}:\n", c.len()));
        for a in c {
            for b in graph.get(a).into_iter().flatten().filter(|b| c.contains(b)) {
                s.push_str(&format!("  {a:?} -> {b:?}\n"));
            }
        }
    }
    s
}

#[test]
fn the_layering_rule_holds_no_import_circle_between_files() {
    let graph = arrows(Path::new(env!("CARGO_MANIFEST_DIR")));
    assert!(graph.len() > 50, "read {} files of src/", graph.len());
    let found = circles(&graph);
    assert!(found.is_empty(), "import circles between files:\n{}", describe(&found, &graph));
}

#[test]
fn the_layering_rule_holds_no_import_circle_between_the_rooms_of_a_folder() {
    let graph = arrows(Path::new(env!("CARGO_MANIFEST_DIR")));
    let dirs: BTreeSet<PathBuf> =
        graph.keys().flat_map(|f| f.ancestors().skip(1).map(Path::to_path_buf).collect::<Vec<_>>()).collect();
    let mut report = String::new();
    for dir in &dirs {
        let mut rooms: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
        for (a, targets) in &graph {
            let Some(ra) = room(dir, a) else { continue };
            let entry = rooms.entry(ra.clone()).or_default();
            for rb in targets.iter().filter_map(|b| room(dir, b)).filter(|rb| *rb != ra) {
                entry.insert(rb);
            }
        }
        let found = circles(&rooms);
        if !found.is_empty() {
            report.push_str(&format!("in {}/:\n{}", dir.display(), describe(&found, &rooms)));
        }
    }
    assert!(report.is_empty(), "import circles between rooms:\n{report}");
}

/// The checker sees a circle when there is one (a made-up graph of three files).
#[test]
fn the_circle_finder_finds_a_circle_and_nothing_else() {
    let g: BTreeMap<&str, BTreeSet<&str>> = [
        ("a", BTreeSet::from(["b"])),
        ("b", BTreeSet::from(["c"])),
        ("c", BTreeSet::from(["a", "d"])),
        ("d", BTreeSet::new()),
    ]
    .into_iter()
    .collect();
    assert_eq!(circles(&g), vec![vec!["a", "b", "c"]]);
    assert_eq!(room(Path::new("sensor"), Path::new("sensor/lidar/mod.rs")), Some(PathBuf::from("sensor/lidar")));
    assert_eq!(module_path(Path::new("sensor/lidar/mod.rs")), vec!["sensor", "lidar"]);
}

/// The arrows the layering rule forbids outright (README, "Architecture"): a sensor reaches the
/// device only through the engine and hands over typed products, never ROS messages; the
/// product types import nothing but poses; the writers and the bag never know a sensor.
const FORBIDDEN: &[(&str, &str)] = &[
    ("sensor", "gpu"),
    ("sensor", "bag"),
    ("output", "sensor"),
    ("bag", "sensor"),
    ("product", "sensor"),
    ("product", "output"),
    ("product", "bag"),
    ("product", "engine"),
    ("product", "gpu"),
];

#[test]
fn no_forbidden_arrows() {
    let graph = arrows(Path::new(env!("CARGO_MANIFEST_DIR")));
    let bad: Vec<String> = graph
        .iter()
        .flat_map(|(a, targets)| {
            targets.iter().filter_map(move |b| {
                FORBIDDEN
                    .iter()
                    .any(|(from, to)| a.starts_with(from) && b.starts_with(to))
                    .then(|| format!("{} -> {}", a.display(), b.display()))
            })
        })
        .collect();
    assert!(bad.is_empty(), "arrows the layering rule forbids: {bad:?}");
    // The rule is seen: sensors do import the product types, and the bag maps them.
    let imports = |a: &str, b: &str| graph.iter().any(|(x, t)| x.starts_with(a) && t.iter().any(|y| y.starts_with(b)));
    assert!(imports("sensor", "product") && imports("bag", "product") && imports("output", "product"));
}
