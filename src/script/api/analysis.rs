//! Packings, coordination and the paper's fits from a script.

use rhai::{Array, Dynamic, Map};

use super::*;
use crate::script::maps::*;

/// `packing(#{ count, d_min, d_max, seed, width, target_fraction, prep_friction })`: a
/// jammed (or, with a low `target_fraction`, looser) random packing of discs with diameters
/// uniform by volume fraction in [d_min, d_max] (m), prepared with grain friction
/// `prep_friction` (-, ≥ 0). Returns #{ discs: [#{ center, radius }], box_min,
/// box_max, fraction }.
pub(super) fn packing(m: Map) -> RResult<Map> {
    use crate::generate::PackingSpec;
    check_keys(&m, "packing(#{ … })", PACKING_KEYS)?;
    let d = PackingSpec::default();
    let width = match m.get("width") {
        Some(v) => Some(as_f64(v, "width")?),
        None => d.width,
    };
    let seed = f64_or(&m, "seed", d.seed as f64)?;
    if seed < 0.0 || seed.fract() != 0.0 {
        return err(format!("`seed` must be a non-negative integer, got {seed}"));
    }
    let spec = PackingSpec {
        count: usize_or(&m, "count", d.count)?,
        d_min: f64_or(&m, "d_min", d.d_min)?,
        d_max: f64_or(&m, "d_max", d.d_max)?,
        seed: seed as u64,
        width,
        target_fraction: f64_or(&m, "target_fraction", d.target_fraction)?,
        prep_friction: f64_or(&m, "prep_friction", d.prep_friction)?,
    };
    let p = engine_result(spec.generate())?;
    let discs: Array = p
        .discs
        .iter()
        .map(|dc| {
            let mut e = Map::new();
            e.insert(
                "center".into(),
                to_array(Vec2::new(dc.center[0], dc.center[1])),
            );
            e.insert("radius".into(), Dynamic::from(dc.radius));
            Dynamic::from(e)
        })
        .collect();
    let mut out = Map::new();
    out.insert("fraction".into(), Dynamic::from(p.packing_fraction()));
    out.insert("discs".into(), Dynamic::from(discs));
    out.insert(
        "box_min".into(),
        to_array(Vec2::new(p.box_min[0], p.box_min[1])),
    );
    out.insert(
        "box_max".into(),
        to_array(Vec2::new(p.box_max[0], p.box_max[1])),
    );
    Ok(out)
}

/// `s.coordination_with(#{ threshold, min_contacts })` → `#{ z, all, rattlers }`: the
/// coordination of the last step with a force threshold relative to the mean contact
/// force (default 1e-3) and the fewest contacts of a non-rattler (default 3 without
/// friction, 2 with), see `analysis::measure::coordination_of`.
pub(super) fn coordination_with(h: &mut SceneHandle, m: Map) -> RResult<Map> {
    use crate::analysis::measure::{self, CoordinationSettings};
    check_keys(
        &m,
        "coordination_with(#{ … })",
        &["threshold", "min_contacts"],
    )?;
    let mut cs = CoordinationSettings::default();
    cs.threshold = f64_or(&m, "threshold", cs.threshold)?;
    if !(cs.threshold >= 0.0 && cs.threshold.is_finite()) {
        return err(format!(
            "coordination_with: threshold = {} is out of range: allowed [0, inf) (a multiple \
             of the mean contact force, -)",
            cs.threshold
        ));
    }
    if let Some(v) = m.get("min_contacts") {
        match v.as_int() {
            Ok(k) if (1..=16).contains(&k) => cs.min_contacts = Some(k as usize),
            _ => {
                return err(format!(
                "coordination_with: min_contacts = {v} is out of range: allowed integers 1 to 16"
            ))
            }
        }
    }
    let c = with_scene(&h.sh, h.idx, |s| measure::coordination_with(s, &cs))?;
    let mut out = Map::new();
    out.insert("z".into(), Dynamic::from(c.non_rattler));
    out.insert("all".into(), Dynamic::from(c.all));
    out.insert("rattlers".into(), Dynamic::from(c.rattlers as i64));
    Ok(out)
}

