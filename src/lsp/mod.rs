//! `fnt lsp`: a Language Server Protocol server over stdin and stdout (its own framing, with
//! limits, in [`transport`]; lsp-server's message types, lsp-types for their contents). It
//! owns the open documents and answers from what the compiler already has: diagnostics are
//! those of `fnt check`, hover text comes from the operation table (src/check/ops.rs), the operations table of docs/language.md
//! and the attrs' annotations, formatting is `fnt fmt`.
//!
//! Every change re-reads the whole document (full sync): loading, checking and compiling the
//! 400-line şadırvan takes a few milliseconds, less than the bookkeeping incremental
//! edits would need. A document that does not parse keeps the last tree that did, so hover,
//! go to definition and completion go on working from it while the user types. A handler
//! that panics answers with an error instead of taking the server down.

mod analysis;
pub mod transport;

use crate::diag::{Diagnostic, Severity};
use crate::syntax::{self, Program};
use analysis::{Context, Def, Kind, Occ};
use lsp_server::{ErrorCode, Message, Notification, Request, Response};
use lsp_types as lt;
use serde_json::Value;
use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

/// Runs the server until the client says `exit` (or closes stdin).
pub fn run() -> Result<(), String> {
    // Deeply nested text is parsed on a thread of its own; the walks here recurse over the
    // tree (at most `syntax::MAX_DEPTH` deep), so give them a stack to match.
    let worker = std::thread::Builder::new().stack_size(256 << 20).spawn(serve).map_err(|e| e.to_string())?;
    worker.join().map_err(|_| "the server thread panicked".to_string())?
}

fn serve() -> Result<(), String> {
    let stdin = std::io::stdin();
    serve_on(&mut std::io::BufReader::new(stdin.lock()), &mut std::io::stdout().lock())
}

/// Serves one client: reads its messages from `input` (through [`transport`]'s limits)
/// and writes the answers to `output`, until `exit` or the end of the input. An error is a
/// sentence for the user (a message the framing refuses, or the protocol broken).
pub fn serve_on(input: &mut impl BufRead, output: &mut impl Write) -> Result<(), String> {
    let mut send = |m: Message| m.write(output).map_err(|e| format!("cannot write a message: {e}"));
    initialize(input, &mut send)?;
    let mut server = Server::default();
    while let Some(msg) = transport::read_message(input)? {
        match msg {
            Message::Request(req) if req.method == "shutdown" => {
                send(Response::new_ok(req.id, Value::Null).into())?;
                return match transport::read_message(input)? {
                    Some(Message::Notification(n)) if n.method == "exit" => Ok(()),
                    Some(_) => Err("a message after `shutdown` that is not `exit`".into()),
                    None => Ok(()),
                };
            }
            Message::Request(req) => send(server.answer(req).into())?,
            Message::Notification(n) if n.method == "exit" => return Ok(()),
            Message::Notification(n) => {
                let method = n.method.clone();
                let out = catch_unwind(AssertUnwindSafe(|| server.notify(n))).unwrap_or_else(|_| {
                    vec![Notification::new(
                        "window/logMessage".into(),
                        serde_json::json!({"type": 1, "message": format!("fnt lsp: internal error handling {method}")}),
                    )]
                });
                for n in out {
                    send(n.into())?;
                }
            }
            Message::Response(_) => {}
        }
    }
    Ok(())
}

/// The handshake: requests before `initialize` are answered "not initialized", then the
/// capabilities are sent and `initialized` must follow.
fn initialize(input: &mut impl BufRead, send: &mut impl FnMut(Message) -> Result<(), String>) -> Result<(), String> {
    let caps = serde_json::to_value(capabilities()).map_err(|e| e.to_string())?;
    loop {
        match transport::read_message(input)? {
            Some(Message::Request(req)) if req.method == "initialize" => {
                send(Response::new_ok(req.id, serde_json::json!({ "capabilities": caps })).into())?;
                break;
            }
            Some(Message::Request(req)) => {
                let why = format!("expected the `initialize` request, got `{}`", req.method);
                send(Response::new_err(req.id, ErrorCode::ServerNotInitialized as i32, why).into())?;
            }
            Some(Message::Notification(n)) if n.method != "exit" => {}
            Some(_) => return Err("expected the `initialize` request".into()),
            None => return Err("the input ended before the `initialize` request".into()),
        }
    }
    match transport::read_message(input)? {
        Some(Message::Notification(n)) if n.method == "initialized" => Ok(()),
        Some(_) => Err("expected the `initialized` notification".into()),
        None => Err("the input ended before the `initialized` notification".into()),
    }
}

