//! Loading a program: the root file and, transitively, every file it imports. Import paths
//! are relative to the importing file's folder. A file imported twice (a diamond) is loaded
//! once; an import that leads back to a file still being loaded is a cycle and is refused.

use super::parse;
use super::prescan::MAX_DEPTH;
use crate::ast::{self, Item};
use crate::diag::Diagnostic;
use crate::fs::{ReadError, ReadOptions};
use crate::lang::codes::Code;
use crate::span::{SourceMap, Span};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A loaded program: the root file and everything it imports, transitively.
#[derive(Debug, Clone, Default)]
pub struct Program {
    /// Every file read, including those that failed to parse; spans index into it.
    pub sources: SourceMap,
    /// The modules that parsed, in load order (depth first, imports after their importer).
    /// `modules[0]` is the root; the list is empty when the root could not be read or parsed.
    pub modules: Vec<ModuleUnit>,
}

/// One parsed file of a [`Program`].
#[derive(Debug, Clone)]
pub struct ModuleUnit {
    /// Its index in [`Program::sources`].
    pub file: u32,
    /// Its syntax tree.
    pub ast: ast::Module,
    /// `(alias, index into Program::modules)` for each import that loaded, in source order.
    /// Imports that failed (missing file, syntax error in it, cycle) are left out; their
    /// diagnostics say why.
    pub imports: Vec<(String, usize)>,
}

/// Loads a file and its imports (paths relative to the importing file). Returns the program
/// (with every module that parsed) and all diagnostics: syntax errors, unreadable files
/// (`fnt::io`), imports that don't resolve (`fnt::import`, on the path string), import cycles
/// (`fnt::import_cycle`, naming the chain `a.fnt → b.fnt → a.fnt`) and aliases used twice
/// in one file (`fnt::duplicate_alias`).
pub fn load(path: &Path) -> (Program, Vec<Diagnostic>) {
    load_with(path, &ReadOptions::default())
}

/// [`load`] with a chosen read root: the rule file, its imports and (later) its assets may
/// read only inside the root (the rule file's folder unless `opts.root` says otherwise) and
/// the `opts.allow` folders, see [`crate::fs`].
pub fn load_with(path: &Path, opts: &ReadOptions) -> (Program, Vec<Diagnostic>) {
    let mut l = Loader::default();
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let policy = match opts.policy_for(&dir) {
        Ok(p) => Arc::new(p),
        Err(e) => {
            let root = opts.root.as_deref().unwrap_or(&dir);
            let shown = if root.as_os_str().is_empty() { Path::new(".") } else { root };
            let d = Diagnostic::global(Code::Io, format!("cannot use `{}` as the read root: {e}", shown.display()));
            l.diags.push(d);
            return l.finish();
        }
    };
    l.sources.set_read_policy(policy.clone());
    match policy.read(path).map_err(|e| (e.help(), e.to_string())).and_then(|(c, b)| utf8(b).map(|t| (c, t))) {
        Ok((canonical, text)) => {
            let rel = policy.relative_name(&canonical);
            let file = l.sources.add(path.display().to_string(), Some(canonical), text);
            set_rel_name(&mut l.sources, rel);
            l.load_file(file, &dir);
        }
        Err((help, why)) => {
            let mut d = Diagnostic::global(Code::Io, format!("cannot read `{}`: {why}", path.display()));
            if let Some(h) = help {
                d = d.with_help(h);
            }
            l.diags.push(d);
        }
    }
    l.finish()
}

/// Same as [`load`] for a text not on disk (tests, snippets); imports resolve relative to
/// `base_dir`, which is also the read root.
pub fn load_str(name: &str, text: &str, base_dir: &Path) -> (Program, Vec<Diagnostic>) {
    let mut l = Loader::default();
    if let Ok(policy) = ReadOptions::default().policy_for(base_dir) {
        l.sources.set_read_policy(Arc::new(policy));
    }
    let file = l.sources.add(name, None, text);
    l.load_file(file, base_dir);
    l.finish()
}

fn set_rel_name(sources: &mut SourceMap, rel: String) {
    if let Some(f) = sources.last_mut() {
        f.rel_name = rel;
    }
}

/// The text of a file that must be UTF-8; the error names the line of the first bad byte
/// and shows nothing of the file.
fn utf8(bytes: Vec<u8>) -> Result<String, (Option<&'static str>, String)> {
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count() + 1;
        (None, format!("it is not UTF-8 text (byte {at}, line {line})"))
    })
}

#[derive(Default)]
struct Loader {
    sources: SourceMap,
    modules: Vec<ModuleUnit>,
    diags: Vec<Diagnostic>,
    /// File index → its module, or `None` if it did not parse.
    done: HashMap<u32, Option<usize>>,
    /// Files being loaded, outermost first.
    stack: Vec<u32>,
}

impl Loader {
    fn finish(self) -> (Program, Vec<Diagnostic>) {
        (Program { sources: self.sources, modules: self.modules }, self.diags)
    }

