//! `--law`: any scenario under the other law, for side-by-side runs
//! (docs/thesis-reproduction.md's product-law column).
//!
//! The two laws' α gains mean different things (the thesis's φ_α with its
//! σ-norm and integral against the product law's pair force in units of
//! `d`), so a gains table that changes law loses its α gains and runs with
//! the new law's α defaults. Everything else (k, d, γ, β, δ gains, limits,
//! the start, the goal) is kept, so the two runs differ only in the law. A
//! table already on the law asked for is not touched.

use flockmesh_agent::law::Law;

/// The α gains a law override removes: their meaning is the law's.
pub const ALPHA_KEYS: &[&str] = &[
    "c1_alpha", "c2_alpha", "c3_alpha", "h_alpha", "a", "b", "epsilon",
];

/// `text` (a scenario file) with `[gains.uav]` and `[gains.ugv]` set to
/// `law` and their α gains removed (edited as TOML, so comments and
/// layout do not matter). A table that already flies `law` (stated, or
/// for the UGVs inherited from `[gains.uav]`, or the default) is left as
/// it is, so `--law` on a file of that law changes nothing. An absent
/// `[gains.uav]` is created.
pub fn with_law(text: &str, law: Law) -> Result<String, toml::de::Error> {
    let mut doc: toml::Table = text.parse()?;
    let name = law_name(law);
    let gains = doc
        .entry("gains")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let Some(gains) = gains.as_table_mut() {
        gains
            .entry("uav")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let stated = |table: Option<&toml::Value>| {
            table
                .and_then(|t| t.get("law"))
                .and_then(toml::Value::as_str)
                .map(str::to_owned)
        };
        let uav_law = stated(gains.get("uav")).unwrap_or_else(|| law_name(Law::default()).into());
        let ugv_law = stated(gains.get("ugv")).unwrap_or_else(|| uav_law.clone());
        for (kind, current) in [("uav", uav_law), ("ugv", ugv_law)] {
            if current == name {
                continue;
            }
            if let Some(table) = gains.get_mut(kind).and_then(toml::Value::as_table_mut) {
                for key in ALPHA_KEYS {
                    table.remove(*key);
                }
                table.insert("law".into(), toml::Value::String(name.into()));
            }
        }
    }
    Ok(toml::to_string(&doc).expect("a parsed TOML table serialises"))
}

fn law_name(law: Law) -> &'static str {
    match law {
        Law::Thesis => "thesis",
        Law::Flockmesh => "flockmesh",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    #[test]
    fn the_law_is_switched_and_the_alpha_gains_dropped() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/6.1.5-uav-ugv.toml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let thesis = Scenario::from_toml_str(&text, "6.1.5").unwrap();
        let edited = with_law(&text, Law::Flockmesh).unwrap();
        let s = Scenario::from_toml_str(&edited, "6.1.5 --law flockmesh").unwrap();
        for kind in [
            crate::scenario::AgentKind::Uav,
            crate::scenario::AgentKind::Ugv,
        ] {
            let (g, t) = (s.gains(kind), thesis.gains(kind));
            assert_eq!(g.law, Law::Flockmesh);
            assert_eq!(t.law, Law::Thesis);
            // The product law's α defaults; the rest as the file states.
            assert_eq!((g.c1_alpha, g.c2_alpha, g.c3_alpha), (0.5, 3.0, 0.0));
            assert_eq!(
                (g.c1_gamma, g.c2_gamma, g.k, g.d),
                (t.c1_gamma, t.c2_gamma, t.k, t.d)
            );
            assert_eq!(
                (g.c1_beta, g.c1_delta, g.d_obs),
                (t.c1_beta, t.c1_delta, t.d_obs)
            );
        }
        assert_eq!(s.agents(), thesis.agents());
        // And back: the thesis's α defaults (Table 6.1).
        let back =
            Scenario::from_toml_str(&with_law(&edited, Law::Thesis).unwrap(), "back").unwrap();
        assert_eq!(back.gains_uav().c1_alpha, 0.2);
        assert_eq!(back.gains_uav().law, Law::Thesis);
    }

    #[test]
    fn a_file_without_gains_gets_the_law() {
        let text = "[scenario]\nname = \"x\"\n";
        let edited = with_law(text, Law::Thesis).unwrap();
        assert!(edited.contains("law = \"thesis\""), "{edited}");
    }

    #[test]
    fn a_table_that_flies_the_law_is_left_alone() {
        // 6.1.5 states the thesis's law with its own α gains (UGV c3α 0):
        // `--law thesis` keeps them.
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/6.1.5-uav-ugv.toml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let same = Scenario::from_toml_str(&with_law(&text, Law::Thesis).unwrap(), "same").unwrap();
        let thesis = Scenario::from_toml_str(&text, "6.1.5").unwrap();
        assert_eq!(same.gains_uav(), thesis.gains_uav());
        assert_eq!(same.gains_ugv(), thesis.gains_ugv());
        // A UGV table without a law inherits the UAVs' and is left with it.
        let text = "[gains.uav]\nlaw = \"thesis\"\nc1_alpha = 0.3\n[gains.ugv]\nc3_alpha = 0.0\n";
        let edited: toml::Table = with_law(text, Law::Thesis).unwrap().parse().unwrap();
        assert_eq!(edited["gains"]["ugv"]["c3_alpha"].as_float(), Some(0.0));
        assert_eq!(edited["gains"]["uav"]["c1_alpha"].as_float(), Some(0.3));
        // No law at all is the product law's default.
        let text = "[gains.uav]\nc1_alpha = 0.7\n";
        let edited: toml::Table = with_law(text, Law::Flockmesh).unwrap().parse().unwrap();
        assert_eq!(edited["gains"]["uav"]["c1_alpha"].as_float(), Some(0.7));
    }
}
