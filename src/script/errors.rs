//! Script error messages: `file:line:column: message`, with the sandbox limit named when
//! one was hit, the allowed names (and a near-miss suggestion) for unknown functions and
//! properties, and the callback an error came from (observer, wall velocity, …).

use std::path::Path;

use rhai::{Engine, EvalAltResult, Position};

use super::maps::suggestion;
use super::Limits;

/// Prefix of the function name of the [`EvalAltResult::ErrorInFunctionCall`] frames that
/// [`in_callback`] adds; what follows it is the description of the callback.
const CONTEXT_MARK: &str = "mpmcd-context:";

/// Token of the `ErrorTerminated` raised when the script ran more operations than allowed
/// between two engine advances.
pub(crate) const OPERATIONS: &str = "mpmcd-too-many-operations";

/// Attributes an error raised inside a script callback (run by the engine, e.g. an
/// `every` observer) to that callback; `call` is the position of the engine call that ran
/// it (`s.run_until(…)`), `closure` that of the callback's closure in the script, when
/// known ([`closure_positions`]). Errors a script cannot catch (sandbox limits,
/// interrupts) stay uncatchable: they are wrapped in a system error rather than a
/// function-call frame. Rhai gives such an error the position of the outermost call it
/// passed through, which says nothing about the callback: it is placed at the closure
/// instead.
pub(crate) fn in_callback(
    mut e: Box<EvalAltResult>,
    what: &str,
    call: Position,
    closure: Option<Position>,
) -> Box<EvalAltResult> {
    let tag = format!("{CONTEXT_MARK}{what}");
    if e.is_catchable() {
        return Box::new(EvalAltResult::ErrorInFunctionCall(
            tag,
            String::new(),
            e,
            Position::NONE,
        ));
    }
    match closure {
        Some(p) => {
            e.set_position(p);
        }
        None if e.position().is_none() => {
            e.set_position(call);
        }
        None => {}
    }
    Box::new(EvalAltResult::ErrorSystem(tag, e))
}

/// Where each closure of the script starts (its `|`), by the name Rhai gives its
/// function (`anon$…`).
pub(crate) fn closure_positions(ast: &rhai::AST) -> std::collections::HashMap<String, Position> {
    use rhai::{ASTNode, Expr, FnPtr};
    let mut out = std::collections::HashMap::new();
    ast.walk(&mut |path: &[ASTNode]| {
        if let Some(ASTNode::Expr(Expr::DynamicConstant(v, pos))) = path.last() {
            if let Some(f) = v.read_lock::<FnPtr>() {
                if f.fn_name().starts_with("anon$") {
                    out.insert(f.fn_name().to_string(), *pos);
                }
            }
        }
        true
    });
    out
}

/// One frame of an error chain: the callback or function it passed through, and the
/// error inside.
fn unwrap_frame(e: &EvalAltResult) -> Option<(&str, &EvalAltResult, Position)> {
    match e {
        EvalAltResult::ErrorInFunctionCall(name, _, ie, p) => Some((name.as_str(), ie, *p)),
        EvalAltResult::ErrorSystem(tag, ie) if tag.starts_with(CONTEXT_MARK) => ie
            .downcast_ref::<EvalAltResult>()
            .map(|ie| (tag.as_str(), ie, Position::NONE)),
        _ => None,
    }
}

/// The error at the bottom of a chain of function-call and callback frames.
pub(crate) fn innermost(e: &EvalAltResult) -> &EvalAltResult {
    let mut inner = e;
    while let Some((_, ie, _)) = unwrap_frame(inner) {
        inner = ie;
    }
    inner
}

/// One registered function: its name and parameter types (as a script user reads them).
struct ApiFn {
    name: String,
    params: Vec<String>,
}

/// Parses Rhai's `name(_: &mut Scene, _: map) -> …` signatures.
fn api_fns(engine: &Engine, include_std: bool) -> Vec<ApiFn> {
    engine
        .gen_fn_signatures(include_std)
        .iter()
        .filter_map(|s| {
            let open = s.find('(')?;
            let close = open + s[open..].find(')')?;
            let name = s[..open].to_string();
            let inside = &s[open + 1..close];
            let params = if inside.trim().is_empty() {
                Vec::new()
            } else {
                inside
                    .split(", ")
                    .map(|p| {
                        let t = p.split_once(": ").map(|(_, t)| t).unwrap_or(p);
                        pretty_types(t.trim_start_matches("&mut ").trim())
                    })
                    .collect()
            };
            Some(ApiFn { name, params })
        })
        .collect()
}

/// Rhai's internal type names as a script user knows them.
fn pretty_types(s: &str) -> String {
    s.replace("&str | ImmutableString | String", "string")
        .replace("rhai::types::dynamic::Dynamic", "any")
        .replace("types::dynamic::Dynamic", "any")
        .replace("ImmutableString", "string")
        .replace("&str", "string")
}

