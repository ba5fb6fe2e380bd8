//! The editor support in `editors/`: the VS Code extension packages its own copy of the
//! TextMate grammar, which `editors/sync-grammar.mjs` writes from `editors/fnt.tmLanguage.json`.

use std::path::Path;

#[test]
fn the_extension_ships_the_grammar() {
    let editors = Path::new(env!("CARGO_MANIFEST_DIR")).join("editors");
    let source = std::fs::read(editors.join("fnt.tmLanguage.json")).unwrap();
    let copy = std::fs::read(editors.join("vscode/syntaxes/fnt.tmLanguage.json")).unwrap();
    assert!(
        source == copy,
        "editors/vscode/syntaxes/fnt.tmLanguage.json differs from editors/fnt.tmLanguage.json: \
         edit the latter, then run `node editors/sync-grammar.mjs`"
    );
    let pkg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(editors.join("vscode/package.json")).unwrap()).unwrap();
    assert_eq!(pkg["contributes"]["grammars"][0]["path"], "./syntaxes/fnt.tmLanguage.json");
    assert_eq!(pkg["scripts"]["vscode:prepublish"], "node ../sync-grammar.mjs");
}