/// The `free` key of `fit_compaction`: names of the constants to fit (elastic: `f_e`,
/// `f_g`, `p_c`, `c1`, `c2`, default `["f_e", "f_g"]` as `ElasticFitSpec::paper`;
/// plastic: `alpha`, `f_ep`, `f_gp`, `c1p`, `c2p`, default `["alpha"]`), the others held.
pub(super) fn fit_free_keys(
    m: &Map,
    plastic: bool,
) -> RResult<(
    Vec<crate::analysis::ElasticParam>,
    Vec<crate::analysis::PlasticParam>,
)> {
    use crate::analysis::{ElasticParam, PlasticParam};
    let names: Vec<String> = match m.get("free") {
        None if plastic => vec!["alpha".into()],
        None => vec!["f_e".into(), "f_g".into()],
        Some(v) => v
            .clone()
            .into_typed_array::<rhai::ImmutableString>()
            .or_else(|_| err("`free` must be an array of constant names, e.g. [\"f_e\", \"c1\"]"))?
            .into_iter()
            .map(|s| s.to_string())
            .collect(),
    };
    let (mut el, mut pl) = (Vec::new(), Vec::new());
    for n in &names {
        let known = if plastic {
            PlasticParam::from_name(n).map(|k| pl.push(k))
        } else {
            ElasticParam::from_name(n).map(|k| el.push(k))
        };
        if known.is_none() {
            let allowed: Vec<&str> = if plastic {
                PlasticParam::ALL.iter().map(|k| k.name()).collect()
            } else {
                ElasticParam::ALL.iter().map(|k| k.name()).collect()
            };
            return err(format!(
                "fit_compaction: `free` has `{n}`; allowed for the {} model: {}",
                if plastic { "plastic" } else { "elastic" },
                allowed.join(", ")
            ));
        }
    }
    Ok((el, pl))
}

/// `s.fit_compaction(#{ file, young, poisson [, yield_stress, hardening, f_e, f_g, p_c, c1,
/// c2] })`: fits the paper's compaction models to the recorded `packing_fraction`,
/// `stress` and `coordination` columns and writes the report (RON) to `file` in the
/// output directory, and as JSON beside it (`fit.json`). Elastic (no `yield_stress`):
/// jamming, Eq. 6 constants (`free`, default fE and fG) and the Eq. 17 exponent. Plastic: α of Eq. 11 with the elastic constants given (default: the paper's).
/// Returns a map with the fitted values, and `model_phi`/`model_stress`/`paper_stress`
/// arrays (the fitted and the paper's model on the recorded Φ beyond jamming) to plot.
pub(super) fn fit_compaction(h: &mut SceneHandle, m: Map) -> RResult<Map> {
    use crate::analysis::{CompactionCurve, ElasticFitSpec, ElasticModel, FitReport};
    check_keys(&m, "fit_compaction(#{ … })", FIT_KEYS)?;
    let file = m
        .get("file")
        .map(|v| v.to_string())
        .unwrap_or_else(|| "fit.ron".into());
    let young = f64_req(&m, "young", "fit_compaction(#{ … })")?;
    let poisson = f64_req(&m, "poisson", "fit_compaction(#{ … })")?;
    let mut em = ElasticModel::paper(young, poisson);
    em.f_e = f64_or(&m, "f_e", em.f_e)?;
    em.f_g = f64_or(&m, "f_g", em.f_g)?;
    em.p_c = f64_or(&m, "p_c", em.p_c)?;
    em.c1 = f64_or(&m, "c1", em.c1)?;
    em.c2 = f64_or(&m, "c2", em.c2)?;
    let plastic = match m.get("yield_stress") {
        Some(v) => Some((as_f64(v, "yield_stress")?, f64_or(&m, "hardening", 0.0)?)),
        None => None,
    };
    let free = fit_free_keys(&m, plastic.is_some())?;
    let tie_to_jamming = match m.get("tie_to_jamming") {
        Some(v) => v
            .as_bool()
            .or_else(|_| err("`tie_to_jamming` must be true or false"))?,
        None => true,
    };
    let curve = with_output(&h.sh, h.idx, |o, _| {
        Ok(CompactionCurve {
            phi: o.column("packing_fraction")?,
            stress: o.column("stress")?,
            coordination: o.column("coordination")?,
            plastic_fraction: o.column("plastic_fraction").ok(),
        })
    })?;
    let rep = match plastic {
        None => {
            let spec = ElasticFitSpec {
                free: free.0,
                initial: em,
                tie_to_jamming,
            };
            engine_result(FitReport::elastic_with(&curve, &spec))?
        }
        Some((sy, hh)) => engine_result(FitReport::plastic_with(&curve, &em, sy, hh, &free.1))?,
    };
    let out_file = file.clone();
    let rep2 = rep.clone();
    with_output(&h.sh, h.idx, move |o, _| {
        rep2.save(o.path_inside(&out_file)?)
    })?;
    Ok(fit_results(&rep, &curve, young, poisson, plastic))
}