fn is_plain_name(n: &str) -> bool {
    !n.is_empty()
        && !n.contains('$')
        && n.chars()
            .next()
            .map(|c| c.is_alphabetic() || c == '_')
            .unwrap_or(false)
}

/// `unknown function` and `wrong argument types` messages.
fn function_not_found(sig: &str, engine: Option<&Engine>) -> String {
    let (name, args) = match sig.find(" (") {
        Some(i) => (&sig[..i], pretty_types(&sig[i + 1..])),
        None => (sig, "()".to_string()),
    };
    let Some(engine) = engine else {
        return format!("unknown function `{name}` for arguments {args}");
    };
    let api = api_fns(engine, false);
    let overloads: Vec<String> = api
        .iter()
        .filter(|f| f.name == name)
        .map(|f| format!("{name}({})", f.params.join(", ")))
        .collect();
    if !overloads.is_empty() {
        return format!(
            "`{name}` cannot take the arguments {args}; it takes {}",
            overloads.join(" or ")
        );
    }
    let all = api_fns(engine, true);
    if all.iter().any(|f| f.name == name) {
        return format!("`{name}` cannot take the arguments {args} (wrong argument types)");
    }
    let mut names: Vec<&str> = api
        .iter()
        .chain(all.iter())
        .map(|f| f.name.as_str())
        .filter(|n| is_plain_name(n))
        .collect();
    names.dedup();
    let hint = suggestion(name, names.iter().copied())
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default();
    format!("unknown function `{name}`{hint} for arguments {args}")
}

/// Properties (`get$` or `set$` functions) of a type, sorted.
fn properties(engine: &Engine, type_name: &str, prefix: &str) -> Vec<String> {
    let mut p: Vec<String> = api_fns(engine, false)
        .into_iter()
        .filter(|f| f.params.first().map(|t| t == type_name).unwrap_or(false))
        .filter_map(|f| f.name.strip_prefix(prefix).map(String::from))
        .collect();
    p.sort();
    p.dedup();
    p
}

/// Rewrites Rhai's unknown-property messages.
fn dot_expr(msg: &str, engine: Option<&Engine>) -> String {
    let quoted =
        |s: &str| -> Vec<String> { s.split('\'').skip(1).step_by(2).map(String::from).collect() };
    let Some(engine) = engine else {
        return msg.to_string();
    };
    if msg.starts_with("Unknown property") {
        let q = quoted(msg);
        if let [prop, ty] = &q[..] {
            let getters = properties(engine, ty, "get$");
            if getters.is_empty() {
                return format!("a value of type {ty} has no property `{prop}`");
            }
            let hint = suggestion(prop, getters.iter().map(|s| s.as_str()))
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return format!(
                "{ty} has no property `{prop}`{hint}; its properties: {}",
                getters.join(", ")
            );
        }
    } else if msg.starts_with("No writable property") {
        let q = quoted(msg);
        if let [prop, ty, value] = &q[..] {
            let value = pretty_types(value);
            let setters = properties(engine, ty, "set$");
            if setters.contains(prop) {
                return format!("{ty}.{prop} cannot be set to a value of type {value}");
            }
            if properties(engine, ty, "get$").contains(prop) {
                let settable = if setters.is_empty() {
                    "none".to_string()
                } else {
                    setters.join(", ")
                };
                return format!(
                    "{ty}.{prop} is read-only; the settable properties of {ty}: {settable}"
                );
            }
            let all: Vec<String> = properties(engine, ty, "get$")
                .into_iter()
                .chain(setters.iter().cloned())
                .collect();
            let hint = suggestion(prop, all.iter().map(|s| s.as_str()))
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return format!("{ty} has no settable property `{prop}`{hint}");
        }
    }
    msg.to_string()
}

/// The named (not anonymous) function of Rhai's "argument #N of function 'F'".
fn data_race_fn(detail: &str) -> Option<&str> {
    let f = detail.split('\'').nth(1)?;
    (!f.starts_with("anon$")).then_some(f)
}

/// Where in the script a data race on a call of `f` happened, when Rhai gives no
/// position: the call `.f(` (or `.p =` for a setter) when the script has exactly one.
fn locate_call(text: &str, f: &str) -> Option<Position> {
    let needle = match f.strip_prefix("set$") {
        Some(p) => format!(".{p} ="),
        None => format!(".{f}("),
    };
    let mut found = None;
    for (i, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        for (col, _) in code.match_indices(&needle) {
            if found.is_some() {
                return None;
            }
            let (Ok(l), Ok(c)) = (
                u16::try_from(i + 1),
                u16::try_from(code[..col].chars().count() + 2),
            ) else {
                return None;
            };
            found = Some(Position::new(l, c));
        }
    }
    found
}

