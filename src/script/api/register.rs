//! The registration of every script function and property, by group.

use rhai::{Dynamic, Engine, FnPtr, Map};

use super::*;
use crate::names::Named;
use crate::script::maps::*;

/// Registers the whole scripting API on `engine`: the types, then each group of
/// functions (docs/scripting.md lists them all).
pub fn register(engine: &mut Engine, shared: &SharedRef) {
    register_globals(engine, shared);
    register_scene_building(engine);
    register_scene_state(engine);
    register_walls(engine);
    register_bodies(engine);
}

/// The types, `param`, the materials and `scene(…)`. A registration table, one call per
/// exposed function, so longer than a function usually is.
fn register_globals(engine: &mut Engine, shared: &SharedRef) {
    engine.register_type_with_name::<MaterialHandle>("Material");
    engine.register_type_with_name::<SceneHandle>("Scene");
    engine.register_type_with_name::<WallHandle>("Wall");
    engine.register_type_with_name::<BodyHandle>("Body");

    let sh = shared.clone();
    engine.register_fn("param", move |name: &str, default: Dynamic| {
        param(&sh, name, default)
    });
    engine.register_fn("elastic", |m: Map| {
        material_from(&m, false).map(MaterialHandle)
    });
    engine.register_fn("von_mises", |m: Map| {
        material_from(&m, true).map(MaterialHandle)
    });
    engine.register_get("p_wave_speed", |m: &mut MaterialHandle| m.0.p_wave_speed());
    engine.register_get("young", |m: &mut MaterialHandle| m.0.elastic().young);
    engine.register_get("poisson", |m: &mut MaterialHandle| m.0.elastic().poisson);
    engine.register_get("volumetric", |m: &mut MaterialHandle| -> String {
        m.0.volumetric().name().into()
    });

    let sh = shared.clone();
    engine.register_fn("scene", move |m: Map| -> RResult<SceneHandle> {
        stop_for_params(&sh)?;
        let spec = scene_spec(&m)?;
        let settings = engine_result(spec.solver_settings())?;
        let (cell, gravity, friction, name) = (spec.cell, spec.gravity(), spec.friction, spec.name);
        let mut b = sh
            .try_borrow_mut()
            .or_else(|_| err("scene(#{ … }) cannot be called from inside a step"))?;
        if b.running {
            return err(
                "scene(#{ … }) cannot be called while a scene runs (from an observer, a wall \
                 velocity or a run_until closure): call it after run_until has returned",
            );
        }
        let number = b.scenes.len() + 1;
        match &name {
            Some(n) => {
                if let Some(o) = b.scenes.iter().find(|s| s.name.as_deref() == Some(n)) {
                    return err(format!(
                        "scene {number}: the name `{n}` is already used by scene {}; each scene \
                         needs its own name (it is its output directory)",
                        o.number
                    ));
                }
            }
            None => {
                if let Some(o) = b.scenes.iter().find(|s| s.name.is_none()) {
                    return err(format!(
                        "scene {number} needs a `name`: only one scene of a script may be \
                         unnamed (it writes into the output directory itself), and scene {} is",
                        o.number
                    ));
                }
            }
        }
        let mut s = engine_result(Scene::new(cell, settings))?;
        s.gravity = gravity;
        s.friction = engine_result(crate::error::check_range(
            "friction",
            friction,
            Some((0.0, true)),
            None,
            "",
        ))?;
        // The previous scene is done: flush its output, drop its observers and closures.
        if let Some(prev) = b.scenes.last_mut() {
            if !prev.closed {
                engine_result(prev.close())?;
            }
        }
        b.scenes.push(ScriptScene::new(number, name, s));
        Ok(SceneHandle {
            sh: sh.clone(),
            idx: number - 1,
        })
    });
    let sh = shared.clone();
    engine.register_fn("plot", move |m: Map| {
        stop_for_params(&sh)?;
        plot_run(&sh, m)
    });
    // A packing is the first expensive call of a script: `--params` stops there too.
    let sh = shared.clone();
    engine.register_fn("packing", move |m: Map| {
        stop_for_params(&sh)?;
        packing(m)
    });
}

