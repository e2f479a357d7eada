//! Tests of the settings, their table and the reference table in docs/scripting.md.

mod spec {
    use super::super::*;

    #[test]
    fn the_spec_of_the_default_settings_gives_them_back() {
        let d = SolverSettings::default();
        let spec = SceneSpec::from_settings(None, 0.01, &d, Vec2::new(0.0, -9.81), 0.3);
        let back = spec.solver_settings().unwrap();
        // The two structs hold the same values: their serialisations agree.
        assert_eq!(
            serde_json::to_string(&back).unwrap(),
            serde_json::to_string(&d).unwrap()
        );
        assert_eq!(spec.gravity(), Vec2::new(0.0, -9.81));
    }

    #[test]
    fn every_key_is_a_field_of_the_spec_and_every_field_a_key() {
        let json = serde_json::to_value(SceneSpec::default()).unwrap();
        let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
        for k in KEYS {
            assert!(
                fields.iter().any(|f| *f == k.name),
                "{} is no field",
                k.name
            );
        }
        for f in fields {
            assert!(key(f).is_some(), "field {f} is not in KEYS");
        }
    }

    #[test]
    fn the_default_spec_passes_its_checks_and_each_bound_is_enforced() {
        let mut s = SceneSpec::default();
        s.cell = 0.01;
        s.check().unwrap();
        // Each numeric key just outside its bounds is refused, with its name.
        for k in KEYS {
            for (bound, below) in [(k.lo, true), (k.hi, false)] {
                let Some((b, closed)) = bound else { continue };
                let step = if b == 0.0 { 1e-9 } else { b.abs() * 1e-9 };
                let bad = match (closed, below) {
                    (true, true) => b - step,
                    (true, false) => b + step,
                    (false, _) => b,
                };
                let mut json = serde_json::to_value(&s).unwrap();
                json[k.name] = if matches!(k.kind, Kind::Count) {
                    serde_json::json!((b + if below { -1.0 } else { 1.0 }).max(0.0) as u64)
                } else {
                    serde_json::json!(bad)
                };
                let Ok(t) = serde_json::from_value::<SceneSpec>(json) else {
                    continue;
                };
                let e = t.check().expect_err(k.name).to_string();
                assert!(e.contains(k.name), "{e}");
            }
        }
    }

    #[test]
    fn unknown_keys_are_refused() {
        let r = serde_json::from_str::<SceneSpec>(r#"{"cell": 0.01, "dtt": 1e-5}"#);
        assert!(r.unwrap_err().to_string().contains("dtt"));
        let s: SceneSpec =
            serde_json::from_str(r#"{"cell": 0.01, "theta": "auto", "kinematics": "finite"}"#)
                .unwrap();
        assert_eq!(s.theta, None);
        assert_eq!(s.kinematics, Kinematics::Finite);
        assert!(serde_json::from_str::<SceneSpec>(r#"{"kinematics": "big"}"#).is_err());
    }

    #[test]
    fn a_spacing_between_quarter_cells_is_refused() {
        let mut s = SceneSpec {
            cell: 0.01,
            ..SceneSpec::default()
        };
        s.body_contact_spacing = 0.3;
        assert!(s.check().unwrap_err().to_string().contains("quarter"));
        s.body_contact_spacing = 0.5;
        assert_eq!(s.solver_settings().unwrap().contact.body_marker_spacing, 2);
    }
}

mod docs_table {
    /// docs/scripting.md holds [`super::super::markdown_table`] verbatim between two markers, so
    /// the reference a user reads is the table the engine checks against.
    /// `MPMCD_BLESS=1` writes the table into the file.
    #[test]
    fn the_scripting_reference_holds_the_settings_table() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scripting.md");
        let text = std::fs::read_to_string(path).unwrap();
        let (begin, end) = ("<!-- scene keys: begin -->\n", "<!-- scene keys: end -->");
        let a = text.find(begin).expect("begin marker") + begin.len();
        let b = text.find(end).expect("end marker");
        let table = super::super::markdown_table();
        if std::env::var_os("MPMCD_BLESS").is_some() {
            std::fs::write(path, format!("{}{table}{}", &text[..a], &text[b..])).unwrap();
            return;
        }
        assert_eq!(
            &text[a..b],
            table,
            "docs/scripting.md's scene-key table differs from settings::KEYS \
             (MPMCD_BLESS=1 cargo test --lib docs_table rewrites it)"
        );
    }
}