fn capabilities() -> lt::ServerCapabilities {
    lt::ServerCapabilities {
        text_document_sync: Some(lt::TextDocumentSyncCapability::Kind(lt::TextDocumentSyncKind::FULL)),
        hover_provider: Some(lt::HoverProviderCapability::Simple(true)),
        definition_provider: Some(lt::OneOf::Left(true)),
        references_provider: Some(lt::OneOf::Left(true)),
        completion_provider: Some(lt::CompletionOptions {
            trigger_characters: Some(vec!["(".into(), ".".into(), "\"".into(), "{".into(), "|".into()]),
            ..Default::default()
        }),
        document_symbol_provider: Some(lt::OneOf::Left(true)),
        document_formatting_provider: Some(lt::OneOf::Left(true)),
        rename_provider: Some(lt::OneOf::Left(true)),
        ..Default::default()
    }
}

/// One open document.
struct Doc {
    text: String,
    lines: Lines,
    /// The latest text that parsed, with its program and index.
    good: Option<Good>,
}

struct Good {
    text: String,
    lines: Lines,
    program: Program,
    defs: Vec<Def>,
    occs: Vec<Occ>,
    /// `good.text == doc.text`: positions in the document are positions in this tree.
    current: bool,
}

#[derive(Default)]
struct Server {
    docs: HashMap<String, Doc>,
}

type Answer = Result<Value, String>;

impl Server {
    fn answer(&mut self, req: Request) -> Response {
        let id = req.id.clone();
        match catch_unwind(AssertUnwindSafe(|| self.request(&req.method, req.params))) {
            Ok(Ok(v)) => Response::new_ok(id, v),
            Ok(Err(e)) if e == "method" => {
                Response::new_err(id, ErrorCode::MethodNotFound as i32, format!("`{}` is not supported", req.method))
            }
            Ok(Err(e)) => Response::new_err(id, ErrorCode::RequestFailed as i32, e),
            Err(_) => Response::new_err(id, ErrorCode::InternalError as i32, "internal error".into()),
        }
    }

    fn request(&mut self, method: &str, params: Value) -> Answer {
        fn p<T: serde::de::DeserializeOwned>(v: Value) -> Result<T, String> {
            serde_json::from_value(v).map_err(|e| format!("bad parameters: {e}"))
        }
        let json = |v: Result<Value, serde_json::Error>| v.map_err(|e| e.to_string());
        match method {
            "textDocument/hover" => json(serde_json::to_value(self.hover(p(params)?))),
            "textDocument/definition" => json(serde_json::to_value(self.definition(p(params)?))),
            "textDocument/references" => json(serde_json::to_value(self.references(p(params)?))),
            "textDocument/completion" => json(serde_json::to_value(self.completion(p(params)?))),
            "textDocument/documentSymbol" => json(serde_json::to_value(self.symbols(p(params)?))),
            "textDocument/formatting" => json(serde_json::to_value(self.formatting(p(params)?))),
            "textDocument/rename" => json(serde_json::to_value(self.rename(p(params)?)?)),
            _ => Err("method".into()),
        }
    }

    fn notify(&mut self, n: Notification) -> Vec<Notification> {
        match n.method.as_str() {
            "textDocument/didOpen" => {
                let Ok(p) = serde_json::from_value::<lt::DidOpenTextDocumentParams>(n.params) else { return vec![] };
                self.update(p.text_document.uri, p.text_document.text, Some(p.text_document.version))
            }
            "textDocument/didChange" => {
                let Ok(p) = serde_json::from_value::<lt::DidChangeTextDocumentParams>(n.params) else { return vec![] };
                // Full sync: the last change holds the whole text.
                match p.content_changes.into_iter().last() {
                    Some(c) => self.update(p.text_document.uri, c.text, Some(p.text_document.version)),
                    None => vec![],
                }
            }
            "textDocument/didClose" => {
                let Ok(p) = serde_json::from_value::<lt::DidCloseTextDocumentParams>(n.params) else { return vec![] };
                self.docs.remove(p.text_document.uri.as_str());
                vec![publish(&p.text_document.uri, Vec::new(), None)]
            }
            _ => vec![],
        }
    }

