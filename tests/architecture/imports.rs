//! The graph of which file of `src/` uses which: read from `use` declarations and from `crate::…`
//! and `super::…` paths in code, each resolved to the file that defines the item (through the
//! re-exports of the modules on the way). A module's own `pub use child::…` re-exports are a
//! façade, not a use, so they add no edge; a `mod child;` declaration adds none either.

use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::path::Path;

/// Each file (relative to the crate root, `src/…`) and the files it uses.
pub type Graph = BTreeMap<String, BTreeSet<String>>;

/// The graph of every `.rs` file under `root/src`.
pub fn graph(root: &Path) -> Graph {
    let mut sources = BTreeMap::new();
    collect(&root.join("src"), root, &mut sources);
    graph_of(&sources)
}

/// The graph of `sources` (path → text); paths look like `src/a/b.rs`.
pub fn graph_of(sources: &BTreeMap<String, String>) -> Graph {
    let files: BTreeMap<String, Parsed> = sources
        .iter()
        .map(|(path, text)| (path.clone(), Parsed::new(path, text)))
        .collect();
    let crate_files = CrateFiles { files: &files };
    files
        .iter()
        .map(|(path, parsed)| {
            let targets = parsed
                .uses
                .iter()
                .filter_map(|module| crate_files.resolve(module, 0))
                .filter(|target| target != path)
                .collect();
            (path.clone(), targets)
        })
        .collect()
}

/// Every circle of the graph: one shortest cycle per strongly connected component of more than
/// one file, each as the files in order with the first repeated at the end.
pub fn circles(graph: &Graph) -> Vec<Vec<String>> {
    tangles(graph).into_iter().map(|(_, cycle)| cycle).collect()
}

/// Each strongly connected component of more than one file, with one shortest cycle in it.
pub fn tangles(graph: &Graph) -> Vec<(Vec<String>, Vec<String>)> {
    strongly_connected(graph)
        .into_iter()
        .filter(|component| component.len() > 1)
        .map(|component| {
            let cycle = shortest_cycle(graph, &component);
            (component, cycle)
        })
        .collect()
}

fn collect(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("src/ is readable")
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            collect(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let name = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.insert(
                name,
                std::fs::read_to_string(&path).expect("a readable source"),
            );
        }
    }
}

/// `src/a/b.rs` → [a, b]; `src/a/mod.rs` → [a]; `src/lib.rs` and `src/main.rs` → [].
fn module_of(path: &str) -> Vec<String> {
    let inner = path.trim_start_matches("src/").trim_end_matches(".rs");
    let mut parts: Vec<String> = inner.split('/').map(str::to_string).collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// What one file declares and uses.
struct Parsed {
    module: Vec<String>,
    /// Module paths (absolute, from the crate root) of every item the file uses.
    uses: Vec<Vec<String>>,
    /// Names it re-exports (`pub use`), and the absolute path each stands for.
    reexports: HashMap<String, Vec<String>>,
}

impl Parsed {
    fn new(path: &str, text: &str) -> Parsed {
        let module = module_of(path);
        let code = blank_comments_and_literals(text);
        let children = declared_children(&code);
        let depth = InlineDepth::new(&code);
        let mut uses = Vec::new();
        let mut reexports = HashMap::new();
        let mut spans = Vec::new();
        for decl in use_declarations(&code) {
            spans.push(decl.span.clone());
            let inline = depth.at(decl.span.start);
            for tree_path in expand(&decl.tree) {
                let (segments, alias) = split_alias(&tree_path);
                let Some(absolute) = absolute(&module, &children, inline, &segments) else {
                    continue;
                };
                let own_child = children.contains(&segments[0]);
                if decl.public {
                    let name = alias.unwrap_or_else(|| segments.last().cloned().unwrap());
                    if name != "*" && inline == 0 {
                        reexports.insert(name, absolute.clone());
                    }
                    if own_child {
                        continue;
                    }
                }
                uses.push(absolute);
            }
        }
        for (at, segments) in code_paths(&code, &spans, &children) {
            if let Some(absolute) = absolute(&module, &children, depth.at(at), &segments) {
                uses.push(absolute);
            }
        }
        Parsed {
            module,
            uses,
            reexports,
        }
    }
}

/// The absolute module path that `segments` (as written in the file of `module`, inside
/// `inline` inline modules) names, or `None` for an external crate or an inline module's own
/// items.
fn absolute(
    module: &[String],
    children: &BTreeSet<String>,
    inline: usize,
    segments: &[String],
) -> Option<Vec<String>> {
    let first = segments.first()?.as_str();
    let joined = |mut base: Vec<String>, rest: &[String]| {
        base.extend(rest.iter().cloned());
        Some(base)
    };
    match first {
        "crate" => joined(Vec::new(), &segments[1..]),
        "super" => {
            // `super` inside an inline module (`mod tests { use super::*; }`) first leaves it.
            let (mut path, mut entered, mut i) = (module.to_vec(), inline, 0);
            while segments.get(i).is_some_and(|s| s == "super") {
                match entered {
                    0 => {
                        path.pop()?;
                    }
                    _ => entered -= 1,
                }
                i += 1;
            }
            match entered {
                0 => joined(path, &segments[i..]),
                _ => None,
            }
        }
        _ if inline > 0 => None,
        "self" => joined(module.to_vec(), &segments[1..]),
        _ if children.contains(first) => joined(module.to_vec(), segments),
        _ => None,
    }
}

struct CrateFiles<'a> {
    files: &'a BTreeMap<String, Parsed>,
}

