//! The message loop: the protocol's lifecycle, document synchronisation,
//! debouncing, and each request turned into a call to [`crate::features`].
//!
//! One thread handles messages in order, so an edit is never reordered with
//! a request. An edit that comes alone is analysed as soon as no other
//! message is waiting; edits closer together than [`DEFAULT_DEBOUNCE`] are a
//! burst, analysed once the client has been quiet that long. A request
//! that comes meanwhile is answered after analysing, so always for the
//! latest version. Lifecycle: before
//! `initialize`, requests get `ServerNotInitialized`; after `shutdown`,
//! `InvalidRequest`; `exit` ends the loop (status 0 after a shutdown, 1
//! otherwise). No message can end it otherwise: handlers return errors as
//! responses, and a panic in one (a bug) is caught and answered as an
//! internal error.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use lsp_server::{Connection, ErrorCode, Message, Notification, Request, RequestId, Response};
use lsp_types::notification::{
    DidChangeTextDocument, DidCloseTextDocument, DidOpenTextDocument, DidSaveTextDocument, Notification as _,
    PublishDiagnostics,
};
use lsp_types::request::{
    Completion, DocumentSymbolRequest, Formatting, GotoDefinition, HoverRequest, References, Rename,
    Request as _, WorkspaceSymbolRequest,
};
use lsp_types::*;
use serde_json::Value;

use dexter_compiler::source::FileId;

use crate::analysis::{Analysis, Snapshot};
use crate::features::{self, CompletionKind};
use crate::index::DeclKind;
use crate::overlay::Overlay;
use crate::uri;

/// How long the client must be quiet after an edit before analysis runs.
pub const DEFAULT_DEBOUNCE: Duration = Duration::from_millis(20);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Uninitialized,
    Running,
    ShutDown,
}

/// The server's state; [`Server::serve`] runs it on a connection.
pub struct Server {
    phase: Phase,
    pub overlay: Overlay,
    pub analysis: Analysis,
    /// When the last unanalysed edit of a burst came in.
    dirty_since: Option<Instant>,
    /// An unanalysed edit that came alone: analysed as soon as no other
    /// message is waiting.
    urgent: bool,
    /// When the last edit came in, to tell a burst from a lone edit.
    last_edit: Option<Instant>,
    pub debounce: Duration,
    sender: Sender,
}

/// Where the server's messages go: the connection, or a test's list.
pub type Sender = Box<dyn Fn(Message)>;

/// Serves on stdin/stdout until `exit`; the process's exit status.
pub fn run_stdio() -> u8 {
    let (connection, writer) = crate::transport::stdio();
    let status = Server::serve(&connection, DEFAULT_DEBOUNCE);
    drop(connection);
    let _ = writer.join();
    status
}

impl Server {
    pub fn new(sender: Sender, debounce: Duration) -> Self {
        Server {
            phase: Phase::Uninitialized,
            overlay: Overlay::new(None),
            analysis: Analysis::default(),
            dirty_since: None,
            urgent: false,
            last_edit: None,
            debounce,
            sender,
        }
    }

    /// Runs the loop on a connection; returns the exit status.
    pub fn serve(connection: &Connection, debounce: Duration) -> u8 {
        let out = connection.sender.clone();
        let mut server = Server::new(
            Box::new(move |message| {
                let _ = out.send(message);
            }),
            debounce,
        );
        loop {
            let message = match server.dirty_since {
                Some(since) => match connection.receiver.recv_deadline(since + server.debounce) {
                    Ok(message) => message,
                    Err(error) if error.is_timeout() => {
                        server.refresh();
                        continue;
                    }
                    Err(_) => return 1,
                },
                None => match connection.receiver.recv() {
                    Ok(message) => message,
                    Err(_) => return 1,
                },
            };
            if let Some(status) = server.handle(message) {
                return status;
            }
            // Messages already waiting (more edits, say) are handled first.
            if server.urgent && connection.receiver.is_empty() {
                server.refresh();
            }
        }
    }

    fn send(&self, message: Message) {
        (self.sender)(message);
    }