    /// Re-reads a document and returns its diagnostics.
    fn update(&mut self, uri: lt::Uri, text: String, version: Option<i32>) -> Vec<Notification> {
        let path = uri_to_path(&uri);
        let name = path.as_ref().map_or_else(|| uri.as_str().to_string(), |p| p.display().to_string());
        // A document with no file behind it imports nothing: with no folder, the loader
        // refuses every import with a diagnostic (never the server's working folder).
        let base = path.as_ref().and_then(|p| p.parent()).map_or_else(no_folder, Path::to_path_buf);
        let (program, mut diags) = analyse(&name, &text, &base);
        if path.is_none() {
            not_a_file(&uri, &text, &base, &mut diags);
        }
        let lines = Lines::new(&text);
        let previous = self.docs.remove(uri.as_str()).and_then(|d| d.good);
        let good = if program.modules.is_empty() {
            previous.map(|g| Good { current: false, ..g })
        } else {
            let m = &program.modules[0].ast;
            let (defs, occs) = (analysis::defs(m), analysis::occurrences(m));
            Some(Good { text: text.clone(), lines: lines.clone(), program, defs, occs, current: true })
        };
        let lsp_diags = diags.iter().map(|d| to_lsp_diagnostic(d, &text, &lines)).collect();
        self.docs.insert(uri.as_str().to_string(), Doc { text, lines, good });
        vec![publish(&uri, lsp_diags, version)]
    }

    fn doc(&self, uri: &lt::Uri) -> Option<&Doc> {
        self.docs.get(uri.as_str())
    }

    /// What the name at a position refers to: (name, kind, alias). From the tree when it is
    /// current, else from the word under the cursor.
    fn target(&self, doc: &Doc, pos: lt::Position) -> Option<(String, Kind, Option<String>)> {
        let offset = doc.lines.offset(&doc.text, pos)?;
        if let Some(g) = doc.good.as_ref().filter(|g| g.current) {
            if let Some(o) = analysis::occurrence_at(&g.occs, offset) {
                return Some((o.name.clone(), o.kind, o.module.clone()));
            }
            // A definition's name that is not an occurrence (a preset, a test).
            let d =
                g.defs.iter().find(|d| (d.name_span.start as usize..=d.name_span.end as usize).contains(&offset))?;
            return Some((d.name.clone(), d.kind, None));
        }
        let (word, _, alias, call) = analysis::word_at(&doc.text, offset)?;
        let kind = if call && crate::check::ops::op(&word).is_some() {
            Kind::Op
        } else if call {
            Kind::Func
        } else if word.starts_with(|c: char| c.is_ascii_uppercase()) {
            Kind::Rule
        } else {
            Kind::Value
        };
        Some((word, kind, alias))
    }

    /// The definition of (name, kind, alias): the module index in the program and the def.
    fn resolve(&self, g: &Good, name: &str, kind: Kind, alias: Option<&str>) -> Option<(usize, Def)> {
        let module = match alias {
            None => 0,
            Some(a) => g.program.modules[0].imports.iter().find(|(n, _)| n == a)?.1,
        };
        let unit = g.program.modules.get(module)?;
        let defs = if module == 0 { g.defs.clone() } else { analysis::defs(&unit.ast) };
        let want = |d: &Def| match kind {
            Kind::Op => false,
            // `foo` may be a function called without its module (resolution is the
            // checker's business; here any definition of the name will do).
            k => d.kind == k && d.name == name,
        };
        defs.into_iter().find(want).map(|d| (module, d))
    }

