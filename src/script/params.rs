//! A script's parameters, for `mpmcd SCRIPT --params` and the check of `--set` names.
//!
//! Every `param("NAME", default)` call is found in the compiled script (Rhai's AST,
//! function bodies included, comments and strings excluded). A literal default gives the
//! type and value at once; a default the script computes (`param("dt", dt_default)`)
//! is taken from a run of the script's top-level code with the defaults, which stops at
//! the first `scene(…)`, `packing(…)` or `plot(…)` call, prints nothing and writes
//! nothing.

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rhai::{
    ASTNode, Dynamic, Engine, EvalAltResult, Expr, FnCallExpr, OptimizationLevel, Stmt, AST,
};

use super::{build_engine, errors, Limits, RunOptions, ScriptError, Shared, SharedRef};

/// Token of the `ErrorTerminated` that ends the run of `--params` at the first scene.
pub(crate) const PARAMS_DONE: &str = "mpmcd-params-done";

/// One `param("NAME", default)` call of the script text.
#[derive(Clone, Debug)]
pub(crate) struct ParamCall {
    /// The name, when it is a string literal.
    pub name: Option<String>,
    /// The default, when it is a literal.
    pub literal: Option<Dynamic>,
    /// Line and column (1-based) of the call.
    pub line: usize,
    pub column: usize,
}

/// The script as written, for the walks of this module: compiled without Rhai's
/// optimizer, which drops code it proves unreachable (after a `throw`, under `if
/// false`) and with it `param` calls that a user still reads as parameters.
pub(crate) fn syntax_tree(engine: &mut Engine, text: &str) -> Result<AST, rhai::ParseError> {
    let level = engine.optimization_level();
    engine.set_optimization_level(OptimizationLevel::None);
    let ast = engine.compile(text);
    engine.set_optimization_level(level);
    ast
}

/// The `param(…, …)` calls of `ast` (top level and function bodies), in source order.
pub(crate) fn param_calls(ast: &AST) -> Vec<ParamCall> {
    let mut out = Vec::new();
    let mut visit = |call: &FnCallExpr, pos: rhai::Position| {
        if call.name == "param" && call.args.len() == 2 && !call.is_qualified() {
            let name = match &call.args[0] {
                Expr::StringConstant(s, _) => Some(s.to_string()),
                _ => None,
            };
            out.push(ParamCall {
                name,
                literal: call.args[1].get_literal_value(None),
                line: pos.line().unwrap_or(0),
                column: pos.position().unwrap_or(0),
            });
        }
    };
    ast.walk(&mut |path: &[ASTNode]| {
        // A call is an expression, or a statement of its own (`param("x", 1);`, the
        // last line of a function).
        match path.last() {
            Some(ASTNode::Expr(Expr::FnCall(call, pos))) => visit(call, *pos),
            Some(ASTNode::Stmt(Stmt::FnCall(call, pos))) => visit(call, *pos),
            _ => {}
        }
        true
    });
    out.sort_by_key(|c| (c.line, c.column));
    out
}

/// The names the script declares with a literal name, each once, in source order.
pub(crate) fn declared(ast: &AST) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for c in param_calls(ast) {
        if let Some(n) = c.name {
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    names
}

/// The `//` comment of a line of script text (outside string and character
/// literals), without the slashes and surrounding blanks; empty when there is none.
pub fn line_comment(line: &str) -> &str {
    let b = line.as_bytes();
    let mut i = 0;
    // The quote that opened the literal being skipped, if any.
    let mut quote: Option<u8> = None;
    while i < b.len() {
        let c = b[i];
        match quote {
            Some(q) => {
                if c == b'\\' {
                    i += 1;
                } else if c == q {
                    quote = None;
                }
            }
            None => {
                if c == b'"' || c == b'`' || c == b'\'' {
                    quote = Some(c);
                } else if c == b'/' && b.get(i + 1) == Some(&b'/') {
                    return line[i..].trim_start_matches('/').trim();
                } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
                    // A block comment: skip to its end on this line.
                    match line[i + 2..].find("*/") {
                        Some(end) => i += end + 3,
                        None => return "",
                    }
                    continue;
                }
            }
        }
        i += 1;
    }
    ""
}

