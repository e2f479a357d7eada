// Uniaxial compaction of an assembly of soft discs (paper §4, Figs. 2–5).
// Discs with diameters uniform by volume fraction in [d_min, d_max] are packed at random
// in a box; the top wall moves down at `speed`, the others are fixed. No friction, no
// gravity. All units SI (m, s, Pa); forces per metre of thickness.
//
//   mpmcd scripts/compaction.rhai
//   mpmcd scripts/compaction.rhai --set material=plastic --set H=1e6
//   mpmcd scripts/compaction.rhai --set compare=true
//
// With `compare=true` it runs four scenes from the same packing, one after another, each
// in its own folder (elastic/, H0/, H1/, H3/): elastic and von Mises with σy =
// `yield_stress` and H = 0, 1, 3 MPa (`material` and `H` are then unused), and draws
// their curves together in phi_sigma_materials.png (Fig. 3b) and plastic_fraction.png.
// Every run draws its final packing coloured by von Mises stress in final_packing.png
// (Fig. 2).

let count = param("count", 300);
let d_min = param("d_min", 2.0e-3);        // smallest diameter (m)
let d_max = param("d_max", 4.0e-3);        // largest diameter (m)
let seed = param("seed", 1);
let material = param("material", "elastic"); // "elastic" | "plastic"
let E = param("E", 10.0e6);                // Young's modulus (Pa)
let nu = param("nu", 0.45);
let rho = param("rho", 1000.0);            // density (kg/m³)
let yield_stress = param("yield_stress", 0.4e6); // (Pa), plastic only
let H = param("H", 1.0e6);                 // hardening modulus (Pa), plastic only
let speed = param("speed", 2.0);           // top wall speed (m/s)
let friction = param("friction", 0.0);     // Coulomb coefficient, discs and walls
let phi_start = param("phi_start", 0.9);   // packing stops at jamming or at this fraction
let prep_friction = param("prep_friction", 0.0); // grain friction of the preparation (-, ≥ 0)
let phi_max = param("phi_max", 0.97);      // final packing fraction
let cells = param("cells", 12.0);          // cells across the mean diameter
let wall_step = param("wall_step", 0.2);  // top-wall travel per step (cells), sets the default dt
let dt_ratio = param("dt_ratio", 0.0);    // if > 0: dt = dt_ratio × the explicit limit instead
if d_min <= 0.0 || d_max < d_min {
    throw `d_min = ${d_min} m and d_max = ${d_max} m: need 0 < d_min <= d_max`;
}
if dt_ratio < 0.0 {
    throw `dt_ratio = ${dt_ratio}: allowed >= 0 (time step over the explicit limit; 0: from wall_step)`;
}
if wall_step <= 0.0 {
    throw `wall_step = ${wall_step}: allowed > 0 (cells of top-wall travel per step)`;
}
if speed <= 0.0 {
    throw `speed = ${speed}: allowed > 0 (m/s)`;
}
// Time step (s). Default: the top wall travels `wall_step` cells per step, dt =
// wall_step · cell / speed, so a slow wall gets a long step and the run takes about as
// many steps at any speed (0.2 cells: 24 µs at 2 m/s, 19.5× the explicit limit cell/c_p;
// 2.4 ms at 0.02 m/s). The implicit scheme with the automatic θ is stable and accurate
// far beyond the explicit limit (docs/accuracy.md, "Time-step independence").
// `dt_ratio` > 0 sets dt = dt_ratio · cell/c_p instead, c_p = sqrt(E(1−ν)/(ρ(1+ν)(1−2ν)))
// the P-wave speed. (Out-of-range E, ν, ρ or cells leave the default at 5 µs so that
// the engine's own check names the bad parameter.)
let valid = E > 0.0 && rho > 0.0 && nu > -1.0 && nu < 0.5 && cells > 0.0;
let c_p = if valid { (E * (1.0 - nu) / (rho * (1.0 + nu) * (1.0 - 2.0 * nu))).sqrt() } else { 0.0 };
// Number-mean diameter of the d⁻² law: ⟨d⟩ = ln(d_max/d_min) / (1/d_min − 1/d_max).
let d_mean = if d_max > d_min { (d_max / d_min).ln() / (1.0 / d_min - 1.0 / d_max) } else { d_min };
let dt_default = if !valid { 5.0e-6 } else if dt_ratio > 0.0 { dt_ratio * d_mean / cells / c_p } else { wall_step * d_mean / cells / speed };
let dt = param("dt", dt_default);
let vtk_every = param("vtk_every", 0.02);  // packing-fraction interval between snapshots; 0: final state only
let vtk_precision = param("vtk_precision", "float32"); // VTK float type: "float32" | "float64"
let force_chains = param("force_chains", false); // also write contacts.pvd and force_chains.pvd
let compare = param("compare", false);     // the four materials of Figs. 3–5
let contact_solver = param("contact_solver", "auto"); // "auto" | "nlgs" | "newton" | "mprgp"
let body_contact = param("body_contact", "one_way"); // "one_way" | "two_way": which bodies' markers carry contacts
// Contact markers between bodies every half cell under walls slower than 1 m/s: with one
// per cell, slow compactions let grains pass into each other (docs/decisions.md, "Slow
// walls: grains pass into each other with one contact per cell").
let spacing_default = if speed < 1.0 { 0.5 } else { 1.0 };
let body_contact_spacing = param("body_contact_spacing", spacing_default); // cells between contact markers (0.25 to 2)

