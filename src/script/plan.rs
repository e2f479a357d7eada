//! The effects plan as `--plan` and run.ron show it.

use super::ScriptScene;
use crate::scene::Scene;

pub(in crate::script) fn plan_details(s: &Scene) -> Vec<(String, String)> {
    let mut d = s.plan().describe();
    let nodes_est: usize = s
        .bodies
        .iter()
        .map(|b| {
            let (lo, hi) = b.bounds();
            let w = ((hi - lo) / s.grid.cell).add_scalar(4.0);
            (w.x * w.y * 0.8) as usize
        })
        .sum();
    d.push(("bodies".into(), s.bodies.len().to_string()));
    d.push(("material points".into(), s.point_count().to_string()));
    d.push(("grid nodes (estimate)".into(), nodes_est.to_string()));
    d.push(("walls".into(), s.walls.len().to_string()));
    d.push(("cell (m)".into(), format!("{:e}", s.grid.cell)));
    d.push(("dt (s)".into(), format!("{:e}", s.settings.dt)));
    d.push((
        "dt / explicit limit cell/c_p".into(),
        format!("{:.2}", s.settings.dt / s.explicit_limit()),
    ));
    d.push((
        "theta".into(),
        match s.settings.theta {
            Some(t) => format!("{t}"),
            None => format!("auto: {:.4} at dt", s.theta_at(s.settings.dt)),
        },
    ));
    d.push(("dt_min (s)".into(), format!("{:e}", s.settings.dt_floor())));
    for w in s.check() {
        d.push(("warning".into(), w));
    }
    d
}

/// Prints the plan (for `--plan`).
pub(in crate::script) fn print_plan(st: &ScriptScene, estimate_steps: Option<f64>) {
    let s = &st.scene;
    if st.name.is_some() || st.number > 1 {
        println!("mpmcd plan ({})", st.label());
    } else {
        println!("mpmcd plan");
    }
    println!(
        "  stages: {}",
        s.plan()
            .stages()
            .iter()
            .map(|x| x.name())
            .collect::<Vec<_>>()
            .join(" → ")
    );
    for (k, v) in plan_details(s) {
        println!("  {k:36} {v}");
    }
    if let Some(n) = estimate_steps {
        println!("  {:36} {}", "steps (estimate)", n.round());
    }
}