/// The type of a parameter's default as `--set` parses it: `integer`, `float`,
/// `bool`, `string` (or Rhai's name of another type, which `param` refuses).
pub fn kind_of(v: &Dynamic) -> String {
    if v.is_int() {
        "integer".into()
    } else if v.is_float() {
        "float".into()
    } else if v.is_bool() {
        "bool".into()
    } else if v.is_string() {
        "string".into()
    } else {
        super::maps::type_of(v)
    }
}

/// A default written as `--set NAME=VALUE` takes it: floats with a decimal point or an
/// exponent (`0.002`, `300.0`, `1e7`), strings in double quotes.
pub fn value_text(v: &Dynamic) -> String {
    if let Ok(x) = v.as_float() {
        return float_text(x);
    }
    if v.is_string() {
        return format!("\"{v}\"");
    }
    v.to_string()
}

fn float_text(v: f64) -> String {
    if v == 0.0 {
        return "0.0".into();
    }
    if (1e-3..1e6).contains(&v.abs()) {
        let s = format!("{v}");
        if s.contains('.') {
            s
        } else {
            format!("{s}.0")
        }
    } else {
        format!("{v:e}")
    }
}

/// One parameter of a script, as `--params` lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    /// Line (1-based) of its first `param` call.
    pub line: usize,
    /// `integer`, `float`, `bool` or `string`, when the default is known.
    pub kind: Option<String>,
    /// The default as `--set` takes it ([`value_text`]; a computed float to 6
    /// significant digits), when known.
    pub default: Option<String>,
    /// The script computes the default (it is not a literal); the value shown is the
    /// one it computes when every parameter has its default.
    pub computed: bool,
    /// The `//` comment on the line of the call.
    pub comment: String,
}

/// The parameters of a script.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamList {
    pub script: PathBuf,
    pub params: Vec<ParamInfo>,
    /// Why the run that evaluates computed defaults ended before the first scene (a
    /// script error, `file:line:column: message`), if it did.
    pub stopped: Option<String>,
}

impl ParamList {
    /// A table: name, type, default, comment, one parameter per line, under a title
    /// line that names the script.
    pub fn render(&self) -> String {
        let file = self.script.display();
        if self.params.is_empty() {
            return format!("{file} has no parameters (no param(\"NAME\", default) call)\n");
        }
        let default_text = |p: &ParamInfo| match (&p.default, p.computed) {
            (Some(d), false) => d.clone(),
            (Some(d), true) => format!("{d} (computed)"),
            (None, _) => "(computed)".to_string(),
        };
        let rows: Vec<[String; 4]> = self
            .params
            .iter()
            .map(|p| {
                [
                    p.name.clone(),
                    p.kind.clone().unwrap_or_else(|| "?".into()),
                    default_text(p),
                    p.comment.clone(),
                ]
            })
            .collect();
        let header = ["NAME", "TYPE", "DEFAULT", "COMMENT"].map(String::from);
        let width = |k: usize| {
            rows.iter()
                .chain(std::iter::once(&header))
                .map(|r| r[k].chars().count())
                .max()
                .unwrap_or(0)
        };
        let w = [width(0), width(1), width(2)];
        let mut out = format!("Parameters of {file} (override with --set NAME=VALUE):\n");
        for r in std::iter::once(&header).chain(rows.iter()) {
            let line = format!(
                "  {:<w0$}  {:<w1$}  {:<w2$}  {}",
                r[0],
                r[1],
                r[2],
                r[3],
                w0 = w[0],
                w1 = w[1],
                w2 = w[2]
            );
            out.push_str(line.trim_end());
            out.push('\n');
        }
        if self.params.iter().any(|p| p.computed) {
            out.push_str(
                "(computed): the script computes the default from other parameters; the \
                 value shown is the one for the defaults\n",
            );
        }
        out
    }
}