    fn module_text<'a>(&self, g: &'a Good, module: usize) -> &'a str {
        if module == 0 {
            &g.text
        } else {
            &g.program.sources.file(g.program.modules[module].file).text
        }
    }

    fn hover(&self, p: lt::HoverParams) -> Option<lt::Hover> {
        let pp = p.text_document_position_params;
        let doc = self.doc(&pp.text_document.uri)?;
        let (name, kind, alias) = self.target(doc, pp.position)?;
        let text = match (kind, doc.good.as_ref()) {
            (Kind::Op, _) => analysis::builtin_hover(&name, true)?,
            (_, Some(g)) => match self.resolve(g, &name, kind, alias.as_deref()) {
                Some((m, def)) => analysis::def_hover(&g.program.modules[m].ast, self.module_text(g, m), &def),
                None => analysis::builtin_hover(&name, kind == Kind::Func)?,
            },
            (_, None) => analysis::builtin_hover(&name, kind == Kind::Func)?,
        };
        Some(lt::Hover {
            contents: lt::HoverContents::Markup(lt::MarkupContent { kind: lt::MarkupKind::Markdown, value: text }),
            range: None,
        })
    }

    fn location(&self, doc_uri: &lt::Uri, g: &Good, module: usize, span: crate::span::Span) -> Option<lt::Location> {
        if module == 0 {
            return Some(lt::Location { uri: doc_uri.clone(), range: g.lines.range(&g.text, span) });
        }
        let file = g.program.sources.file(g.program.modules[module].file);
        let text: &str = &file.text;
        let uri = path_to_uri(file.path.as_deref()?)?;
        Some(lt::Location { uri, range: Lines::new(text).range(text, span) })
    }

    fn definition(&self, p: lt::GotoDefinitionParams) -> Option<lt::GotoDefinitionResponse> {
        let pp = p.text_document_position_params;
        let doc = self.doc(&pp.text_document.uri)?;
        let (name, kind, alias) = self.target(doc, pp.position)?;
        let g = doc.good.as_ref()?;
        let (m, def) = self.resolve(g, &name, kind, alias.as_deref())?;
        self.location(&pp.text_document.uri, g, m, def.name_span).map(lt::GotoDefinitionResponse::Scalar)
    }

    /// Every place where what the name at `pos` of `doc` refers to is written: in the file
    /// that defines it (unqualified) and in every file that imports that one (qualified with
    /// the import's alias), across this document's program and every other open document's.
    /// An open file's places come from its document, not from the disk, so unsaved edits
    /// are what the ranges index. `None` when the name is an operation or is not a name.
    fn uses(&self, doc_uri: &lt::Uri, doc: &Doc, pos: lt::Position) -> Option<Uses> {
        let g = doc.good.as_ref().filter(|g| g.current)?;
        let (name, kind, alias) = self.target(doc, pos)?;
        if kind == Kind::Op {
            return None;
        }
        let Some((home, _)) = self.resolve(g, &name, kind, alias.as_deref()) else {
            if alias.is_some() {
                return None;
            }
            // A name with no definition (a rule used as a terminal): its uses here.
            let places = g
                .occs
                .iter()
                .filter(|o| o.name == name && o.kind == kind && o.module.is_none())
                .map(|o| Place {
                    uri: doc_uri.clone(),
                    range: g.lines.range(&g.text, o.span),
                    is_def: o.is_def,
                    at: None,
                })
                .collect();
            return Some(Uses { name, kind, places, home: None, taken: Default::default() });
        };
        let home_key = module_key(doc_uri, g, home);
        let open: Vec<PathBuf> = self.docs.keys().filter_map(|u| u.parse().ok()).filter_map(|u| doc_key(&u)).collect();
        let mut places: Vec<Place> = Vec::new();
        let mut taken = std::collections::HashSet::new();
        let others = self.docs.iter().filter(|(u, _)| u.as_str() != doc_uri.as_str());
        for (uri, d) in
            std::iter::once((doc_uri.clone(), doc)).chain(others.filter_map(|(u, d)| Some((u.parse().ok()?, d))))
        {
            let Some(pg) = d.good.as_ref().filter(|g| g.current) else { continue };
            let target = if uri.as_str() == doc_uri.as_str() {
                home
            } else {
                let Some(key) = &home_key else { continue };
                match (0..pg.program.modules.len()).find(|&k| module_key(&uri, pg, k).as_ref() == Some(key)) {
                    Some(k) => k,
                    None => continue,
                }
            };
            for (k, unit) in pg.program.modules.iter().enumerate() {
                let key = module_key(&uri, pg, k);
                if k > 0 && key.as_ref().is_some_and(|p| open.contains(p)) {
                    continue; // its own document answers for it
                }
                let aliases: Vec<&str> =
                    unit.imports.iter().filter(|(_, i)| *i == target).map(|(a, _)| a.as_str()).collect();
                if k != target && aliases.is_empty() {
                    continue;
                }
                let occs_k = if k == 0 { pg.occs.clone() } else { analysis::occurrences(&unit.ast) };
                let hits = occs_k.iter().filter(|o| {
                    o.name == name
                        && o.kind == kind
                        && match &o.module {
                            None => k == target,
                            Some(a) => aliases.contains(&a.as_str()),
                        }
                });
                for o in hits {
                    let Some(loc) = self.location(&uri, pg, k, o.span) else { continue };
                    if !places.iter().any(|p| p.uri.as_str() == loc.uri.as_str() && p.range == loc.range) {
                        let captured = Captured { params: analysis::item_params(&unit.ast, o.item), occ: o.clone() };
                        places.push(Place { uri: loc.uri, range: loc.range, is_def: o.is_def, at: Some(captured) });
                    }
                }
                if k == target {
                    // What the new spelling could merge with: uses of a name of this kind
                    // (for a rule, a terminal's) in the module that defines it.
                    taken
                        .extend(occs_k.iter().filter(|o| o.kind == kind && o.module.is_none()).map(|o| o.name.clone()));
                }
            }
        }
        let defs = if home == 0 { g.defs.clone() } else { analysis::defs(&g.program.modules[home].ast) };
        Some(Uses { name, kind, places, home: Some(defs), taken })
    }

    fn references(&self, p: lt::ReferenceParams) -> Option<Vec<lt::Location>> {
        let pp = p.text_document_position;
        let doc = self.doc(&pp.text_document.uri)?;
        let uses = self.uses(&pp.text_document.uri, doc, pp.position)?;
        Some(
            uses.places
                .into_iter()
                .filter(|o| p.context.include_declaration || !o.is_def)
                .map(|o| lt::Location { uri: o.uri, range: o.range })
                .collect(),
        )
    }

    // lsp-types keys WorkspaceEdit's changes by Uri, which clippy sees as mutable.
    #[allow(clippy::mutable_key_type)]
    fn rename(&self, p: lt::RenameParams) -> Result<Option<lt::WorkspaceEdit>, String> {
        let pp = p.text_document_position;
        let Some(doc) = self.doc(&pp.text_document.uri) else { return Ok(None) };
        let Some(uses) = self.uses(&pp.text_document.uri, doc, pp.position) else { return Ok(None) };
        if !matches!(uses.kind, Kind::Rule | Kind::Value | Kind::Func) {
            return Err("only a rule, attr, const or function can be renamed".into());
        }
        let Some(home_defs) = uses.home else { return Err(format!("`{}` is not defined in any file", uses.name)) };
        if !analysis::valid_name(&p.new_name) {
            return Err(format!("`{}` is not a name fnt accepts", p.new_name));
        }
        if home_defs.iter().any(|d| d.name == p.new_name && d.kind == uses.kind) {
            return Err(format!("`{}` is already defined", p.new_name));
        }
        // Renaming must not change what any place means: refused when the new name is
        // already used as a rule (a terminal), or would be captured at a use.
        if uses.kind == Kind::Rule && uses.taken.contains(&p.new_name) && p.new_name != uses.name {
            return Err(format!("`{}` is already used in the file; renaming would merge the two", p.new_name));
        }
        for at in uses.places.iter().filter_map(|p| p.at.as_ref()) {
            if let Some(why) = analysis::capture(&at.params, uses.kind, &at.occ, &p.new_name) {
                return Err(format!(
                    "renaming `{}` to `{}` would change what the model means: {why}",
                    uses.name, p.new_name
                ));
            }
        }
        let mut changes: HashMap<lt::Uri, Vec<lt::TextEdit>> = HashMap::new();
        for place in uses.places {
            changes
                .entry(place.uri)
                .or_default()
                .push(lt::TextEdit { range: place.range, new_text: p.new_name.clone() });
        }
        Ok(Some(lt::WorkspaceEdit { changes: Some(changes), ..Default::default() }))
    }

    fn symbols(&self, p: lt::DocumentSymbolParams) -> Option<lt::DocumentSymbolResponse> {
        let doc = self.doc(&p.text_document.uri)?;
        let g = doc.good.as_ref()?;
        let m = &g.program.modules[0].ast;
        #[allow(deprecated)] // `deprecated` is a required field of the struct
        let syms = g
            .defs
            .iter()
            .map(|d| {
                let kind = match d.kind {
                    Kind::Rule | Kind::Func => lt::SymbolKind::FUNCTION,
                    Kind::Value if d.is_attr => lt::SymbolKind::PROPERTY,
                    Kind::Value => lt::SymbolKind::CONSTANT,
                    Kind::Preset => lt::SymbolKind::STRUCT,
                    Kind::Test => lt::SymbolKind::METHOD,
                    Kind::Import | Kind::Op => lt::SymbolKind::MODULE,
                };
                let item = m.items[d.item].span();
                lt::DocumentSymbol {
                    name: d.name.clone(),
                    detail: None,
                    kind,
                    tags: None,
                    deprecated: None,
                    range: g.lines.range(&g.text, item),
                    selection_range: g.lines.range(&g.text, d.name_span),
                    children: None,
                }
            })
            .collect();
        Some(lt::DocumentSymbolResponse::Nested(syms))
    }

    fn formatting(&self, p: lt::DocumentFormattingParams) -> Option<Vec<lt::TextEdit>> {
        let doc = self.doc(&p.text_document.uri)?;
        let out = crate::fmt::format_text(&doc.text).ok()?;
        if out == doc.text {
            return Some(Vec::new());
        }
        let end = doc.lines.position(&doc.text, doc.text.len());
        Some(vec![lt::TextEdit { range: lt::Range { start: lt::Position::new(0, 0), end }, new_text: out }])
    }

    fn completion(&self, p: lt::CompletionParams) -> Option<lt::CompletionResponse> {
        let pp = p.text_document_position;
        let doc = self.doc(&pp.text_document.uri)?;
        let offset = doc.lines.offset(&doc.text, pp.position)?;
        let mut items = Vec::new();
        let item = |label: &str, kind: lt::CompletionItemKind, detail: Option<String>| lt::CompletionItem {
            label: label.to_string(),
            kind: Some(kind),
            detail,
            ..Default::default()
        };
        match analysis::context(&doc.text, offset) {
            Context::Nothing => {}
            Context::Selectors(sel) => {
                for s in sel {
                    let mut it = item(s, lt::CompletionItemKind::ENUM_MEMBER, Some("selector".into()));
                    it.insert_text = Some(format!("{s}: "));
                    items.push(it);
                }
            }
            Context::Choices { values, string, quoted } => {
                for v in values {
                    let mut it = item(v, lt::CompletionItemKind::ENUM_MEMBER, None);
                    if string && !quoted {
                        it.insert_text = Some(format!("\"{v}\""));
                    }
                    items.push(it);
                }
            }
            Context::Qualified(alias) => {
                if let Some(g) = &doc.good {
                    if let Some((_, m)) = g.program.modules[0].imports.iter().find(|(n, _)| *n == alias) {
                        for d in analysis::defs(&g.program.modules[*m].ast) {
                            if matches!(d.kind, Kind::Rule | Kind::Value | Kind::Func) {
                                items.push(item(&d.name, def_completion_kind(&d), None));
                            }
                        }
                    }
                }
            }
            Context::General => {
                for sig in crate::check::ops::OPS {
                    let mut it = item(sig.name, lt::CompletionItemKind::FUNCTION, Some(sig.summary.to_string()));
                    it.insert_text = Some(snippet(sig.summary));
                    it.insert_text_format = Some(lt::InsertTextFormat::SNIPPET);
                    it.documentation = analysis::op_doc(sig.name).map(|d| lt::Documentation::String(d.to_string()));
                    items.push(it);
                }
                for (name, ..) in crate::check::ops::FUNCTIONS {
                    items.push(item(name, lt::CompletionItemKind::FUNCTION, Some("built-in function".into())));
                }
                match &doc.good {
                    Some(g) => {
                        for d in &g.defs {
                            if matches!(d.kind, Kind::Rule | Kind::Value | Kind::Func | Kind::Import) {
                                items.push(item(&d.name, def_completion_kind(d), None));
                            }
                        }
                    }
                    None => {
                        for (name, kind) in analysis::scan_defs(&doc.text) {
                            let k = match kind {
                                Kind::Rule => lt::CompletionItemKind::CLASS,
                                Kind::Func => lt::CompletionItemKind::FUNCTION,
                                _ => lt::CompletionItemKind::VARIABLE,
                            };
                            items.push(item(&name, k, None));
                        }
                    }
                }
                for k in ["NIL", "case", "else"] {
                    items.push(item(k, lt::CompletionItemKind::KEYWORD, None));
                }
            }
        }
        Some(lt::CompletionResponse::Array(items))
    }
}