impl CrateFiles<'_> {
    /// The deepest file along `module` (a path may end in an item name), following re-exports
    /// to the file that defines the item.
    fn resolve(&self, module: &[String], hops: usize) -> Option<String> {
        let file = (0..=module.len())
            .rev()
            .find_map(|n| self.file_of(&module[..n]))?;
        let parsed = &self.files[&file];
        let rest = &module[parsed.module.len()..];
        match rest.first().and_then(|name| parsed.reexports.get(name)) {
            Some(target) if hops < 16 => {
                let mut next = target.clone();
                next.extend(rest[1..].iter().cloned());
                self.resolve(&next, hops + 1).or(Some(file))
            }
            _ => Some(file),
        }
    }

    fn file_of(&self, module: &[String]) -> Option<String> {
        let candidates = match module {
            [] => vec!["src/lib.rs".to_string()],
            _ => {
                let joined = module.join("/");
                vec![format!("src/{joined}.rs"), format!("src/{joined}/mod.rs")]
            }
        };
        candidates.into_iter().find(|c| self.files.contains_key(c))
    }
}

/// `text` with comments, string and character literals blanked to spaces (offsets kept).
fn blank_comments_and_literals(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = bytes.to_vec();
    let mut i = 0;
    let blank = |out: &mut Vec<u8>, from: usize, to: usize| {
        for b in &mut out[from..to.min(bytes.len())] {
            if *b != b'\n' {
                *b = b' ';
            }
        }
    };
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                let end = text[i..].find('\n').map_or(bytes.len(), |n| i + n);
                blank(&mut out, i, end);
                i = end;
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                let (mut depth, mut j) = (1, i + 2);
                while j < bytes.len() && depth > 0 {
                    if bytes[j] == b'/' && bytes.get(j + 1) == Some(&b'*') {
                        depth += 1;
                        j += 2;
                    } else if bytes[j] == b'*' && bytes.get(j + 1) == Some(&b'/') {
                        depth -= 1;
                        j += 2;
                    } else {
                        j += 1;
                    }
                }
                blank(&mut out, i, j);
                i = j;
            }
            b'r' if raw_string_at(bytes, i).is_some() => {
                let end = raw_string_at(bytes, i).unwrap();
                blank(&mut out, i, end);
                i = end;
            }
            b'"' => {
                let mut j = i + 1;
                while j < bytes.len() && bytes[j] != b'"' {
                    j += if bytes[j] == b'\\' { 2 } else { 1 };
                }
                blank(&mut out, i, j + 1);
                i = j + 1;
            }
            b'\'' => {
                // A character literal ('x', '\n', '\u{1F600}'), not a lifetime ('a).
                let end = if bytes.get(i + 1) == Some(&b'\\') {
                    text[i + 2..].find('\'').map(|n| i + 2 + n + 1)
                } else {
                    let c = text[i + 1..].chars().next().map_or(1, char::len_utf8);
                    (bytes.get(i + 1 + c) == Some(&b'\'')).then_some(i + 2 + c)
                };
                match end {
                    Some(end) => {
                        blank(&mut out, i, end);
                        i = end;
                    }
                    None => i += 1,
                }
            }
            _ => i += 1,
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Where a raw string literal (`r"…"`, `r#"…"#`) starting at `i` ends, if one does.
fn raw_string_at(bytes: &[u8], i: usize) -> Option<usize> {
    if i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_') {
        return None;
    }
    let mut j = i + 1;
    let mut hashes = 0;
    while bytes.get(j) == Some(&b'#') {
        hashes += 1;
        j += 1;
    }
    if bytes.get(j) != Some(&b'"') {
        return None;
    }
    let close: Vec<u8> = std::iter::once(b'"')
        .chain(std::iter::repeat_n(b'#', hashes))
        .collect();
    let body = j + 1;
    (body..bytes.len())
        .find(|&k| bytes[k..].starts_with(&close))
        .map(|k| k + close.len())
}