/// `--params` evaluates the script's top-level code up to its first scene, packing or
/// plot: there it ends the script.
fn stop_for_params(sh: &SharedRef) -> RResult<()> {
    match sh.try_borrow() {
        Ok(b) if b.params_only => crate::script::terminate(crate::script::params::PARAMS_DONE),
        _ => Ok(()),
    }
}

/// What builds a scene: discs, walls, packings, observers, output and run control. A
/// registration table, one call per exposed function, so longer than a function usually is.
fn register_scene_building(engine: &mut Engine) {
    engine.register_fn(
        "add_disc",
        |h: &mut SceneHandle, m: Map| -> RResult<BodyHandle> {
            check_keys(&m, "add_disc(#{ … })", DISC_KEYS)?;
            let center = vec2_req(&m, "center", "add_disc(#{ … })")?;
            let radius = f64_req(&m, "radius", "add_disc(#{ … })")?;
            let velocity = vec2_or(&m, "velocity", Vec2::zeros())?;
            let Some(mat) = m
                .get("material")
                .and_then(|v| v.clone().try_cast::<MaterialHandle>())
            else {
                return err(
                    "add_disc(#{ … }) needs `material`: a value from elastic(…) or von_mises(…)",
                );
            };
            let id = with_scene_mut(&h.sh, h.idx, |s| {
                let mi = match s.materials.iter().position(|x| *x == mat.0) {
                    Some(i) => i,
                    None => s.add_material(mat.0.clone()),
                };
                engine_result(s.add_disc(center, radius, mi, velocity))
            })?;
            Ok(BodyHandle {
                sh: h.sh.clone(),
                scene: h.idx,
                id,
            })
        },
    );
    engine.register_fn(
        "add_wall",
        |h: &mut SceneHandle, m: Map| -> RResult<WallHandle> {
            check_keys(&m, "add_wall(#{ … })", WALL_KEYS)?;
            let point = vec2_req(&m, "point", "add_wall(#{ … })")?;
            let normal = vec2_req(&m, "normal", "add_wall(#{ … })")?;
            let friction = f64_or(&m, "friction", 0.0)?;
            let id = with_scene_mut(&h.sh, h.idx, |s| {
                engine_result(s.add_wall(point, normal, friction))
            })?;
            let w = WallHandle {
                sh: h.sh.clone(),
                scene: h.idx,
                id,
            };
            if let Some(v) = m.get("velocity") {
                set_wall_velocity(&w, v.clone())?;
            }
            Ok(w)
        },
    );
    engine.register_fn(
        "every",
        |h: &mut SceneHandle, interval: Dynamic, f: FnPtr| -> RResult<()> {
            let iv = as_f64(&interval, "every(interval, …)")?;
            if !(iv > 0.0 && iv.is_finite()) {
                return err(format!(
                    "every(interval, …): interval = {iv} s is out of range: allowed (0, inf) s"
                ));
            }
            let t = with_scene(&h.sh, h.idx, |s| s.time)?;
            with_state_mut(&h.sh, h.idx, "add an observer (every)", |st| {
                st.every.push(Every {
                    schedule: crate::run::Schedule {
                        interval: iv,
                        next: t,
                    },
                    f,
                })
            })
        },
    );
    engine.register_fn("run_until", run_until);
    engine.register_fn("record", record);
    engine.register_fn("write_vtk", |h: &mut SceneHandle| {
        with_output(&h.sh, h.idx, |o, s| o.write_vtk(s))
    });
    engine.register_fn("plot", plot);
    engine.register_fn("plot_packing", plot_packing);
    engine.register_fn("history", history_column);
    engine.register_set("progress", |h: &mut SceneHandle, f: FnPtr| {
        with_state_mut(&h.sh, h.idx, "set its progress closure", |st| {
            st.progress = Some(f)
        })
    });
    engine.register_fn(
        "wall",
        |h: &mut SceneHandle, i: i64| -> RResult<WallHandle> {
            let n = with_scene(&h.sh, h.idx, |s| s.walls.len())?;
            if i < 0 || i as usize >= n {
                return err(format!("wall({i}): allowed 0 to {}", n as i64 - 1));
            }
            Ok(WallHandle {
                sh: h.sh.clone(),
                scene: h.idx,
                id: i as usize,
            })
        },
    );
    engine.register_fn(
        "body",
        |h: &mut SceneHandle, i: i64| -> RResult<BodyHandle> {
            let n = with_scene(&h.sh, h.idx, |s| s.bodies.len())?;
            if i < 0 || i as usize >= n {
                return err(format!("body({i}): allowed 0 to {}", n as i64 - 1));
            }
            Ok(BodyHandle {
                sh: h.sh.clone(),
                scene: h.idx,
                id: i as usize,
            })
        },
    );
}