    fn reply(&self, id: RequestId, result: Result<Value, (ErrorCode, String)>) {
        let response = match result {
            Ok(value) => Response::new_ok(id, value),
            Err((code, message)) => Response::new_err(id, code as i32, message),
        };
        self.send(response.into());
    }

    /// Handles one message; `Some(status)` when the server must stop.
    pub fn handle(&mut self, message: Message) -> Option<u8> {
        match message {
            Message::Request(request) => {
                let id = request.id.clone();
                let result = match catch_unwind(AssertUnwindSafe(|| self.request(request))) {
                    Ok(result) => result,
                    Err(_) => {
                        Err((ErrorCode::InternalError, "internal error (a bug in dexter's server)".into()))
                    }
                };
                self.reply(id, result);
                None
            }
            Message::Notification(notification) => {
                if notification.method == "exit" {
                    return Some(if self.phase == Phase::ShutDown { 0 } else { 1 });
                }
                let _ = catch_unwind(AssertUnwindSafe(|| self.notification(notification)));
                None
            }
            // We send no requests, so a response answers nothing of ours.
            Message::Response(_) => None,
        }
    }

    fn request(&mut self, request: Request) -> Result<Value, (ErrorCode, String)> {
        match (self.phase, request.method.as_str()) {
            (Phase::Uninitialized, "initialize") => {
                let params: InitializeParams = parse(request.params)?;
                self.initialize(&params);
                Ok(serde_json::to_value(initialize_result()).unwrap_or(Value::Null))
            }
            (Phase::Uninitialized, _) => {
                Err((ErrorCode::ServerNotInitialized, "the server is not initialized yet".into()))
            }
            (Phase::ShutDown, _) => Err((ErrorCode::InvalidRequest, "the server is shut down".into())),
            (Phase::Running, "initialize") => {
                Err((ErrorCode::InvalidRequest, "the server is already initialized".into()))
            }
            (Phase::Running, "shutdown") => {
                self.phase = Phase::ShutDown;
                Ok(Value::Null)
            }
            (Phase::Running, method) => {
                // A request is answered for the latest edits.
                if self.dirty_since.is_some() || self.urgent {
                    self.refresh();
                }
                self.running_request(method, request.params)
            }
        }
    }

    fn initialize(&mut self, params: &InitializeParams) {
        #[allow(deprecated)] // `root_uri` is what older clients send
        let root = params
            .workspace_folders
            .as_ref()
            .and_then(|folders| folders.first())
            .map(|folder| folder.uri.clone())
            .or_else(|| params.root_uri.clone())
            .and_then(|uri| uri::to_path(&uri));
        self.overlay = Overlay::new(root);
        if let Some(ms) =
            params.initialization_options.as_ref().and_then(|o| o.get("debounceMs")).and_then(Value::as_u64)
        {
            self.debounce = Duration::from_millis(ms.min(10_000));
        }
        self.analysis.scan_folder(&self.overlay);
        self.phase = Phase::Running;
    }

    fn notification(&mut self, notification: Notification) {
        if self.phase != Phase::Running {
            return;
        }
        match notification.method.as_str() {
            DidOpenTextDocument::METHOD => {
                let Ok(params) = parse::<DidOpenTextDocumentParams>(notification.params) else { return };
                let Some(path) = uri::to_path(&params.text_document.uri) else { return };
                self.overlay.open(path, params.text_document.version, params.text_document.text);
                self.refresh();
            }
            DidChangeTextDocument::METHOD => {
                let Ok(params) = parse::<DidChangeTextDocumentParams>(notification.params) else { return };
                let Some(path) = uri::to_path(&params.text_document.uri) else { return };
                let Some(document) = self.overlay.get_mut(&path) else { return };
                for change in params.content_changes {
                    match change.range {
                        Some(range) => {
                            let start = document.lines.offset(&document.text, range.start);
                            let end = document.lines.offset(&document.text, range.end).max(start);
                            document.text.replace_range(start..end, &change.text);
                        }
                        None => document.text = change.text,
                    }
                    document.lines = crate::position::LineIndex::new(&document.text);
                }
                document.version = params.text_document.version;
                self.edited();
            }
            DidSaveTextDocument::METHOD => {
                // A save may have created files others import.
                self.analysis.scan_folder(&self.overlay);
                self.edited();
            }
            DidCloseTextDocument::METHOD => {
                let Ok(params) = parse::<DidCloseTextDocumentParams>(notification.params) else { return };
                let Some(path) = uri::to_path(&params.text_document.uri) else { return };
                self.overlay.close(&path);
                self.refresh();
            }
            _ => {}
        }
    }

