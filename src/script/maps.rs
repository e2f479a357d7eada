//! Reading Rhai maps and values with clear errors: unknown keys are listed with the
//! allowed ones (and a near-miss suggestion), numbers accept INT or FLOAT.

use rhai::{Array, Dynamic, EvalAltResult, Map};

pub type RResult<T> = Result<T, Box<EvalAltResult>>;

/// A runtime error with a message (Rhai attaches the script position).
pub fn err<T>(msg: impl Into<String>) -> RResult<T> {
    Err(Box::new(EvalAltResult::ErrorRuntime(
        Dynamic::from(msg.into()),
        rhai::Position::NONE,
    )))
}

/// Converts an engine error into a script error.
pub fn engine_result<T>(r: crate::Result<T>) -> RResult<T> {
    r.or_else(|e| err(e.to_string()))
}

/// The type of a value as the script sees it (`f64`, `string`, `Material`, …).
pub fn type_of(v: &Dynamic) -> String {
    let t = v.type_name();
    let last = t.rsplit("::").next().unwrap_or(t);
    match last {
        "ImmutableString" | "&str" | "String" => "string".into(),
        l => l.strip_suffix("Handle").unwrap_or(l).to_string(),
    }
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest allowed name, when it is close enough to be a typo.
pub fn suggestion<'a>(name: &str, allowed: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    allowed
        .into_iter()
        .map(|a| (edit_distance(name, a), a))
        .filter(|(d, a)| *d <= 2.max(a.len() / 4))
        .min_by_key(|(d, _)| *d)
        .map(|(_, a)| a)
}

/// Fails on any key of `map` not in `allowed`.
pub fn check_keys(map: &Map, context: &str, allowed: &[&str]) -> RResult<()> {
    for k in map.keys() {
        let k = k.as_str();
        if !allowed.contains(&k) {
            let hint = suggestion(k, allowed.iter().copied())
                .map(|s| format!(" (did you mean `{s}`?)"))
                .unwrap_or_default();
            return err(format!(
                "unknown key `{k}` in {context}{hint}; allowed keys: {}",
                allowed.join(", ")
            ));
        }
    }
    Ok(())
}

/// The value of `T` that the string `v` names (script key `key`), or an error that
/// lists the allowed names.
pub fn word<T: crate::names::Named>(v: &Dynamic, key: &str) -> RResult<T> {
    match v.clone().into_string().ok().as_deref().and_then(T::parse) {
        Some(t) => Ok(t),
        None => err(format!("`{key}` must be {}, got {v}", T::allowed())),
    }
}

/// A number (INT or FLOAT) as f64.
pub fn as_f64(v: &Dynamic, name: &str) -> RResult<f64> {
    if let Some(f) = v.clone().try_cast::<f64>() {
        Ok(f)
    } else if let Some(i) = v.clone().try_cast::<i64>() {
        Ok(i as f64)
    } else {
        err(format!(
            "`{name}` must be a number{}, got {}",
            unit_note(name),
            type_of(v)
        ))
    }
}

pub fn f64_or(map: &Map, key: &str, default: f64) -> RResult<f64> {
    match map.get(key) {
        Some(v) => as_f64(v, key),
        None => Ok(default),
    }
}

pub fn f64_req(map: &Map, key: &str, context: &str) -> RResult<f64> {
    match map.get(key) {
        Some(v) => as_f64(v, key),
        None => err(format!("{context} needs `{key}`{}", unit_note(key))),
    }
}

/// The SI unit of a map key of the scripting API, for error messages (`""` when unknown).
pub fn unit_of(key: &str) -> &'static str {
    if let Some(k) = crate::settings::key(key) {
        return k.unit;
    }
    match key {
        "young" | "yield_stress" | "hardening" => "Pa",
        "density" => "kg/m³",
        "poisson" | "theta" | "flip" | "friction" | "newton_tolerance" | "contact_tolerance"
        | "contact_relaxation" => "-",
        "cell" | "radius" | "center" | "point" => "m",
        "dt" | "dt_min" => "s",
        "velocity" => "m/s",
        "gravity" => "m/s²",
        "normal" => "unit vector, -",
        _ => "",
    }
}

/// ` (UNIT)` for a key with a known unit.
fn unit_note(key: &str) -> String {
    match unit_of(key) {
        "" => String::new(),
        u => format!(" ({u})"),
    }
}

pub fn usize_or(map: &Map, key: &str, default: usize) -> RResult<usize> {
    match map.get(key) {
        Some(v) => {
            let x = as_f64(v, key)?;
            if x < 0.0 || x.fract() != 0.0 || x > 1e12 {
                return err(format!("`{key}` must be a non-negative integer, got {x}"));
            }
            Ok(x as usize)
        }
        None => Ok(default),
    }
}

/// A 2-vector `[x, y]`.
pub fn as_vec2(v: &Dynamic, name: &str) -> RResult<crate::math::Vec2> {
    let Some(a) = v.clone().try_cast::<Array>() else {
        return err(format!(
            "`{name}` must be an array [x, y]{}, got {}",
            unit_note(name),
            type_of(v)
        ));
    };
    if a.len() != 2 {
        return err(format!(
            "`{name}` must have 2 components [x, y], got {}",
            a.len()
        ));
    }
    let (x, y) = (as_f64(&a[0], name)?, as_f64(&a[1], name)?);
    if !(x.is_finite() && y.is_finite()) {
        let f = crate::io::fmt_f64;
        return err(format!("`{name}` must be finite, got [{}, {}]", f(x), f(y)));
    }
    Ok(crate::math::Vec2::new(x, y))
}

pub fn vec2_or(map: &Map, key: &str, default: crate::math::Vec2) -> RResult<crate::math::Vec2> {
    match map.get(key) {
        Some(v) => as_vec2(v, key),
        None => Ok(default),
    }
}

pub fn vec2_req(map: &Map, key: &str, context: &str) -> RResult<crate::math::Vec2> {
    match map.get(key) {
        Some(v) => as_vec2(v, key),
        None => err(format!("{context} needs `{key}`{}", unit_note(key))),
    }
}

pub fn to_array(v: crate::math::Vec2) -> Dynamic {
    let a: Array = vec![Dynamic::from(v.x), Dynamic::from(v.y)];
    Dynamic::from(a)
}

/// An array of numbers.
pub fn as_f64_array(v: &Dynamic, name: &str) -> RResult<Vec<f64>> {
    let Some(a) = v.clone().try_cast::<Array>() else {
        return err(format!("`{name}` must be an array of numbers"));
    };
    a.iter().map(|x| as_f64(x, name)).collect()
}
