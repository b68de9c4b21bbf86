#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
//! The shape of the sources: no import circle between the files of `predictor-core`, `fw-common` and
//! `firmware-sim`, and no file of the core longer than a reader can take in.
//!
//! A circle (a.rs uses b.rs, which uses a.rs) means neither file can be read, tested or moved without the other.
//! This check reads the sources as text (no compiler), so it is fast and runs on every `cargo test`:
//!
//! - each file is one node; an inline module (`mod dsp { .. }`) belongs to its file, `#[path]` is followed;
//! - an edge is a `use` declaration (re-exports included) or an explicit `crate::`/`super::`/`self::` path in the
//!   code, resolved to the file that defines the item: a name that a module re-exports or imports (`pub use
//!   x::Y`, `use crate::Y`) is followed to the module it comes from;
//! - items under `#[cfg(test)]` are left out: they are not part of the build, and a test may use what it likes.
//!
//! A failure names every circle with the lines that make it.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The crates checked, by the path of their root file from the workspace root.
const CRATE_ROOTS: [&str; 3] =
    ["predictor-core/src/lib.rs", "firmware-sim/targets/fw-common/src/lib.rs", "firmware-sim/src/lib.rs"];

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// Tokens of one file with their line numbers; comments, strings, characters and lifetimes dropped.
fn tokenize(src: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    let at = |j: usize| c.get(j).copied().unwrap_or('\0');
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch == '/' && at(i + 1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && at(i + 1) == '*' {
            let mut depth = 0;
            loop {
                if i >= c.len() {
                    break;
                }
                if c[i] == '/' && at(i + 1) == '*' {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && at(i + 1) == '/' {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if c[i] == '\n' {
                        line += 1;
                    }
                    i += 1;
                }
            }
        } else if let Some(len) = raw_string_start(&c, i) {
            // r"..", r#".."#, br"..", cr"..": ends at a quote followed by as many hashes.
            let hashes = len - 1 - usize::from(ch == 'b' || ch == 'c') - 1;
            i += len;
            while i < c.len() {
                if c[i] == '\n' {
                    line += 1;
                }
                if c[i] == '"' && (1..=hashes).all(|h| at(i + h) == '#') {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
        } else if ch == '"' || (ch == 'b' && at(i + 1) == '"') {
            i += if ch == 'b' { 2 } else { 1 };
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                if at(i) == '\n' {
                    line += 1;
                }
                i += 1;
            }
            i += 1;
        } else if ch == '\'' {
            // A character literal ('a', '\n', '\u{..}') or a lifetime ('a, 'static).
            if at(i + 1) == '\\' {
                // The escaped character itself may be a quote ('\''): skip it before looking for the end.
                i += 3;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if at(i + 2) == '\'' {
                i += 3;
            } else {
                i += 1;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
            }
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            if word == "b" && at(i) == '\'' {
                continue; // b'x': the quote is read next as a character literal
            }
            out.push((Tok::Ident(word), line));
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                // `0..n` is two numbers around a range, not one number.
                if c[i] == '.' && at(i + 1) == '.' {
                    break;
                }
                i += 1;
            }
        } else if ch == ':' && at(i + 1) == ':' {
            out.push((Tok::Path, line));
            i += 2;
        } else {
            out.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    out
}

/// The length of a raw string's opening (`r#"` is 3) when one starts at `i`.
fn raw_string_start(c: &[char], i: usize) -> Option<usize> {
    let mut j = i;
    if matches!(c.get(j), Some('b' | 'c')) {
        j += 1;
    }
    if c.get(j) != Some(&'r') {
        return None;
    }
    // Part of a longer identifier (`bar"`)? Only when the previous character is not part of a word.
    if i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_') {
        return None;
    }
    j += 1;
    while c.get(j) == Some(&'#') {
        j += 1;
    }
    (c.get(j) == Some(&'"')).then_some(j + 1 - i)
}

/// One file of a crate, as the checker sees it.
struct File {
    path: PathBuf,
    /// `(module it is read in, path as written, line)` for every use and explicit path.
    refs: Vec<(Vec<String>, Vec<String>, usize)>,
}

/// A crate's modules: module path -> file index, and each module's imported names -> the path they stand for.
#[derive(Default)]
struct Crate {
    files: Vec<File>,
    /// Module path -> its files: more than one when modules of one name sit under different `cfg`s.
    modules: BTreeMap<Vec<String>, Vec<usize>>,
    /// `(module, name)` -> the path as written in that module's `use`.
    aliases: BTreeMap<(Vec<String>, String), Vec<String>>,
}

/// The path from the crate root that `segs`, read in module `m`, names: `crate`/`self`/`super` resolved, a bare
/// first segment taken as a child module of `m` (2018 paths); `None` for other crates and the standard library.
fn absolute(krate: &Crate, m: &[String], segs: &[String]) -> Option<Vec<String>> {
    let mut base: Vec<String> = m.to_vec();
    let mut rest = segs;
    match segs.first().map(String::as_str) {
        Some("crate") => {
            base.clear();
            rest = &segs[1..];
        }
        Some("self") => rest = &segs[1..],
        Some("super") => {
            while rest.first().map(String::as_str) == Some("super") {
                base.pop();
                rest = &rest[1..];
            }
        }
        Some(first) => {
            let mut child = m.to_vec();
            child.push(first.to_string());
            if !krate.modules.contains_key(&child) {
                // A name the module imported (`use crate::math;` then `math::dot`), unless it names itself.
                let written = krate.aliases.get(&(m.to_vec(), first.to_string()))?;
                if written.len() == 1 {
                    return None;
                }
                let mut target = absolute(krate, m, written)?;
                target.extend(segs[1..].iter().cloned());
                return Some(target);
            }
        }
        None => return None,
    }
    base.extend(rest.iter().cloned());
    Some(base)
}

/// Expands a `use` tree starting at token `i` (after `use`); returns the paths and the index after the `;`.
fn use_tree(
    toks: &[(Tok, usize)],
    mut i: usize,
    prefix: &[String],
    out: &mut Vec<(Vec<String>, Option<String>)>,
) -> usize {
    let mut path: Vec<String> = prefix.to_vec();
    while i < toks.len() {
        match &toks[i].0 {
            Tok::Ident(w) if w == "as" => {
                let alias = match toks.get(i + 1) {
                    Some((Tok::Ident(a), _)) => a.clone(),
                    _ => String::new(),
                };
                out.push((path.clone(), Some(alias)));
                path = prefix.to_vec();
                i += 2;
                continue;
            }
            Tok::Ident(w) => path.push(w.clone()),
            Tok::Path => {}
            Tok::Punct('*') => {
                out.push((path.clone(), Some("*".into())));
                path = prefix.to_vec();
            }
            Tok::Punct('{') => {
                i = use_tree(toks, i + 1, &path, out);
                path = prefix.to_vec();
                continue;
            }
            Tok::Punct(',') => {
                if path.len() > prefix.len() {
                    out.push((path.clone(), None));
                }
                path = prefix.to_vec();
            }
            Tok::Punct('}') | Tok::Punct(';') => {
                if path.len() > prefix.len() {
                    out.push((path, None));
                }
                return i + 1;
            }
            Tok::Punct(_) => {}
        }
        i += 1;
    }
    i
}

/// The index just past the item starting at `i`: its `;` (outside brackets) or its outermost `{ .. }`.
fn skip_item(toks: &[(Tok, usize)], mut i: usize) -> usize {
    let mut depth = 0i32;
    while i < toks.len() {
        match toks[i].0 {
            Tok::Punct('(') | Tok::Punct('[') => depth += 1,
            Tok::Punct(')') | Tok::Punct(']') => depth -= 1,
            Tok::Punct(';') if depth == 0 => return i + 1,
            Tok::Punct('{') if depth == 0 => {
                let mut braces = 0;
                while i < toks.len() {
                    match toks[i].0 {
                        Tok::Punct('{') => braces += 1,
                        Tok::Punct('}') => {
                            braces -= 1;
                            if braces == 0 {
                                return i + 1;
                            }
                        }
                        _ => {}
                    }
                    i += 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    i
}

/// Reads the file of module `m` and, recursively, the files of the modules it declares.
fn read_module(krate: &mut Crate, m: Vec<String>, path: PathBuf) {
    let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let toks = tokenize(&src);
    let index = krate.files.len();
    krate.files.push(File { path: path.clone(), refs: Vec::new() });
    krate.modules.entry(m.clone()).or_default().push(index);
    // A `foo.rs` keeps its children in `foo/`; `mod.rs` and `lib.rs` in their own directory.
    let dir = match path.file_name().and_then(|n| n.to_str()) {
        Some("mod.rs" | "lib.rs" | "main.rs") => path.parent().unwrap().to_path_buf(),
        _ => path.with_extension(""),
    };

    // The module stack: (module path, brace depth at which it closes).
    let mut stack: Vec<(Vec<String>, i32)> = vec![(m.clone(), 0)];
    let mut depth = 0i32;
    let mut pending_path: Option<String> = None;
    let mut children = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let here = stack.last().unwrap().0.clone();
        // An attribute applies to the next item only (`pub(crate)` may stand between it and `mod`).
        if matches!(&toks[i].0, Tok::Ident(w) if !matches!(w.as_str(), "pub" | "crate" | "mod")) {
            pending_path = None;
        }
        match &toks[i].0 {
            Tok::Punct('#') => {
                // An attribute: `#[..]` or `#![..]`.
                let open = if matches!(toks.get(i + 1), Some((Tok::Punct('!'), _))) { i + 2 } else { i + 1 };
                let mut j = open + 1;
                let mut brackets = 1;
                while j < toks.len() && brackets > 0 {
                    match toks[j].0 {
                        Tok::Punct('[') => brackets += 1,
                        Tok::Punct(']') => brackets -= 1,
                        _ => {}
                    }
                    j += 1;
                }
                let body = &toks[open + 1..j.saturating_sub(1)];
                let words: Vec<&str> = body
                    .iter()
                    .filter_map(|(t, _)| if let Tok::Ident(w) = t { Some(w.as_str()) } else { None })
                    .collect();
                if open == i + 1 && words == ["cfg", "test"] {
                    i = skip_item(&toks, j);
                    continue;
                }
                if words == ["path"] {
                    // The string literal was dropped by the tokenizer; read it from the source line.
                    let line = src.lines().nth(toks[i].1 - 1).unwrap_or("");
                    pending_path = line.split('"').nth(1).map(str::to_string);
                }
                i = j;
                continue;
            }
            Tok::Ident(w) if w == "mod" => {
                if let Some((Tok::Ident(name), _)) = toks.get(i + 1) {
                    let mut child = here.clone();
                    child.push(name.clone());
                    match toks.get(i + 2) {
                        Some((Tok::Punct(';'), _)) => {
                            let file = match pending_path.take() {
                                Some(p) => path.parent().unwrap().join(p),
                                None if stack.len() == 1 => {
                                    let flat = dir.join(format!("{name}.rs"));
                                    if flat.exists() { flat } else { dir.join(name).join("mod.rs") }
                                }
                                None => panic!("{}: a file module inside an inline module", path.display()),
                            };
                            children.push((child, file));
                            i += 3;
                            continue;
                        }
                        Some((Tok::Punct('{'), _)) => {
                            depth += 1;
                            krate.modules.entry(child.clone()).or_default().push(index);
                            stack.push((child, depth));
                            i += 3;
                            continue;
                        }
                        _ => {}
                    }
                }
            }
            Tok::Ident(w) if w == "use" => {
                let mut paths = Vec::new();
                let line = toks[i].1;
                i = use_tree(&toks, i + 1, &[], &mut paths);
                for (mut p, alias) in paths {
                    // `use a::b::{self}` imports `b` itself.
                    if p.len() > 1 && p.last().map(String::as_str) == Some("self") {
                        p.pop();
                    }
                    let name = alias.unwrap_or_else(|| p.last().cloned().unwrap_or_default());
                    if !matches!(name.as_str(), "*" | "_" | "self" | "crate" | "super") {
                        krate.aliases.insert((here.clone(), name), p.clone());
                    }
                    krate.files[index].refs.push((here.clone(), p, line));
                }
                continue;
            }
            // A path in the code (`crate::a::b`, `super::x`, `kernel::f` for a child module or an imported name);
            // one from another crate or the standard library resolves to nothing later.
            Tok::Ident(w) if i == 0 || toks[i - 1].0 != Tok::Path => {
                if matches!(toks.get(i + 1), Some((Tok::Path, _))) {
                    let line = toks[i].1;
                    let mut segs = vec![w.clone()];
                    let mut j = i + 1;
                    while matches!(toks.get(j), Some((Tok::Path, _))) {
                        match toks.get(j + 1) {
                            Some((Tok::Ident(s), _)) => segs.push(s.clone()),
                            _ => break,
                        }
                        j += 2;
                    }
                    krate.files[index].refs.push((here.clone(), segs, line));
                    i = j;
                    continue;
                }
            }
            Tok::Punct('{') => depth += 1,
            Tok::Punct('}') => {
                if stack.len() > 1 && stack.last().unwrap().1 == depth {
                    stack.pop();
                }
                depth -= 1;
            }
            _ => {}
        }
        i += 1;
    }
    for (child, file) in children {
        read_module(krate, child, file);
    }
}

/// The files that define what `path` names, following imports and re-exports (more than one when modules of one
/// name sit under different `cfg`s: an edge to each).
fn resolve(krate: &Crate, path: &[String], seen: &mut BTreeSet<Vec<String>>) -> Vec<usize> {
    if !seen.insert(path.to_vec()) {
        return Vec::new();
    }
    let Some(k) = (0..=path.len()).rev().find(|&k| krate.modules.contains_key(&path[..k])) else {
        return Vec::new();
    };
    if k < path.len()
        && let Some(written) = krate.aliases.get(&(path[..k].to_vec(), path[k].clone()))
        && let Some(target) = absolute(krate, &path[..k], written)
    {
        let mut next = target;
        next.extend(path[k + 1..].iter().cloned());
        let files = resolve(krate, &next, seen);
        if !files.is_empty() {
            return files;
        }
    }
    krate.modules.get(&path[..k]).cloned().unwrap_or_default()
}

/// The strongly connected components of more than one file (Tarjan's algorithm).
fn circles(n: usize, edges: &BTreeMap<usize, BTreeSet<usize>>) -> Vec<Vec<usize>> {
    struct Walk<'a> {
        edges: &'a BTreeMap<usize, BTreeSet<usize>>,
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(w: &mut Walk<'_>, v: usize) {
        w.index[v] = Some(w.next);
        w.low[v] = w.next;
        w.next += 1;
        w.stack.push(v);
        w.on_stack[v] = true;
        for &u in w.edges.get(&v).into_iter().flatten() {
            match w.index[u] {
                None => {
                    visit(w, u);
                    w.low[v] = w.low[v].min(w.low[u]);
                }
                Some(iu) if w.on_stack[u] => w.low[v] = w.low[v].min(iu),
                Some(_) => {}
            }
        }
        if Some(w.low[v]) == w.index[v] {
            let mut component = Vec::new();
            while let Some(u) = w.stack.pop() {
                w.on_stack[u] = false;
                component.push(u);
                if u == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort_unstable();
                w.out.push(component);
            }
        }
    }
    let mut w = Walk {
        edges,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if w.index[v].is_none() {
            visit(&mut w, v);
        }
    }
    w.out
}

/// Every circle of one crate, written out with the lines that make it; empty when there is none.
fn report(root: &Path) -> (Crate, String) {
    let mut krate = Crate::default();
    read_module(&mut krate, Vec::new(), root.to_path_buf());
    let mut edges: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    let mut sites: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (from, file) in krate.files.iter().enumerate() {
        for (m, written, line) in &file.refs {
            let Some(abs) = absolute(&krate, m, written) else { continue };
            for to in resolve(&krate, &abs, &mut BTreeSet::new()) {
                if to != from {
                    edges.entry(from).or_default().insert(to);
                    sites.entry((from, to)).or_default().push(*line);
                }
            }
        }
    }
    let base = root.parent().unwrap();
    let name = |f: usize| krate.files[f].path.strip_prefix(base).unwrap_or(&krate.files[f].path).display().to_string();
    let mut text = String::new();
    for component in circles(krate.files.len(), &edges) {
        let names: Vec<String> = component.iter().map(|&f| name(f)).collect();
        writeln!(text, "circle in {}: {}", root.display(), names.join(", ")).unwrap();
        for &a in &component {
            for &b in &component {
                if let Some(lines) = sites.get(&(a, b)) {
                    let lines: Vec<String> = lines.iter().map(usize::to_string).collect();
                    writeln!(text, "  {} -> {} (lines {})", name(a), name(b), lines.join(", ")).unwrap();
                }
            }
        }
    }
    (krate, text)
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Longest non-test source file of the core, in lines. The assembly kernels (`asm!` and `global_asm!` listings, one
/// instruction per line) are exempt; a file's own `#[cfg(test)]` module does not count.
const MAX_CORE_FILE_LINES: usize = 600;

/// The lines of `src` outside its test modules (a `#[cfg(test)]` line, possibly further attribute lines, then a
/// `mod` line opening a block, up to the line that closes it at the same indentation).
fn non_test_lines(src: &str) -> usize {
    let lines: Vec<&str> = src.lines().collect();
    let (mut count, mut i) = (0, 0);
    while i < lines.len() {
        if lines[i].trim() == "#[cfg(test)]" {
            let mut j = i + 1;
            while j < lines.len() && lines[j].trim_start().starts_with("#[") {
                j += 1;
            }
            if let Some(open) =
                lines.get(j).filter(|l| l.trim_start().starts_with("mod ") && l.trim_end().ends_with('{'))
            {
                let indent = &open[..open.len() - open.trim_start().len()];
                let close = format!("{indent}}}");
                let end = (j + 1..lines.len()).find(|&k| lines[k].trim_end() == close).unwrap_or(lines.len() - 1);
                i = end + 1;
                continue;
            }
        }
        count += 1;
        i += 1;
    }
    count
}

#[test]
fn core_files_stay_short() {
    let (krate, _) = report(&workspace().join(CRATE_ROOTS[0]));
    let mut long = Vec::new();
    for file in &krate.files {
        let src = std::fs::read_to_string(&file.path).unwrap();
        let assembly = src.contains("asm!(");
        let n = non_test_lines(&src);
        if !assembly && n > MAX_CORE_FILE_LINES {
            long.push(format!("{}: {n} lines", file.path.display()));
        }
    }
    assert!(
        long.is_empty(),
        "core files over {MAX_CORE_FILE_LINES} lines (split them by concern):\n{}",
        long.join("\n")
    );
    // The count itself: the lines around a test module count, the module does not; a test function does.
    assert_eq!(non_test_lines("a\nb\n#[cfg(test)]\nmod tests {\n    x\n}\nc\n"), 3);
    assert_eq!(non_test_lines("a\n#[cfg(test)]\n#[allow(x)]\nmod tests {\n}\n"), 1);
    assert_eq!(non_test_lines("a\n#[cfg(test)]\nfn f() {}\n"), 3);
    assert_eq!(non_test_lines("a\nb\n"), 2);
}

#[test]
fn no_file_imports_itself_through_others() {
    let mut all = String::new();
    for root in CRATE_ROOTS {
        let (krate, text) = report(&workspace().join(root));
        // The walk must have found the crate's modules, or an empty graph would pass.
        assert!(krate.files.len() >= 5, "{root}: only {} files read", krate.files.len());
        all.push_str(&text);
    }
    assert!(all.is_empty(), "import circles between source files:\n{all}");
}

/// The checker itself, on hand-written crates: it must see a circle through a re-export, an inline module,
/// `super` and `#[path]`, and must not see one in a test module or a comment.
#[test]
fn the_checker_sees_circles_and_only_circles() {
    let dir = std::env::temp_dir().join(format!("module-graph-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("src/outer")).unwrap();
    let write = |p: &str, s: &str| std::fs::write(dir.join(p), s).unwrap();
    write(
        "src/lib.rs",
        "pub mod a;\npub mod b;\npub mod outer;\n#[path = \"odd_name.rs\"]\nmod odd;\npub use a::Thing;\n",
    );
    // a uses Thing2 through the crate root's re-export chain; b uses a's Thing through lib.rs.
    write("src/a.rs", "pub struct Thing;\nfn f() -> crate::b::Other { todo!() }\n");
    write(
        "src/b.rs",
        "use crate::Thing;\npub struct Other;\n// crate::odd::x in a comment\nconst S: &str = \"crate::odd::y\";\n\
         #[cfg(test)]\nmod tests { use crate::odd::Z; }\n",
    );
    write("src/odd_name.rs", "pub struct Z;\n");
    write("src/outer/mod.rs", "pub mod inner;\npub struct P;\nmod hidden { pub fn g() { super::inner::h(); } }\n");
    write("src/outer/inner.rs", "pub fn h() { let _ = 'x'; let _: &'static str = r#\"super::P\"#; }\n");

    let (krate, text) = report(&dir.join("src/lib.rs"));
    assert_eq!(krate.files.len(), 6);
    assert!(text.contains("circle in") && text.contains("a.rs, b.rs"), "{text}");
    assert!(text.contains("a.rs -> b.rs (lines 2)"), "{text}");
    assert!(text.contains("b.rs -> a.rs (lines 1)"), "{text}");
    assert_eq!(text.matches("circle in").count(), 1, "{text}");

    // Now a real circle through `super` from an inline module of a child, and `#[path]`.
    write("src/outer/inner.rs", "pub fn h() { super::P; crate::odd::Z; }\n");
    write("src/outer/mod.rs", "pub mod inner;\npub struct P;\nmod hidden { pub fn g() { super::inner::h(); } }\n");
    write("src/odd_name.rs", "pub struct Z;\nfn k() { crate::outer::inner::h(); }\n");
    let (_, text) = report(&dir.join("src/lib.rs"));
    assert_eq!(text.matches("circle in").count(), 2, "{text}");
    let second = text.lines().filter(|l| l.starts_with("circle in")).nth(1).unwrap();
    for name in ["outer/inner.rs", "outer/mod.rs", "odd_name.rs"] {
        assert!(second.contains(name), "{name}: {text}");
    }
    assert!(text.contains("outer/mod.rs -> outer/inner.rs (lines 3)"), "{text}");

    // Ways a circle once hid: a `{self}` import used as a path, an escaped quote in a character literal before a
    // path, and two modules of one name under different `cfg`s (an edge goes to each).
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("src/m")).unwrap();
    write(
        "src/lib.rs",
        "pub mod m;
pub mod x;
pub mod y;
pub mod z;
",
    );
    write(
        "src/m/mod.rs",
        "pub mod c;
",
    );
    write(
        "src/m/c.rs",
        "pub fn f() { crate::x::g(); }
",
    );
    write(
        "src/x.rs",
        "use crate::m::{self};
pub fn g() { m::c::f(); }
",
    );
    write(
        "src/y.rs",
        "pub fn q(c: char) -> bool { matches!(c, '\\''|'\"') || crate::z::w() }
",
    );
    write(
        "src/z.rs",
        "#[cfg(unix)]\n#[path = \"z_unix.rs\"]\nmod k;\n#[cfg(not(unix))]\n#[path = \"z_other.rs\"]\nmod k;\n\
         pub fn w() -> bool { k::v() }\n",
    );
    write("src/z_unix.rs", "pub fn v() -> bool { true }\n");
    write("src/z_other.rs", "pub fn v() -> bool { crate::y::q('a') }\n");
    let (_, text) = report(&dir.join("src/lib.rs"));
    assert_eq!(text.matches("circle in").count(), 2, "{text}");
    assert!(text.contains("m/c.rs, x.rs") || text.contains("x.rs, m/c.rs"), "{text}");
    for name in ["y.rs", "z.rs", "z_other.rs"] {
        assert!(text.lines().any(|l| l.starts_with("circle in") && l.contains(name)), "{name}: {text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