    /// An edit came in: a lone one is analysed at once (when no message is
    /// waiting), one of a burst once the burst is over.
    fn edited(&mut self) {
        let now = Instant::now();
        let in_burst = self.last_edit.is_some_and(|last| now - last < self.debounce);
        self.last_edit = Some(now);
        if in_burst || self.dirty_since.is_some() {
            self.dirty_since = Some(now);
            self.urgent = false;
        } else {
            self.urgent = true;
        }
    }

    /// Analyses now and publishes what changed.
    pub fn refresh(&mut self) {
        self.dirty_since = None;
        self.urgent = false;
        for (path, diagnostics) in self.analysis.refresh(&self.overlay) {
            let Some(uri) = uri::from_path(&path) else { continue };
            let version = self.overlay.get(&path).map(|d| d.version);
            let params = PublishDiagnosticsParams { uri, diagnostics, version };
            self.send(Notification::new(PublishDiagnostics::METHOD.into(), params).into());
        }
    }

    fn running_request(&mut self, method: &str, params: Value) -> Result<Value, (ErrorCode, String)> {
        let snapshot_missing = || (ErrorCode::InternalError, "no analysis yet".to_string());
        match method {
            HoverRequest::METHOD => self.at_position(
                params,
                |p: &HoverParams| &p.text_document_position_params,
                |snapshot, _, file, offset, _| {
                    Ok(features::hover(snapshot, file, offset).map(|(markdown, span)| Hover {
                        contents: HoverContents::Markup(MarkupContent {
                            kind: MarkupKind::Markdown,
                            value: markdown,
                        }),
                        range: Some(snapshot.range(span)),
                    }))
                },
            ),
            GotoDefinition::METHOD => self.at_position(
                params,
                |p: &GotoDefinitionParams| &p.text_document_position_params,
                |snapshot, overlay, file, offset, _| {
                    let found = features::definition(snapshot, file, offset);
                    Ok(found
                        .and_then(|span| location(snapshot, overlay, span))
                        .map(GotoDefinitionResponse::Scalar))
                },
            ),
            References::METHOD => self.at_position(
                params,
                |p: &ReferenceParams| &p.text_document_position,
                |snapshot, overlay, file, offset, p| {
                    let spans = features::references(snapshot, file, offset, p.context.include_declaration);
                    Ok(spans.into_iter().filter_map(|s| location(snapshot, overlay, s)).collect::<Vec<_>>())
                },
            ),
            Rename::METHOD => self.at_position(
                params,
                |p: &RenameParams| &p.text_document_position,
                |snapshot, overlay, file, offset, p| {
                    let spans = features::rename(snapshot, file, offset, &p.new_name)
                        .map_err(|message| (ErrorCode::RequestFailed, message))?;
                    // `WorkspaceEdit` is keyed by `Uri`, whose parsed form caches
                    // in a `Cell`; the key's text, which hashing uses, never changes.
                    #[allow(clippy::mutable_key_type)]
                    let mut changes: std::collections::HashMap<Uri, Vec<TextEdit>> =
                        std::collections::HashMap::new();
                    for span in spans {
                        if let Some(location) = location(snapshot, overlay, span) {
                            let edit = TextEdit::new(location.range, p.new_name.clone());
                            changes.entry(location.uri).or_default().push(edit);
                        }
                    }
                    Ok(WorkspaceEdit { changes: Some(changes), ..Default::default() })
                },
            ),
            DocumentSymbolRequest::METHOD => {
                let params: DocumentSymbolParams = parse(params)?;
                let overlay = &self.overlay;
                let Some(snapshot) = self.analysis.snapshot.as_mut() else { return Err(snapshot_missing()) };
                let Some(file) =
                    uri::to_path(&params.text_document.uri).and_then(|p| snapshot.file_of(overlay, &p))
                else {
                    return Ok(Value::Null);
                };
                let outline = features::outline(snapshot, file);
                let symbols: Vec<DocumentSymbol> =
                    outline.iter().map(|e| document_symbol(snapshot, e)).collect();
                to_value(DocumentSymbolResponse::Nested(symbols))
            }
            WorkspaceSymbolRequest::METHOD => {
                let params: WorkspaceSymbolParams = parse(params)?;
                let overlay = &self.overlay;
                let Some(snapshot) = self.analysis.snapshot.as_mut() else { return Err(snapshot_missing()) };
                let mut symbols = Vec::new();
                for decl in features::workspace_symbols(snapshot, &params.query) {
                    let Some(location) = location(snapshot, overlay, decl.name_span) else { continue };
                    #[allow(deprecated)] // `deprecated` is a required field of the type
                    symbols.push(SymbolInformation {
                        name: decl.name.clone(),
                        kind: symbol_kind(decl.kind),
                        tags: None,
                        deprecated: None,
                        location,
                        container_name: None,
                    });
                }
                to_value(WorkspaceSymbolResponse::Flat(symbols))
            }
            Completion::METHOD => {
                let params: CompletionParams = parse(params)?;
                let overlay = &self.overlay;
                let position = &params.text_document_position;
                let Some(path) = uri::to_path(&position.text_document.uri) else { return Ok(Value::Null) };
                let Some(document) = overlay.get(&path) else { return Ok(Value::Null) };
                let offset = document.lines.offset(&document.text, position.position);
                let Some(snapshot) = self.analysis.snapshot.as_mut() else { return Err(snapshot_missing()) };
                let Some(file) = snapshot.file_of(overlay, &path) else { return Ok(Value::Null) };
                let items: Vec<CompletionItem> = features::complete(snapshot, file, &document.text, offset)
                    .into_iter()
                    .map(|c| CompletionItem {
                        label: c.label,
                        kind: Some(match c.kind {
                            CompletionKind::Keyword => CompletionItemKind::KEYWORD,
                            CompletionKind::Decl(DeclKind::Task) => CompletionItemKind::FUNCTION,
                            CompletionKind::Decl(DeclKind::Skill) => CompletionItemKind::METHOD,
                            CompletionKind::Decl(_) => CompletionItemKind::CLASS,
                            CompletionKind::Attribute => CompletionItemKind::FIELD,
                            CompletionKind::Value => CompletionItemKind::ENUM_MEMBER,
                        }),
                        detail: c.detail,
                        ..Default::default()
                    })
                    .collect();
                to_value(CompletionResponse::Array(items))
            }
            Formatting::METHOD => {
                let params: DocumentFormattingParams = parse(params)?;
                let Some(path) = uri::to_path(&params.text_document.uri) else { return Ok(Value::Null) };
                let Some(document) = self.overlay.get(&path) else { return Ok(Value::Null) };
                // A file with syntax errors is left as it is (no edits).
                let edits = match features::format(&document.text) {
                    Some(formatted) => {
                        let end = document.lines.position(&document.text, document.text.len());
                        vec![TextEdit::new(Range::new(Position::new(0, 0), end), formatted)]
                    }
                    None => Vec::new(),
                };
                to_value(edits)
            }
            _ => Err((ErrorCode::MethodNotFound, format!("`{method}` is not supported"))),
        }
    }