/// Strips Rhai's own " (line L, position P)" suffix: the position is printed up front.
fn strip_position(msg: &str) -> String {
    if let Some(i) = msg.rfind(" (line ") {
        if msg.ends_with(')') {
            return msg[..i].to_string();
        }
    }
    msg.to_string()
}

/// The message of one (innermost) error, without position.
fn message(e: &EvalAltResult, engine: Option<&Engine>, limits: &Limits) -> String {
    use EvalAltResult as E;
    match e {
        E::ErrorRuntime(d, _) => d.to_string(),
        E::ErrorFunctionNotFound(sig, _) => function_not_found(sig, engine),
        E::ErrorDotExpr(m, _) => dot_expr(m, engine),
        E::ErrorTerminated(t, _) if t.to_string() == OPERATIONS => operations(limits),
        E::ErrorTooManyOperations(_) => operations(limits),
        E::ErrorStackOverflow(_) => format!(
            "function calls nested more than {} levels deep, the sandbox limit \
             (endless recursion?); raise it with --max-call-levels N",
            limits.max_call_levels
        ),
        E::ErrorDataTooLarge(what, _) => format!(
            "{what} is over the sandbox limit (strings: {} bytes, arrays: {} elements; \
             raise with --max-string-size N, --max-array-size N)",
            limits.max_string_size, limits.max_array_size
        ),
        E::ErrorModuleNotFound(name, _) => {
            format!("`import \"{name}\"`: scripts cannot import modules or read files (sandbox)")
        }
        E::ErrorDataRace(detail, _) => match data_race_fn(detail) {
            Some(f) => {
                let call = match f.strip_prefix("set$") {
                    Some(p) => format!("`.{p} = …`"),
                    None => format!("`.{f}(…)`"),
                };
                format!(
                    "a closure given to {call} uses the variable that {call} is called on, \
                     which the call holds: inside the closure use its argument instead (as in \
                     `s.every(dt, |st| st.record(…))`) or another variable that holds the same \
                     object (`let w = s.wall(1);`)"
                )
            }
            None => "a variable this closure uses is held by the call that runs the closure \
                     (inside closures run by `s.run_until(…)`, do not use `s` itself: observers \
                     and the run_until closure get the scene as their argument, as in \
                     `s.every(dt, |st| st.write_vtk())`)"
                .to_string(),
        },
        other => pretty_types(&strip_position(&other.to_string())),
    }
}

/// The message of the operation limit (see [`Limits::max_operations`]).
fn operations(limits: &Limits) -> String {
    format!(
        "the script ran {} operations without letting the engine take a step, the sandbox \
         limit (an endless loop?); raise it with --max-operations N (0: no limit)",
        limits.max_operations
    )
}

/// `file:line:column: message` for a Rhai error, followed by the callbacks and
/// script functions it happened in (innermost first). `engine` (when given) lists the
/// registered names for unknown-function and unknown-property errors.
pub fn format_error(
    file: &Path,
    e: &EvalAltResult,
    engine: Option<&Engine>,
    limits: &Limits,
    text: Option<&str>,
) -> String {
    // The innermost position is where the error happened; each named frame is a
    // function (or callback) the error passed through.
    let mut frames: Vec<String> = Vec::new();
    let mut inner = e;
    let mut pos = e.position();
    let file_s = file.display().to_string();
    let at = |p: Position| match (p.line(), p.position()) {
        (Some(l), Some(c)) => format!(" at {file_s}:{l}:{c}"),
        (Some(l), None) => format!(" at {file_s}:{l}"),
        _ => String::new(),
    };
    while let Some((name, ie, p)) = unwrap_frame(inner) {
        if let Some(what) = name.strip_prefix(CONTEXT_MARK) {
            frames.push(what.to_string());
        } else if !name.starts_with("anon$") {
            frames.push(format!("in function `{name}` called{}", at(p)));
        }
        if !p.is_none() {
            pos = p;
        }
        inner = ie;
        if !inner.position().is_none() {
            pos = inner.position();
        }
    }
    if pos.is_none() {
        if let (EvalAltResult::ErrorDataRace(detail, _), Some(text)) = (inner, text) {
            if let Some(p) = data_race_fn(detail).and_then(|f| locate_call(text, f)) {
                pos = p;
            }
        }
    }
    let msg = message(inner, engine, limits);
    let mut out = match (pos.line(), pos.position()) {
        (Some(l), Some(c)) => format!("{file_s}:{l}:{c}: {msg}"),
        (Some(l), None) => format!("{file_s}:{l}: {msg}"),
        _ => format!("{file_s}: {msg}"),
    };
    for f in frames.iter().rev() {
        out.push_str("\n  ");
        out.push_str(f);
    }
    out
}