fn def_completion_kind(d: &Def) -> lt::CompletionItemKind {
    match d.kind {
        Kind::Rule => lt::CompletionItemKind::CLASS,
        Kind::Func => lt::CompletionItemKind::FUNCTION,
        Kind::Value if d.is_attr => lt::CompletionItemKind::PROPERTY,
        Kind::Value => lt::CompletionItemKind::CONSTANT,
        _ => lt::CompletionItemKind::MODULE,
    }
}

/// `extrude(h)` → `extrude(${1:h})`; `split(x | y | z | angle) { … }` → `split(${1:x}) { $0 }`.
fn snippet(summary: &str) -> String {
    let first = summary.split(" | subtract").next().unwrap_or(summary);
    let Some(open) = first.find('(') else { return first.to_string() };
    let close = first.rfind(')').unwrap_or(first.len());
    let name = &first[..open];
    let inner = &first[open + 1..close];
    let params: Vec<String> = inner
        .split(',')
        .map(|p| p.trim().trim_start_matches('[').trim_end_matches(']').trim())
        .filter(|p| !p.is_empty() && *p != "…" && !p.starts_with('['))
        .map(|p| p.split(" | ").next().unwrap_or(p).to_string())
        .collect();
    let args: Vec<String> =
        params.iter().enumerate().map(|(i, p)| format!("${{{}:{}}}", i + 1, p.replace('}', "\\}"))).collect();
    let block = if first.contains('{') { " { $0 }" } else { "" };
    format!("{name}({}){block}", args.join(", "))
}