    /// A request about one position: its parameters parsed, then `answer`
    /// on the snapshot, file and byte offset; `null` for a document that is
    /// not loaded (not a `file:` URI, or not a file the server reads).
    fn at_position<P, R>(
        &mut self,
        params: Value,
        position: fn(&P) -> &TextDocumentPositionParams,
        answer: impl FnOnce(&mut Snapshot, &Overlay, FileId, usize, &P) -> Result<R, (ErrorCode, String)>,
    ) -> Result<Value, (ErrorCode, String)>
    where
        P: serde::de::DeserializeOwned,
        R: serde::Serialize,
    {
        let params: P = parse(params)?;
        let Some((snapshot, file, offset)) = locate(&mut self.analysis, &self.overlay, position(&params))
        else {
            return Ok(Value::Null);
        };
        to_value(answer(snapshot, &self.overlay, file, offset, &params)?)
    }
}

/// The snapshot, file and byte offset of a position in a document.
fn locate<'a>(
    analysis: &'a mut Analysis,
    overlay: &Overlay,
    position: &TextDocumentPositionParams,
) -> Option<(&'a mut Snapshot, FileId, usize)> {
    let path = uri::to_path(&position.text_document.uri)?;
    let snapshot = analysis.snapshot.as_mut()?;
    let file = snapshot.file_of(overlay, &path)?;
    let offset = snapshot.offset(file, position.position);
    Some((snapshot, file, offset))
}

