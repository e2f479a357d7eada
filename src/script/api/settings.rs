//! Materials, scene settings and script parameters from the script's maps.

use rhai::{Dynamic, Map};

use super::*;
use crate::contact::ContactSolver;
use crate::script::maps::*;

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
        Some(v) => match v.clone().into_string().ok().as_deref() {
            Some("standard") => Volumetric::Standard,
            Some("fbar") => Volumetric::FBar,
            _ => {
                return err(format!(
                    "`volumetric` must be \"standard\" or \"fbar\" (cell-averaged volume \
                     change against locking), got {v}"
                ))
            }
        },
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

pub(super) fn settings_from(map: &Map) -> RResult<(f64, SolverSettings, Vec2, f64)> {
    check_keys(map, "scene(#{ … })", SCENE_KEYS)?;
    let d = SolverSettings::default();
    let cell = f64_req(map, "cell", "scene(#{ … })")?;
    let kin = match map.get("kinematics") {
        None => d.kinematics,
        Some(v) => match v.clone().into_string().ok().as_deref() {
            Some("small") => Kinematics::Small,
            Some("finite") => Kinematics::Finite,
            _ => {
                return err(format!(
                    "`kinematics` must be \"small\" or \"finite\", got {v}"
                ))
            }
        },
    };
    let mut s = SolverSettings {
        dt: f64_req(map, "dt", "scene(#{ … })")?,
        theta: match map.get("theta") {
            None => d.theta,
            Some(v) if v.clone().into_string().ok().as_deref() == Some("auto") => None,
            Some(v) => match as_f64(v, "theta") {
                Ok(t) => Some(t),
                Err(_) => {
                    return err(format!(
                        "`theta` must be a number in [0.5, 1] or \"auto\", got {v}"
                    ))
                }
            },
        },
        flip: f64_or(map, "flip", d.flip)?,
        kinematics: kin,
        newton_tolerance: f64_or(map, "newton_tolerance", d.newton_tolerance)?,
        newton_max_iterations: usize_or(map, "newton_max_iterations", d.newton_max_iterations)?,
        contact: d.contact,
        points_per_cell: usize_or(map, "points_per_cell", d.points_per_cell)?,
        dt_min: match map.get("dt_min") {
            Some(v) => Some(as_f64(v, "dt_min")?),
            None => d.dt_min,
        },
        dt_grow_after: usize_or(map, "dt_grow_after", d.dt_grow_after)?,
        ghost_penalty: f64_or(map, "ghost_penalty", d.ghost_penalty)?,
        ghost_hold: f64_or(map, "ghost_hold", d.ghost_hold)?,
    };
    s.contact.tolerance = f64_or(map, "contact_tolerance", d.contact.tolerance)?;
    s.contact.max_iterations = usize_or(map, "contact_max_iterations", d.contact.max_iterations)?;
    s.contact.relaxation = f64_or(map, "contact_relaxation", d.contact.relaxation)?;
    s.contact.slop_cells = f64_or(map, "contact_slop", d.contact.slop_cells)?;
    if map.contains_key("body_contact_spacing") {
        // Markers lie a quarter cell apart: the spacing must be a whole number of them.
        let cells = f64_or(map, "body_contact_spacing", 1.0)?;
        let markers = (4.0 * cells).round();
        if !(1.0..=8.0).contains(&markers) || (4.0 * cells - markers).abs() > 1e-9 {
            return err(format!(
                "`body_contact_spacing` must be 0.25, 0.5, … or 2 cells (a whole number of quarter cells), got {cells}"
            ));
        }
        s.contact.body_marker_spacing = markers as usize;
    }
    if let Some(v) = map.get("body_contact") {
        let name = v.clone().into_string().ok();
        s.contact.pairing = match name.as_deref().and_then(BodyPairing::parse) {
            Some(p) => p,
            None => {
                let allowed: Vec<String> = BodyPairing::NAMES
                    .iter()
                    .map(|(n, _)| format!("\"{n}\""))
                    .collect();
                return err(format!(
                    "`body_contact` must be {}, got {v}",
                    allowed.join(" or ")
                ));
            }
        };
    }
    if let Some(v) = map.get("contact_solver") {
        let name = v.clone().into_string().ok();
        s.contact.solver = match name.as_deref().and_then(ContactSolver::parse) {
            Some(p) => p,
            None => {
                let allowed: Vec<String> = ContactSolver::NAMES
                    .iter()
                    .map(|(n, _)| format!("\"{n}\""))
                    .collect();
                return err(format!(
                    "`contact_solver` must be {} (Gauss–Seidel alone, semismooth Newton, \
                     Gauss–Seidel then Newton and MPRGP, or MPRGP), got {v}",
                    allowed.join(", ")
                ));
            }
        };
    }
    let gravity = vec2_or(map, "gravity", Vec2::zeros())?;
    let friction = f64_or(map, "friction", 0.0)?;
    Ok((cell, s, gravity, friction))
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
                Dynamic::from(t.to_string())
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