/// What observers read of a scene: its state and measures. A registration table, one call
/// per exposed property, so longer than a function usually is.
fn register_scene_state(engine: &mut Engine) {
    engine.register_get("time", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.time)
    });
    engine.register_get("step", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.step_count as i64)
    });
    engine.register_get("dt", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.step_size.current_dt)
    });
    engine.register_get("retries", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.step_size.retries_total as i64)
    });
    engine.register_get("cell", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.grid.cell)
    });
    engine.register_get("explicit_limit", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.explicit_limit())
    });
    engine.register_get("point_count", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.point_count() as i64)
    });
    engine.register_get("body_count", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.bodies.len() as i64)
    });
    engine.register_get("kinetic_energy", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.kinetic_energy())
    });
    engine.register_get("newton_iters", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.last.newton_iterations as i64)
    });
    engine.register_get("contact_iters", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.last.contact_iterations as i64)
    });
    engine.register_get("mean_stress_yy", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| {
            -crate::analysis::measure::mean_stress(s)[(1, 1)]
        })
    });
    engine.register_get("mean_stress_xx", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| {
            -crate::analysis::measure::mean_stress(s)[(0, 0)]
        })
    });
    engine.register_get("plastic_fraction", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, crate::analysis::measure::plastic_fraction)
    });
    engine.register_get("momentum", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| to_array(s.momentum()))
    });
    engine.register_get("contact_force", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, crate::analysis::measure::body_contact_force)
    });
    engine.register_get("active_contacts", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| s.last.contact.active as i64)
    });
    engine.register_fn(
        "gap",
        |h: &mut SceneHandle, i: i64, j: i64| -> RResult<f64> {
            let n = with_scene(&h.sh, h.idx, |s| s.bodies.len())?;
            for k in [i, j] {
                if k < 0 || k as usize >= n {
                    return err(format!("gap({i}, {j}): bodies are 0 to {}", n as i64 - 1));
                }
            }
            with_scene(&h.sh, h.idx, |s| {
                crate::analysis::measure::boundary_gap(&s.bodies[i as usize], &s.bodies[j as usize])
            })
        },
    );
    engine.register_set(
        "checkpoint_every",
        |h: &mut SceneHandle, v: Dynamic| -> RResult<()> {
            let iv = as_f64(&v, "checkpoint_every")?;
            if !(iv >= 0.0 && iv.is_finite()) {
                return err(format!(
                    "checkpoint_every = {iv} s is out of range: allowed [0, inf) s of simulated \
                     time (0: only on Ctrl-C and when run_until ends)"
                ));
            }
            let t = with_scene(&h.sh, h.idx, |s| s.time)?;
            let mut b = h.sh.try_borrow_mut().or_else(|_| err(BUSY))?;
            b.ckpt.every = Some(iv);
            b.ckpt.next = t + iv;
            Ok(())
        },
    );
    engine.register_set("write_contacts", |h: &mut SceneHandle, on: bool| {
        with_state_mut(&h.sh, h.idx, "change write_contacts", |st| {
            st.write_contacts = on;
            if let Some(o) = st.output.as_mut() {
                o.write_contacts = on;
            }
        })
    });
    engine.register_get("write_contacts", |h: &mut SceneHandle| -> RResult<bool> {
        Ok(h.sh.try_borrow().or_else(|_| err(BUSY))?.scenes[h.idx].write_contacts)
    });
    engine.register_set("vtk_precision", |h: &mut SceneHandle, v: Dynamic| {
        use crate::io::vtk::Precision;
        let p = word::<Precision>(&v, "vtk_precision")?;
        let set = with_state_mut(&h.sh, h.idx, "change vtk_precision", |st| {
            st.vtk_precision = p;
            st.output.as_mut().map(|o| o.set_vtk_precision(p))
        })?;
        engine_result(set.transpose()).map(|_| ())
    });
    engine.register_get("vtk_precision", |h: &mut SceneHandle| -> RResult<String> {
        let b = h.sh.try_borrow().or_else(|_| err(BUSY))?;
        Ok(b.scenes[h.idx].vtk_precision.name().to_string())
    });

    engine.register_get("particle_volume", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, crate::analysis::measure::particle_volume)
    });
    engine.register_get("coordination", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| {
            crate::analysis::measure::coordination(s).non_rattler
        })
    });
    engine.register_get("coordination_all", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| {
            crate::analysis::measure::coordination(s).all
        })
    });
    engine.register_fn(
        "coordination_with",
        |h: &mut SceneHandle, m: Map| -> RResult<Map> { coordination_with(h, m) },
    );
    engine.register_get("rattlers", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, |s| {
            crate::analysis::measure::coordination(s).rattlers as i64
        })
    });
    engine.register_get("mean_max_curvature", |h: &mut SceneHandle| {
        with_scene(&h.sh, h.idx, crate::analysis::measure::mean_max_curvature)
    });
    engine.register_fn("fit_compaction", fit_compaction);
}