fn location(
    snapshot: &mut Snapshot,
    overlay: &Overlay,
    span: dexter_compiler::source::Span,
) -> Option<Location> {
    let uri = snapshot.uri(overlay, span.file)?;
    Some(Location::new(uri, snapshot.range(span)))
}

fn document_symbol(snapshot: &mut Snapshot, entry: &features::OutlineEntry) -> DocumentSymbol {
    let children: Vec<DocumentSymbol> = entry.children.iter().map(|c| document_symbol(snapshot, c)).collect();
    #[allow(deprecated)] // `deprecated` is a required field of the type
    DocumentSymbol {
        name: entry.name.clone(),
        detail: Some(entry.detail.into()),
        kind: match entry.kind {
            features::OutlineKind::Decl(kind) => symbol_kind(kind),
            features::OutlineKind::Attribute => SymbolKind::FIELD,
            features::OutlineKind::Mission => SymbolKind::MODULE,
            features::OutlineKind::Strategy => SymbolKind::OBJECT,
            features::OutlineKind::Policy => SymbolKind::PROPERTY,
        },
        tags: None,
        deprecated: None,
        range: snapshot.range(entry.span),
        selection_range: snapshot.range(entry.name_span),
        children: (!children.is_empty()).then_some(children),
    }
}

fn symbol_kind(kind: DeclKind) -> SymbolKind {
    match kind {
        DeclKind::World => SymbolKind::NAMESPACE,
        DeclKind::Feature => SymbolKind::STRUCT,
        DeclKind::Skill => SymbolKind::METHOD,
        DeclKind::Robot => SymbolKind::CLASS,
        DeclKind::Task => SymbolKind::FUNCTION,
    }
}

fn parse<T: serde::de::DeserializeOwned>(params: Value) -> Result<T, (ErrorCode, String)> {
    serde_json::from_value(params).map_err(|error| (ErrorCode::InvalidParams, error.to_string()))
}

fn to_value<T: serde::Serialize>(value: T) -> Result<Value, (ErrorCode, String)> {
    serde_json::to_value(value).map_err(|error| (ErrorCode::InternalError, error.to_string()))
}

pub fn initialize_result() -> InitializeResult {
    InitializeResult {
        capabilities: ServerCapabilities {
            position_encoding: Some(PositionEncodingKind::UTF16),
            text_document_sync: Some(TextDocumentSyncCapability::Options(TextDocumentSyncOptions {
                open_close: Some(true),
                change: Some(TextDocumentSyncKind::INCREMENTAL),
                save: Some(TextDocumentSyncSaveOptions::Supported(true)),
                ..Default::default()
            })),
            hover_provider: Some(HoverProviderCapability::Simple(true)),
            definition_provider: Some(OneOf::Left(true)),
            references_provider: Some(OneOf::Left(true)),
            document_symbol_provider: Some(OneOf::Left(true)),
            workspace_symbol_provider: Some(OneOf::Left(true)),
            rename_provider: Some(OneOf::Left(true)),
            document_formatting_provider: Some(OneOf::Left(true)),
            completion_provider: Some(CompletionOptions {
                trigger_characters: Some(vec![".".into(), " ".into()]),
                ..Default::default()
            }),
            ..Default::default()
        },
        server_info: Some(ServerInfo {
            name: "dexterc".into(),
            version: Some(env!("CARGO_PKG_VERSION").into()),
        }),
    }
}