fn is_ident(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// Whether the keyword `word` starts at `i` (not inside a longer identifier).
fn keyword_at(code: &[u8], i: usize, word: &str) -> bool {
    code[i..].starts_with(word.as_bytes())
        && (i == 0 || !is_ident(code[i - 1]))
        && code.get(i + word.len()).is_none_or(|&b| !is_ident(b))
}

/// The child modules a file declares with `mod name;`.
fn declared_children(code: &str) -> BTreeSet<String> {
    let bytes = code.as_bytes();
    let mut out = BTreeSet::new();
    for i in 0..bytes.len() {
        if !keyword_at(bytes, i, "mod") {
            continue;
        }
        let rest = code[i + 3..].trim_start();
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !name.is_empty() && rest[name.len()..].trim_start().starts_with(';') {
            out.insert(name);
        }
    }
    out
}

/// How many inline modules (`mod name { … }`) enclose each offset.
struct InlineDepth {
    /// (offset, depth from that offset on), in order.
    marks: Vec<(usize, usize)>,
}

impl InlineDepth {
    fn new(code: &str) -> InlineDepth {
        let bytes = code.as_bytes();
        let (mut braces, mut inline, mut marks) = (0usize, Vec::new(), vec![(0, 0)]);
        let mut pending_mod = false;
        for i in 0..bytes.len() {
            if keyword_at(bytes, i, "mod") {
                let rest = code[i + 3..].trim_start();
                let name_len = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .count();
                pending_mod = rest[name_len..].trim_start().starts_with('{');
            }
            match bytes[i] {
                b'{' => {
                    braces += 1;
                    if pending_mod {
                        inline.push(braces);
                        pending_mod = false;
                        marks.push((i, inline.len()));
                    }
                }
                b'}' => {
                    if inline.last() == Some(&braces) {
                        inline.pop();
                        marks.push((i, inline.len()));
                    }
                    braces = braces.saturating_sub(1);
                }
                b';' => pending_mod = false,
                _ => {}
            }
        }
        InlineDepth { marks }
    }

    fn at(&self, offset: usize) -> usize {
        let k = self.marks.partition_point(|&(at, _)| at <= offset);
        self.marks[k.saturating_sub(1)].1
    }
}

/// One `use` declaration: its tree (`a::{b, c::d}`), whether it is `pub`, and where it lies.
struct UseDecl {
    tree: String,
    public: bool,
    span: std::ops::Range<usize>,
}

fn use_declarations(code: &str) -> Vec<UseDecl> {
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if !keyword_at(bytes, i, "use") {
            i += 1;
            continue;
        }
        let Some(end) = code[i..].find(';').map(|n| i + n) else {
            break;
        };
        let before = code[..i].trim_end();
        let public = before.ends_with("pub")
            || (before.ends_with(')') && {
                let open = before.rfind('(').unwrap_or(0);
                before[..open].trim_end().ends_with("pub")
            });
        out.push(UseDecl {
            tree: code[i + 3..end].to_string(),
            public,
            span: i..end,
        });
        i = end;
    }
    out
}

/// `a::{b, c::{d, e}}` → [a::b, a::c::d, a::c::e].
fn expand(tree: &str) -> Vec<String> {
    let tree: String = tree.split_whitespace().collect::<Vec<_>>().join(" ");
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        return vec![tree.to_string()];
    };
    let close = tree.rfind('}').unwrap_or(tree.len());
    let prefix = &tree[..open];
    let inner = &tree[open + 1..close];
    let mut parts = Vec::new();
    let (mut depth, mut current) = (0, String::new());
    for c in inner.chars() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            _ => {}
        }
        if c == ',' && depth == 0 {
            parts.push(std::mem::take(&mut current));
        } else {
            current.push(c);
        }
    }
    parts.push(current);
    parts
        .iter()
        .filter(|p| !p.trim().is_empty())
        .flat_map(|p| expand(p))
        .map(|p| match p.as_str() {
            "self" => prefix.trim_end_matches("::").to_string(),
            _ => format!("{prefix}{p}"),
        })
        .collect()
}