if material != "plastic" && material != "elastic" {
    throw `material = "${material}": allowed "elastic" or "plastic"`;
}
// The runs: one unnamed scene (output in the run's folder), or the four of Figs. 3–5.
let runs = if compare {
    [
        #{ name: "elastic", label: "elastic", plastic: false, H: 0.0 },
        #{ name: "H0", label: "H = 0 MPa", plastic: true, H: 0.0 },
        #{ name: "H1", label: "H = 1 MPa", plastic: true, H: 1.0e6 },
        #{ name: "H3", label: "H = 3 MPa", plastic: true, H: 3.0e6 },
    ]
} else if material == "plastic" {
    [#{ label: `plastic, H = ${H / 1.0e6} MPa`, plastic: true, H: H }]
} else {
    [#{ label: "elastic", plastic: false, H: 0.0 }]
};

// One packing for every run: the materials start from the same grains.
let p = packing(#{ count: count, d_min: d_min, d_max: d_max, seed: seed, target_fraction: phi_start,
                  prep_friction: prep_friction });
let lo = p.box_min;
let hi = p.box_max;
let width = hi[0] - lo[0];
let h0 = hi[1] - lo[1];
let phi0 = p.fraction;
if phi_max <= phi0 {
    throw `phi_max = ${phi_max} is not above the starting packing fraction ${phi0}`;
}
if phi_max >= 1.0 {
    throw `phi_max = ${phi_max}: allowed (start fraction, 1)`;
}

// Curves of all runs, for the comparison plots.
let phi_sigma = [];
let fp_curves = [];
let elastic_fit = ();
for run in runs {
    let H = run.H;
    let label = run.label;
    let mat = if run.plastic {
        von_mises(#{ young: E, poisson: nu, density: rho, yield_stress: yield_stress, hardening: H })
    } else {
        elastic(#{ young: E, poisson: nu, density: rho })
    };
    let settings = #{ cell: d_mean / cells, dt: dt, friction: friction, contact_solver: contact_solver,
                      body_contact: body_contact, body_contact_spacing: body_contact_spacing };
    if compare {
        settings.name = run.name;
    }
    let s = scene(settings);
    s.vtk_precision = vtk_precision;
    s.write_contacts = force_chains;
    for d in p.discs {
        s.add_disc(#{ center: d.center, radius: d.radius, material: mat });
    }
    let bottom = s.add_wall(#{ point: [0.0, lo[1]], normal: [0.0, 1.0], friction: friction });
    let top = s.add_wall(#{ point: [0.0, hi[1]], normal: [0.0, -1.0], friction: friction });
    s.add_wall(#{ point: [lo[0], 0.0], normal: [1.0, 0.0], friction: friction });
    s.add_wall(#{ point: [hi[0], 0.0], normal: [-1.0, 0.0], friction: friction });
    top.velocity = [0.0, -speed];

    let prefix = if compare { `${run.name}: ` } else { "" };
    s.progress = |st| {
        let f = st.particle_volume / (width * (top.point[1] - bottom.point[1]));
        #{ fraction: (f - phi0) / (phi_max - phi0),
           message: `${prefix}Φ = ${(f * 1000.0).round() / 1000.0}, σ = ${(bottom.normal_force / width / 1000.0).round()} kPa` }
    };
    s.every(dt, |st| {
        let h = top.point[1] - bottom.point[1];
        st.record(#{
            packing_fraction: st.particle_volume / (width * h),
            stress: bottom.normal_force / width,
            stress_top: top.normal_force / width,
            strain: (h / h0).ln(),
            coordination: st.coordination,
            mean_max_curvature: st.mean_max_curvature,
            plastic_fraction: st.plastic_fraction,
        });
    });
    if vtk_every > 0.0 {
        s.every(vtk_every * h0 / phi0 / speed, |st| st.write_vtk());
    }
    s.run_until(|st| st.particle_volume / (width * (top.point[1] - bottom.point[1])) >= phi_max);
    s.write_vtk();
    // The final packing as in Fig. 2: each particle's outline filled by its mean von
    // Mises stress.
    let phi_end = s.particle_volume / (width * (top.point[1] - bottom.point[1]));
    s.plot_packing(#{ file: "final_packing.png",
                      title: `Final packing (${label}), Φ = ${(phi_end * 1000.0).round() / 1000.0}` });

    // ---- Post-processing: the paper's models fitted to this run, and its figures.
    let phi = s.history("packing_fraction");
    let sig = s.history("stress");
    let z = s.history("coordination");
    let kappa = s.history("mean_max_curvature");
    let fit = if run.plastic {
        // The paper's procedure (§4): the plastic fit keeps the elastic constants fixed,
        // those fitted to the elastic run when there is one, else the paper's.
        let fm = #{ file: "fit.ron", young: E, poisson: nu, yield_stress: yield_stress, hardening: H };
        if elastic_fit != () {
            fm.f_e = elastic_fit.f_e;
            fm.f_g = elastic_fit.f_g;
            fm.p_c = elastic_fit.p_c;
            fm.c1 = elastic_fit.c1;
            fm.c2 = elastic_fit.c2;
        }
        s.fit_compaction(fm)
    } else {
        s.fit_compaction(#{ file: "fit.ron", young: E, poisson: nu })
    };
    if !run.plastic && "f_e" in fit {
        elastic_fit = fit;
    }
    s.plot(#{ file: "phi_sigma.png", title: "Packing fraction against applied stress (Fig. 3b)",
              x_label: "applied stress σ (Pa)", y_label: "packing fraction Φ",
              series: [#{ label: label, x: sig, y: phi }] });
    s.plot(#{ file: "curvature.png", title: "Mean maximum particle curvature (Fig. 3a)",
              x_label: "applied stress σ (Pa)", y_label: "κ·⟨d⟩",
              series: [#{ label: label, x: sig, y: kappa }] });
    if "phi_c" in fit {
        let pc = fit.phi_c;
        let sc = fit.sigma_c;
        let ds = [];
        for x in sig { ds.push(x - sc); }
        let dm = [];
        for x in fit.model_stress { dm.push(x - sc); }
        let dp = [];
        for x in fit.paper_stress { dp.push(x - sc); }
        s.plot(#{ file: "excess_stress.png", title: "Excess stress beyond jamming (Fig. 4)",
                  x_label: "packing fraction Φ", y_label: "σ − σc (Pa)",
                  series: [#{ label: label, x: phi, y: ds, style: "markers" },
                           #{ label: "model, fitted constants", x: fit.model_phi, y: dm },
                           #{ label: "model, paper's constants", x: fit.model_phi, y: dp, style: "dashed" }] });
        if "z_c" in fit {
            let zc = fit.z_c;
            let dphi = [];
            let dz = [];
            for i in 0..phi.len() {
                if phi[i] > pc && z[i] > zc { dphi.push(phi[i] - pc); dz.push(z[i] - zc); }
            }
            if dphi.len() > 1 {
                let half = [];
                let a = dz[dz.len() - 1] / dphi[dphi.len() - 1].sqrt();
                for x in dphi { half.push(a * x.sqrt()); }
                s.plot(#{ file: "coordination.png", title: "Excess coordination (Fig. 5, Eq. 17)",
                          x_label: "Φ − Φc", y_label: "Z − Zc", log_x: true, log_y: true,
                          series: [#{ label: label, x: dphi, y: dz, style: "markers" },
                                   #{ label: "slope 1/2", x: dphi, y: half, style: "dashed" }] });
            }
        }
        print(`${prefix}jamming Φc = ${pc}, σc = ${sc} Pa; Z exponent ${fit.z_exponent ?? "n/a"}`);
    }
    phi_sigma.push(#{ label: label, x: sig, y: phi });
    if run.plastic {
        fp_curves.push(#{ label: label, x: phi, y: s.history("plastic_fraction") });
    }
}

if compare {
    plot(#{ file: "phi_sigma_materials.png",
            title: `Packing fraction against applied stress (Fig. 3b): E = ${E / 1.0e6} MPa, σy = ${yield_stress / 1.0e6} MPa`,
            x_label: "applied stress σ (Pa)", y_label: "packing fraction Φ",
            series: phi_sigma });
    // Eq. 11 with the paper's α = 2.5 and Φc = 0.8, for reference.
    let pf = [];
    let pl = [];
    for i in 0..=40 {
        let f = 0.8 + (phi_max - 0.8) * i / 40.0;
        pf.push(f);
        pl.push(2.5 * (f / 0.8).ln());
    }
    fp_curves.push(#{ label: "Eq. 11, paper's α = 2.5, Φc = 0.8", x: pf, y: pl, style: "dashed" });
    plot(#{ file: "plastic_fraction.png", title: "Plastic volume fraction (Eq. 11)",
            x_label: "packing fraction Φ", y_label: "plastic fraction fp",
            series: fp_curves });
}