/// Loads, checks and compiles a document's text the way `fnt check` does its file.
fn analyse(name: &str, text: &str, base: &Path) -> (Program, Vec<Diagnostic>) {
    let (program, mut diags) = syntax::load_str(name, text, base);
    if !diags.iter().any(Diagnostic::is_error) {
        diags.extend(crate::check::check(&program));
    }
    if !diags.iter().any(Diagnostic::is_error) {
        if let Err(errs) = crate::eval::compile(&program) {
            diags.extend(errs);
        }
    }
    (program, diags)
}

fn publish(uri: &lt::Uri, diagnostics: Vec<lt::Diagnostic>, version: Option<i32>) -> Notification {
    let params = lt::PublishDiagnosticsParams { uri: uri.clone(), diagnostics, version };
    Notification::new("textDocument/publishDiagnostics".into(), serde_json::to_value(params).unwrap_or(Value::Null))
}

fn to_lsp_diagnostic(d: &Diagnostic, text: &str, lines: &Lines) -> lt::Diagnostic {
    // Problems in an imported file are shown at the top of the document, naming the file.
    let (range, elsewhere) = match d.span {
        Some(s) if s.file == 0 => (lines.range(text, s), false),
        Some(_) => (lt::Range::default(), true),
        None => (lt::Range::default(), false),
    };
    let mut message = d.message.clone();
    if elsewhere {
        message = format!("in an imported file: {message}");
    }
    if let Some(l) = &d.label {
        if !l.is_empty() && !elsewhere {
            message.push_str(&format!(" ({l})"));
        }
    }
    if let Some(h) = &d.help {
        message.push_str(&format!("\nhelp: {h}"));
    }
    lt::Diagnostic {
        range,
        severity: Some(match d.severity {
            Severity::Error => lt::DiagnosticSeverity::ERROR,
            Severity::Warning => lt::DiagnosticSeverity::WARNING,
        }),
        code: Some(lt::NumberOrString::String(d.code.to_string())),
        source: Some("fnt".into()),
        message,
        ..Default::default()
    }
}