/// Walls: velocity, force, travel and geometry.
fn register_walls(engine: &mut Engine) {
    engine.register_set("velocity", |w: &mut WallHandle, v: Dynamic| {
        set_wall_velocity(w, v)
    });
    engine.register_get("velocity", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| to_array(s.walls[w.id].velocity))
    });
    engine.register_get("force", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| to_array(s.walls[w.id].force))
    });
    engine.register_get("normal_force", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| s.walls[w.id].normal_force())
    });
    engine.register_get("travel", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| s.walls[w.id].travel)
    });
    engine.register_get("point", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| to_array(s.walls[w.id].point))
    });
    engine.register_get("normal", |w: &mut WallHandle| {
        with_scene(&w.sh, w.scene, |s| to_array(s.walls[w.id].normal))
    });
    engine.register_get("id", |w: &mut WallHandle| w.id as i64);
}

/// Bodies: their id and per-body measures.
fn register_bodies(engine: &mut Engine) {
    engine.register_get("id", |b: &mut BodyHandle| b.id as i64);
    engine.register_get("center", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| {
            to_array(s.bodies[b.id].center_of_mass())
        })
    });
    engine.register_get("mass", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| s.bodies[b.id].mass())
    });
    engine.register_get("volume", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| s.bodies[b.id].volume())
    });
    engine.register_get("velocity", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| {
            let bd = &s.bodies[b.id];
            to_array(bd.momentum() / bd.mass())
        })
    });
    engine.register_get("mean_stress_yy", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| -s.bodies[b.id].mean_stress()[(1, 1)])
    });
    engine.register_get("extent", |b: &mut BodyHandle| {
        with_scene(&b.sh, b.scene, |s| {
            let (lo, hi) = s.bodies[b.id].bounds();
            to_array(hi - lo)
        })
    });
}

/// A wall velocity is either a constant `[vx, vy]` (m/s) or a closure `|t| [vx, vy]`.
pub(super) fn set_wall_velocity(w: &WallHandle, v: Dynamic) -> RResult<()> {
    if let Some(f) = v.clone().try_cast::<FnPtr>() {
        return with_state_mut(&w.sh, w.scene, "change a wall velocity", |st| {
            st.motions.retain(|(id, _)| *id != w.id);
            st.motions.push((w.id, f));
        });
    }
    let vel = as_vec2(&v, "velocity")?;
    with_state_mut(&w.sh, w.scene, "change a wall velocity", |st| {
        st.motions.retain(|(id, _)| *id != w.id)
    })?;
    with_scene_mut(&w.sh, w.scene, |s| {
        s.walls[w.id].velocity = vel;
        Ok(())
    })
}