/// The map that `fit_compaction` returns: the jamming point, the fitted constants with
/// their standard errors, and the fitted and the paper's model on the recorded Φ beyond
/// jamming (`model_curves`); `plastic`: (σ_y, hardening) of a plastic fit.
fn fit_results(
    rep: &crate::analysis::FitReport,
    curve: &crate::analysis::CompactionCurve,
    young: f64,
    poisson: f64,
    plastic: Option<(f64, f64)>,
) -> Map {
    let mut out = Map::new();
    let put = |out: &mut Map, k: &str, v: f64| {
        out.insert(k.into(), Dynamic::from(v));
    };
    let (model_phi, model_stress, paper_stress) = match rep.jamming {
        Some(j) => {
            put(&mut out, "phi_c", j.phi_c);
            put(&mut out, "sigma_c", j.sigma_c);
            out.insert("jamming_index".into(), Dynamic::from(j.index as i64));
            model_curves(rep, curve, &j, young, poisson, plastic)
        }
        None => (Array::new(), Array::new(), Array::new()),
    };
    if let Some(z) = rep.z_c {
        put(&mut out, "z_c", z);
    }
    if let Some(c) = rep.coordination {
        put(&mut out, "z_exponent", c.exponent);
        put(&mut out, "z_exponent_std_error", c.exponent_std_error);
        put(&mut out, "z_amplitude", c.amplitude);
    }
    if let Some(f) = &rep.elastic {
        put(&mut out, "f_e", f.model.f_e);
        put(&mut out, "f_g", f.model.f_g);
        put(&mut out, "p_c", f.model.p_c);
        put(&mut out, "c1", f.model.c1);
        put(&mut out, "c2", f.model.c2);
        put(&mut out, "rms_relative", f.rms_relative);
    }
    if let Some(f) = &rep.plastic {
        put(&mut out, "alpha", f.model.alpha);
        put(&mut out, "rms_relative", f.rms_relative);
    }
    // Standard errors of the fitted constants (`<name>_std_error`, 0 when held).
    for c in rep
        .elastic
        .iter()
        .map(|f| &f.fit)
        .chain(rep.plastic.iter().map(|f| &f.fit))
        .flat_map(|f| &f.constants)
    {
        put(&mut out, &format!("{}_std_error", c.name), c.std_error);
    }
    out.insert("model_phi".into(), Dynamic::from(model_phi));
    out.insert("model_stress".into(), Dynamic::from(model_stress));
    out.insert("paper_stress".into(), Dynamic::from(paper_stress));
    out
}

/// The fitted model's stress (NaN without a fit) and the paper's (plastic with the
/// paper's elastic constants when `plastic` gives (σ_y, hardening), else elastic) at each
/// recorded Φ after jamming point `j`, with Z from the fitted Eq. 17 law when there is
/// one: (Φ, fitted, paper).
fn model_curves(
    rep: &crate::analysis::FitReport,
    curve: &crate::analysis::CompactionCurve,
    j: &crate::analysis::Jamming,
    young: f64,
    poisson: f64,
    plastic: Option<(f64, f64)>,
) -> (Array, Array, Array) {
    use crate::analysis::{ElasticModel, PlasticModel};
    let (mut model_phi, mut model_stress, mut paper_stress) =
        (Array::new(), Array::new(), Array::new());
    let law = rep.coordination.map(|c| c.law());
    let fitted_e = rep.elastic.as_ref().map(|f| f.model);
    let fitted_p = rep.plastic.as_ref().map(|f| f.model);
    let paper_p = plastic.map(|(sy, hh)| {
        PlasticModel::from_elastic(ElasticModel::paper(young, poisson), sy, hh, j.phi_c)
    });
    for k in (j.index + 1)..curve.phi.len() {
        let phi = curve.phi[k];
        // Z from the fitted Eq. 17 law when there is one, else the recorded Z.
        let z = law.map(|l| l.z(phi)).unwrap_or(curve.coordination[k]);
        let fitted = match (fitted_e, fitted_p) {
            (Some(e), _) => e.stress(phi, z),
            (None, Some(p)) => p.stress(phi, z),
            _ => f64::NAN,
        };
        let paper = match paper_p {
            Some(p) => p.stress(phi, z),
            None => ElasticModel::paper(young, poisson).stress(phi, z),
        };
        model_phi.push(Dynamic::from(phi));
        model_stress.push(Dynamic::from(fitted));
        paper_stress.push(Dynamic::from(paper));
    }
    (model_phi, model_stress, paper_stress)
}