/// Line starts of a text, for LSP positions (UTF-16 columns) ↔ byte offsets.
#[derive(Clone)]
struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    fn new(text: &str) -> Lines {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Lines { starts }
    }

    /// The byte offset of a position; `None` past the end of the text.
    fn offset(&self, text: &str, pos: lt::Position) -> Option<usize> {
        let start = *self.starts.get(pos.line as usize)?;
        let end = self.starts.get(pos.line as usize + 1).map_or(text.len(), |&e| e - 1);
        let line = &text[start..end];
        let mut units = 0u32;
        for (i, c) in line.char_indices() {
            if units >= pos.character {
                return Some(start + i);
            }
            units += c.len_utf16() as u32;
        }
        (units >= pos.character).then_some(end)
    }

    fn position(&self, text: &str, offset: usize) -> lt::Position {
        let offset = offset.min(text.len());
        let line = self.starts.partition_point(|&s| s <= offset) - 1;
        let start = self.starts[line];
        let col: usize = text.get(start..offset).map_or(0, |s| s.chars().map(char::len_utf16).sum());
        lt::Position::new(line as u32, col as u32)
    }

    fn range(&self, text: &str, span: crate::span::Span) -> lt::Range {
        lt::Range { start: self.position(text, span.start as usize), end: self.position(text, span.end as usize) }
    }
}