/// A use path's segments and its `as` alias.
fn split_alias(path: &str) -> (Vec<String>, Option<String>) {
    let (path, alias) = match path.split_once(" as ") {
        Some((p, a)) => (p, Some(a.trim().to_string())),
        None => (path, None),
    };
    let segments = path
        .split("::")
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    (segments, alias)
}

/// Every `crate::…`, `super::…` and `child::…` path (`child` a module the file declares) in
/// code outside the `use` declarations at `spans`.
fn code_paths(
    code: &str,
    spans: &[std::ops::Range<usize>],
    children: &BTreeSet<String>,
) -> Vec<(usize, Vec<String>)> {
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let at_word =
            is_ident(bytes[i]) && (i == 0 || !(is_ident(bytes[i - 1]) || bytes[i - 1] == b':'));
        let word_len = bytes[i..].iter().take_while(|&&b| is_ident(b)).count();
        let word = &code[i..i + word_len];
        let starts = at_word
            && (word == "crate" || word == "super" || children.contains(word))
            && code[i + word_len..].starts_with("::");
        if !starts || spans.iter().any(|s| s.contains(&i)) {
            i += word_len.max(1);
            continue;
        }
        let mut segments = Vec::new();
        let mut j = i;
        loop {
            let len = bytes[j..].iter().take_while(|&&b| is_ident(b)).count();
            if len == 0 {
                break;
            }
            segments.push(code[j..j + len].to_string());
            j += len;
            if !code[j..].starts_with("::") {
                break;
            }
            j += 2;
        }
        if segments.len() > 1 {
            out.push((i, segments));
        }
        i = j.max(i + 1);
    }
    out
}

/// Tarjan's strongly connected components, iteratively.
fn strongly_connected(graph: &Graph) -> Vec<Vec<String>> {
    let names: Vec<&String> = graph.keys().collect();
    let index_of: HashMap<&String, usize> =
        names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let edges: Vec<Vec<usize>> = names
        .iter()
        .map(|n| {
            graph[*n]
                .iter()
                .filter_map(|t| index_of.get(t).copied())
                .collect()
        })
        .collect();
    let n = names.len();
    let (mut index, mut low) = (vec![usize::MAX; n], vec![0; n]);
    let (mut on_stack, mut stack, mut components) = (vec![false; n], Vec::new(), Vec::new());
    let mut counter = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut work = vec![(root, 0usize)];
        while let Some(&mut (v, ref mut next)) = work.last_mut() {
            if *next == 0 && index[v] == usize::MAX {
                index[v] = counter;
                low[v] = counter;
                counter += 1;
                stack.push(v);
                on_stack[v] = true;
            }
            if let Some(&w) = edges[v].get(*next) {
                *next += 1;
                if index[w] == usize::MAX {
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            work.pop();
            if let Some(&(parent, _)) = work.last() {
                low[parent] = low[parent].min(low[v]);
            }
            if low[v] == index[v] {
                let mut component = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    component.push(names[w].clone());
                    if w == v {
                        break;
                    }
                }
                component.sort();
                components.push(component);
            }
        }
    }
    components
}

/// A shortest cycle through the first file of `component`, by breadth-first search inside it.
fn shortest_cycle(graph: &Graph, component: &[String]) -> Vec<String> {
    let inside: BTreeSet<&String> = component.iter().collect();
    let start = &component[0];
    let mut previous: HashMap<&String, &String> = HashMap::new();
    let mut queue = VecDeque::from([start]);
    while let Some(u) = queue.pop_front() {
        for w in &graph[u] {
            if !inside.contains(w) {
                continue;
            }
            if w == start {
                let mut path = vec![u.clone()];
                let mut at = u;
                while let Some(p) = previous.get(at) {
                    path.push((*p).clone());
                    at = p;
                }
                path.reverse();
                path.insert(0, start.clone());
                path.dedup();
                path.push(start.clone());
                return path;
            }
            if w != start && !previous.contains_key(w) {
                previous.insert(w, u);
                queue.push_back(w);
            }
        }
    }
    component.to_vec()
}