/// The parameters of the script at `path` (see the module doc). Nothing is printed or
/// written. A script that does not compile is a [`ScriptError::Script`]; an error of its
/// top-level code before the first scene only leaves computed defaults unknown
/// ([`ParamList::stopped`]).
pub fn list_params(path: &Path, limits: &Limits) -> Result<ParamList, ScriptError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ScriptError::Usage(format!("cannot read script {}: {e}", path.display())))?;
    let opts = RunOptions {
        script: path.to_path_buf(),
        sets: Vec::new(),
        out: None,
        force: false,
        plan_only: true,
        limits: *limits,
        threads: 1,
    };
    let shared: SharedRef = Rc::new(RefCell::new(Shared::new(
        opts,
        PathBuf::from("out"),
        text.clone(),
        Box::new(|_| {}),
        Arc::new(AtomicBool::new(false)),
    )));
    shared.borrow_mut().params_only = true;
    let mut engine = build_engine(&shared, limits);
    let tree = syntax_tree(&mut engine, &text);
    let fmt = |e: &EvalAltResult| errors::format_error(path, e, Some(&engine), limits, Some(&text));
    let tree = tree.map_err(|e| ScriptError::Script(fmt(&e.into())))?;
    let ast = engine
        .compile(&text)
        .map_err(|e| ScriptError::Script(fmt(&e.into())))?;
    let calls = param_calls(&tree);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| engine.run_ast(&ast)));
    let stopped = match result {
        Ok(Ok(())) => None,
        Ok(Err(e)) => match errors::innermost(&e) {
            EvalAltResult::ErrorTerminated(t, _) if t.to_string() == PARAMS_DONE => None,
            _ => Some(fmt(&e)),
        },
        Err(_) => Some("internal error (a bug in mpmcd, please report it)".to_string()),
    };
    let evaluated = std::mem::take(&mut shared.borrow_mut().params.defaults);
    let lines: Vec<&str> = text.lines().collect();
    let mut params: Vec<ParamInfo> = Vec::new();
    for c in calls {
        let Some(name) = c.name else { continue };
        if params.iter().any(|p| p.name == name) {
            continue;
        }
        let value = evaluated
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v.clone())
            .or_else(|| c.literal.clone());
        let computed = c.literal.is_none();
        params.push(ParamInfo {
            name,
            line: c.line,
            kind: value.as_ref().map(kind_of),
            default: value.as_ref().map(|v| {
                // A computed float is shown to 6 significant digits.
                match v.as_float() {
                    Ok(x) if computed => float_text(format!("{x:.5e}").parse().unwrap_or(x)),
                    _ => value_text(v),
                }
            }),
            computed,
            comment: lines
                .get(c.line.saturating_sub(1))
                .map(|l| line_comment(l).to_string())
                .unwrap_or_default(),
        });
    }
    Ok(ParamList {
        script: path.to_path_buf(),
        params,
        stopped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list(text: &str) -> ParamList {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("case.rhai");
        std::fs::write(&p, text).unwrap();
        list_params(&p, &Limits::default()).unwrap()
    }

    #[test]
    fn comments_outside_strings() {
        assert_eq!(
            line_comment(r#"let a = param("a", 1); // count (-)"#),
            "count (-)"
        );
        assert_eq!(
            line_comment(r#"let u = param("u", "http://x"); // url"#),
            "url"
        );
        assert_eq!(line_comment(r#"let u = param("u", "a // b");"#), "");
        assert_eq!(
            line_comment(r#"let q = param("q", "\"//\""); /// doc"#),
            "doc"
        );
        assert_eq!(line_comment("let c = param(\"c\", '/'); /* x */ // y"), "y");
        assert_eq!(line_comment("let t = `${1} // no`;"), "");
    }

    #[test]
    fn values_as_set_takes_them() {
        assert_eq!(value_text(&Dynamic::from(300_i64)), "300");
        assert_eq!(value_text(&Dynamic::from(300.0_f64)), "300.0");
        assert_eq!(value_text(&Dynamic::from(0.002_f64)), "0.002");
        assert_eq!(value_text(&Dynamic::from(10.0e6_f64)), "1e7");
        assert_eq!(value_text(&Dynamic::from(2.5e-5_f64)), "2.5e-5");
        assert_eq!(value_text(&Dynamic::from(-0.5_f64)), "-0.5");
        assert_eq!(value_text(&Dynamic::from(0.0_f64)), "0.0");
        assert_eq!(value_text(&Dynamic::from("elastic")), "\"elastic\"");
        assert_eq!(value_text(&Dynamic::from(true)), "true");
        assert_eq!(kind_of(&Dynamic::from(1.0_f64)), "float");
        assert_eq!(kind_of(&Dynamic::from(1_i64)), "integer");
    }

    #[test]
    fn every_call_with_literal_or_computed_default() {
        let l = list(
            r#"// param("commented", 1) is not a call
let n = param("n", 3);            // count (-)
let x = param("x", -2.5);         // offset (m)
let label = "param(\"in_string\", 1)";
let d = param("d", n.to_float() * 2.0);
fn f() { param("in_fn", false) }  // in a function
let n2 = param("n", 4);
let s = scene(#{ cell: 0.01, dt: 1.0e-4 });
let late = param("late", x * 2.0); // after the scene
print("not printed");
"#,
        );
        assert_eq!(l.stopped, None);
        let names: Vec<&str> = l.params.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["n", "x", "d", "in_fn", "late"]);
        let p = |n: &str| l.params.iter().find(|p| p.name == n).unwrap().clone();
        assert_eq!(
            p("n"),
            ParamInfo {
                name: "n".into(),
                line: 2,
                kind: Some("integer".into()),
                default: Some("3".into()),
                computed: false,
                comment: "count (-)".into(),
            }
        );
        assert_eq!(p("x").default.as_deref(), Some("-2.5"));
        assert_eq!(p("x").kind.as_deref(), Some("float"));
        // Computed before the first scene: evaluated with the defaults.
        assert!(p("d").computed);
        assert_eq!(p("d").default.as_deref(), Some("6.0"));
        assert_eq!(p("in_fn").kind.as_deref(), Some("bool"));
        assert_eq!(p("in_fn").comment, "in a function");
        // After the scene: listed, its value unknown.
        assert!(p("late").computed);
        assert_eq!(p("late").default, None);
        let table = l.render();
        assert!(table.contains("Parameters of "), "{table}");
        assert!(table.contains("x      float    -2.5"), "{table}");
        assert!(table.contains("6.0 (computed)"), "{table}");
    }

    /// The example of docs/scripting.md, "Parameters".
    #[test]
    fn the_documented_table() {
        let mut l = list(
            r#"let D = param("D", 0.06);          // diameter (m)
let cells = param("cells", 24);    // cells across the diameter
let label = param("label", "run");
let plastic = param("plastic", false);
print(`D = ${D} m, ${cells} cells, ${label}, plastic: ${plastic}`);
"#,
        );
        l.script = "this.rhai".into();
        let table = "Parameters of this.rhai (override with --set NAME=VALUE):
  NAME     TYPE     DEFAULT  COMMENT
  D        float    0.06     diameter (m)
  cells    integer  24       cells across the diameter
  label    string   \"run\"
  plastic  bool     false
";
        assert_eq!(l.render(), table);
        let doc = include_str!("../../docs/scripting.md");
        assert!(doc.contains(table), "docs/scripting.md shows the table");
    }

    #[test]
    fn an_error_before_the_first_scene_leaves_computed_defaults_unknown() {
        let l = list("let a = param(\"a\", 1);\nthrow \"no\";\nlet b = param(\"b\", a + 1);\n");
        assert!(
            l.stopped.as_deref().unwrap_or("").contains("case.rhai:2:"),
            "{l:?}"
        );
        assert_eq!(l.params.len(), 2);
        assert_eq!(l.params[1].default, None);
        assert!(
            l.render().contains("b     ?        (computed)"),
            "{}",
            l.render()
        );
    }

    #[test]
    fn no_parameters_and_syntax_errors() {
        assert!(list("let a = 1;\n").render().contains("has no parameters"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.rhai");
        std::fs::write(&p, "let a = (1 + ;\n").unwrap();
        let e = list_params(&p, &Limits::default()).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message().contains("bad.rhai:1:"), "{}", e.message());
    }
}