/// Where a name is written.
struct Place {
    uri: lt::Uri,
    range: lt::Range,
    is_def: bool,
    /// What is in scope there, for a rename's check.
    at: Option<Captured>,
}

/// A use with the parameters of the item it is written in.
struct Captured {
    params: Vec<String>,
    occ: Occ,
}

/// What [`Server::uses`] found.
struct Uses {
    name: String,
    kind: Kind,
    places: Vec<Place>,
    /// The definitions of the module that defines the name; `None` when nothing does.
    home: Option<Vec<Def>>,
    /// The names of that kind used unqualified in the module that defines the name.
    taken: std::collections::HashSet<String>,
}

/// The file behind a document, as one spelling of its path (symlinks and `..` resolved
/// where the file exists), so that a file is recognised whichever program loaded it.
fn doc_key(uri: &lt::Uri) -> Option<PathBuf> {
    let p = uri_to_path(uri)?;
    Some(std::fs::canonicalize(&p).unwrap_or(p))
}

/// The file of module `k` of the program of the document at `uri`.
fn module_key(uri: &lt::Uri, g: &Good, k: usize) -> Option<PathBuf> {
    if k == 0 {
        return doc_key(uri);
    }
    let p = g.program.sources.file(g.program.modules.get(k)?.file).path.clone()?;
    Some(std::fs::canonicalize(&p).unwrap_or(p))
}

/// Says of each import of a document that is not a file why it was not read, in place of
/// the loader's words (which name the folder that cannot exist).
fn not_a_file(uri: &lt::Uri, text: &str, no_folder: &Path, diags: &mut [Diagnostic]) {
    let marker = no_folder.display().to_string();
    for d in diags.iter_mut().filter(|d| d.message.contains(&marker)) {
        let Some(span) = d.span else { continue };
        let shown = text.get(span.start as usize..span.end as usize).unwrap_or("").trim_matches('"');
        *d = Diagnostic::error(
            crate::lang::codes::Code::Import,
            span,
            format!("`{}` is not a file, so there is no folder to import `{shown}` from", uri.as_str()),
        )
        .with_help("save the document as a file; its imports are read from that file's folder");
    }
}

/// A folder that cannot exist: a child of the running program's own file (or, failing
/// that, of a device), so that no read policy can be made for it and the loader refuses
/// every import of a document that is not a file.
fn no_folder() -> PathBuf {
    std::env::current_exe().unwrap_or_else(|_| PathBuf::from("/dev/null")).join("no-folder")
}

/// A `file://` URI's path, percent-decoded; `None` unless it is an absolute path in UTF-8
/// (`http://…`, `file:`, `file://%ff%fe/x.fnt` and `file://relative/x` are not files).
fn uri_to_path(uri: &lt::Uri) -> Option<PathBuf> {
    let rest = uri.as_str().strip_prefix("file://")?;
    let rest = rest.strip_prefix("localhost").unwrap_or(rest);
    let b = rest.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            if let Some(v) = rest.get(i + 1..i + 3).and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8(out).ok().map(PathBuf::from).filter(|p| p.is_absolute())
}

fn path_to_uri(path: &Path) -> Option<lt::Uri> {
    let mut s = String::from("file://");
    for &c in path.to_str()?.as_bytes() {
        if c.is_ascii_alphanumeric() || b"/-._~".contains(&c) {
            s.push(c as char);
        } else {
            s.push_str(&format!("%{c:02X}"));
        }
    }
    s.parse().ok()
}