    /// Parses `file` and loads its imports; returns its module index.
    fn load_file(&mut self, file: u32, dir: &Path) -> Option<usize> {
        let text = self.sources.file(file).text.clone();
        let ast = match parse(file, &text) {
            Ok(m) => m,
            Err(ds) => {
                self.diags.extend(ds);
                self.done.insert(file, None);
                return None;
            }
        };
        let imports: Vec<ast::Import> = ast
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Import(imp) => Some(imp.clone()),
                _ => None,
            })
            .collect();
        let index = self.modules.len();
        self.modules.push(ModuleUnit { file, ast, imports: Vec::new() });
        self.done.insert(file, Some(index));
        self.stack.push(file);
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut resolved = Vec::new();
        for imp in imports {
            if let Some(first) = seen.get(&imp.alias.name) {
                self.diags.push(
                    Diagnostic::error(
                        Code::DuplicateAlias,
                        imp.alias.span,
                        format!("the alias `{}` is used by two imports", imp.alias.name),
                    )
                    .with_label("used again here")
                    .with_secondary(*first, "first used here")
                    .with_help("give each import its own name after `as`"),
                );
                continue;
            }
            seen.insert(imp.alias.name.clone(), imp.alias.span);
            if let Some(m) = self.import(&imp, dir) {
                resolved.push((imp.alias.name.clone(), m));
            }
        }
        self.stack.pop();
        self.modules[index].imports = resolved;
        Some(index)
    }

    fn import(&mut self, imp: &ast::Import, dir: &Path) -> Option<usize> {
        let joined = dir.join(&imp.path);
        let Some(policy) = self.sources.read_policy() else {
            // A text with no folder to read from (an editor buffer whose folder is gone).
            let why = "the importing text has no folder that imports may be read from".to_string();
            self.refuse(imp, &joined, why, Some("save the file in a folder first"));
            return None;
        };
        let canonical = match policy.check(&joined) {
            Ok(c) => c,
            Err(ReadError::NotFound(_)) => {
                let shown = if dir.as_os_str().is_empty() { ".".into() } else { dir.display().to_string() };
                self.diags.push(
                    Diagnostic::error(
                        Code::Import,
                        imp.path_span,
                        format!("cannot find the imported file `{}`", imp.path),
                    )
                    .with_label(format!("no file at `{}`", joined.display()))
                    .with_help(format!("import paths are relative to the importing file's folder (`{shown}`)")),
                );
                return None;
            }
            Err(e) => {
                self.refuse(imp, &joined, e.to_string(), e.help());
                return None;
            }
        };
        if let Some(file) = self.sources.find_path(&canonical) {
            if let Some(pos) = self.stack.iter().position(|&f| f == file) {
                let mut chain: Vec<String> =
                    self.stack[pos..].iter().map(|&f| self.sources.file(f).name.clone()).collect();
                chain.push(self.sources.file(file).name.clone());
                self.diags.push(
                    Diagnostic::error(Code::ImportCycle, imp.path_span, format!("import cycle: {}", chain.join(" → ")))
                        .with_label("this import leads back to a file that is still being loaded")
                        .with_help("move what the files share into a file of its own that each of them imports"),
                );
                return None;
            }
            return self.done.get(&file).copied().flatten();
        }
        if self.stack.len() >= MAX_DEPTH {
            self.diags.push(
                Diagnostic::error(
                    Code::TooDeep,
                    imp.path_span,
                    format!("imports nested deeper than {MAX_DEPTH} files"),
                )
                .with_label("one import too many"),
            );
            return None;
        }
        // Only rule files are parsed: a parse error shows the lines of the file, and the
        // lines of any other file (a key, a password file) must never reach a diagnostic.
        if !canonical.extension().is_some_and(|e| e.eq_ignore_ascii_case("fnt")) {
            let why = format!("`{}` is not a rule file (a `.fnt` file)", canonical.display());
            self.refuse(imp, &joined, why, Some("only `.fnt` files can be imported"));
            return None;
        }
        let Some(policy) = self.sources.read_policy() else {
            // A text with no folder to read from (an editor buffer whose folder is gone).
            let why = "the importing text has no folder that imports may be read from".to_string();
            self.refuse(imp, &joined, why, Some("save the file in a folder first"));
            return None;
        };
        let text = match policy.read(&canonical).map_err(|e| (e.help(), e.to_string())).and_then(|(_, b)| utf8(b)) {
            Ok(t) => t,
            Err((help, why)) => {
                self.refuse(imp, &joined, why, help);
                return None;
            }
        };
        let rel = policy.relative_name(&canonical);
        let file = self.sources.add(joined.display().to_string(), Some(canonical.clone()), text);
        set_rel_name(&mut self.sources, rel);
        let sub_dir: PathBuf = joined.parent().map(Path::to_path_buf).unwrap_or_default();
        self.load_file(file, &sub_dir)
    }

    /// An import that may not be read: the diagnostic names the path, never its contents.
    fn refuse(&mut self, imp: &ast::Import, joined: &Path, why: String, help: Option<&str>) {
        let mut d = Diagnostic::error(Code::Io, imp.path_span, format!("cannot import `{}`: {why}", joined.display()))
            .with_label("imported here");
        if let Some(h) = help {
            d = d.with_help(h);
        }
        self.diags.push(d);
    }
}
