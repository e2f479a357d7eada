//! Materials, scene settings and script parameters from the script's maps.

use rhai::{Dynamic, Map};

use super::*;
use crate::names::quoted;
use crate::script::maps::*;
use crate::settings::{self, Kind, SceneSpec};

pub(super) fn material_from(map: &Map, plastic: bool) -> RResult<Material> {
    let ctx = if plastic {
        "von_mises(#{ … })"
    } else {
        "elastic(#{ … })"
    };
    check_keys(
        map,
        ctx,
        if plastic {
            VON_MISES_KEYS
        } else {
            ELASTIC_KEYS
        },
    )?;
    let volumetric = match map.get("volumetric") {
        None => Volumetric::Standard,
        Some(v) => word::<Volumetric>(v, "volumetric")?,
    };
    let e = engine_result(LinearElastic::new(
        f64_req(map, "young", ctx)?,
        f64_req(map, "poisson", ctx)?,
        f64_or(map, "density", 1000.0)?,
    ))?
    .with_volumetric(volumetric);
    if !plastic {
        return Ok(Material::LinearElastic(e));
    }
    Ok(Material::VonMises(engine_result(VonMises::new(
        e,
        f64_req(map, "yield_stress", ctx)?,
        f64_or(map, "hardening", 0.0)?,
    ))?))
}

/// A scene's `name`: it becomes a directory name, so letters, digits, `_` and `-`.
pub(super) fn scene_name(v: &Dynamic) -> RResult<String> {
    let Some(n) = v.clone().into_string().ok() else {
        return err(format!("`name` must be a string, got {}", type_of(v)));
    };
    let ok_chars = n
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if n.is_empty() || n.len() > 64 || !ok_chars {
        return err(format!(
            "`name` = \"{n}\": a scene name is its output directory: 1 to 64 letters, digits, \
             `_` or `-`"
        ));
    }
    // The frame folders of an unnamed scene's VTK series live in the run's directory.
    if ["particles", "outlines", "walls", "contacts", "force_chains"].contains(&n.as_str()) {
        return err(format!(
            "`name` = \"{n}\" is reserved (a VTK frame folder); choose another name"
        ));
    }
    Ok(n)
}

/// `scene(#{ … })`'s map as a [`SceneSpec`]. Unknown keys, values of the wrong kind and
/// missing required keys are refused with the key's name, unit and allowed values, all
/// from the table `settings::KEYS`; the checked map then deserialises with serde.
pub(super) fn scene_spec(map: &Map) -> RResult<SceneSpec> {
    const CTX: &str = "scene(#{ … })";
    let names: Vec<&str> = settings::KEYS.iter().map(|k| k.name).collect();
    check_keys(map, CTX, &names)?;
    let mut checked = Map::new();
    for key in settings::KEYS {
        let Some(v) = map.get(key.name) else {
            if key.required {
                return err(format!("{CTX} needs `{}` ({})", key.name, key.unit));
            }
            continue;
        };
        let v = match key.kind {
            Kind::Number => Dynamic::from_float(as_f64(v, key.name)?),
            Kind::Count => Dynamic::from_int(usize_or(map, key.name, 0)? as i64),
            Kind::Word { names } => {
                let ns = names();
                let w = v.clone().into_string().ok();
                if !w.as_deref().is_some_and(|w| ns.contains(&w)) {
                    return err(format!("`{}` must be {}, got {v}", key.name, quoted(&ns)));
                }
                v.clone()
            }
            Kind::NumberOr(word) if v.clone().into_string().ok().as_deref() == Some(word) => {
                v.clone()
            }
            Kind::NumberOr(_) => match as_f64(v, key.name) {
                Ok(x) => Dynamic::from_float(x),
                Err(_) => {
                    return err(format!(
                        "`{}` must be {}, got {v}",
                        key.name,
                        key.allowed().replace('`', "")
                    ))
                }
            },
            Kind::Vector => {
                let p = as_vec2(v, key.name)?;
                Dynamic::from_array(vec![Dynamic::from_float(p.x), Dynamic::from_float(p.y)])
            }
            Kind::Text => Dynamic::from(scene_name(v)?),
        };
        checked.insert(key.name.into(), v);
    }
    rhai::serde::from_dynamic(&Dynamic::from_map(checked)).or_else(|e| err(format!("{CTX}: {e}")))
}

pub(super) fn param(sh: &SharedRef, name: &str, default: Dynamic) -> RResult<Dynamic> {
    let mut b = sh
        .try_borrow_mut()
        .or_else(|_| err("param() inside a step"))?;
    let set = b
        .params
        .sets
        .iter()
        .rev()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.clone());
    if !b.params.defaults.iter().any(|(k, _)| k == name) {
        b.params.defaults.push((name.to_string(), default.clone()));
    }
    let value = match set {
        None => default,
        Some(text) => {
            let t = text.trim();
            if default.is_int() {
                Dynamic::from(t.parse::<i64>().or_else(|_| {
                    err(format!(
                        "--set {name}={text}: expected an integer (the default is {default})"
                    ))
                })?)
            } else if default.is_float() {
                Dynamic::from(t.parse::<f64>().or_else(|_| {
                    err(format!(
                        "--set {name}={text}: expected a number (the default is {default})"
                    ))
                })?)
            } else if default.is_bool() {
                Dynamic::from(
                    t.parse::<bool>()
                        .or_else(|_| err(format!("--set {name}={text}: expected true or false")))?,
                )
            } else if default.is_string() {
                // Bare (nlgs), in double quotes as Rhai writes a string ("nlgs"), or in
                // single quotes as a shell would take them ('nlgs').
                let unquoted = ['"', '\'']
                    .iter()
                    .find_map(|&q| t.strip_prefix(q)?.strip_suffix(q))
                    .unwrap_or(t);
                Dynamic::from(unquoted.to_string())
            } else {
                return err(format!(
                    "param(\"{name}\", …): the default must be an integer, number, bool or string"
                ));
            }
        }
    };
    if !b.params.resolved.iter().any(|(k, _)| k == name) {
        b.params
            .resolved
            .push((name.to_string(), value.to_string()));
    }
    Ok(value)
}
