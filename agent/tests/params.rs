//! Gains: defaults, derivations, overrides and refusals.

use approx::assert_relative_eq;
use flockmesh_agent::law::{GainsConfig, NavigationForm, ParamError};

fn resolve_toml(text: &str) -> Result<flockmesh_agent::law::Gains, String> {
    let cfg: GainsConfig = toml::from_str(text).map_err(|e| e.to_string())?;
    cfg.resolve().map_err(|e| e.to_string())
}

#[test]
fn table_6_1_defaults_and_derivations() {
    let g = GainsConfig::thesis().resolve().unwrap();
    assert_eq!(
        (g.c1_alpha, g.c3_alpha, g.c1_gamma, g.k, g.h_alpha),
        (0.2, 0.09, 0.25, 7.0, 0.2)
    );
    assert_eq!((g.a, g.b, g.epsilon, g.d), (5.0, 5.0, 0.1, 0.5));
    assert_eq!((g.c1_beta, g.c2_gamma, g.c1_delta), (0.3, 0.2, 0.0));
    assert_eq!((g.h_beta, g.ratio), (0.9, 0.8));
    // c2 = 2√c1: 2√0.2 = 0.8944272, 2√0.3 = 1.0954451.
    assert_relative_eq!(g.c2_alpha, 0.894_427_191, epsilon = 1e-9);
    assert_relative_eq!(g.c2_beta, 1.095_445_115, epsilon = 1e-9);
    // r = k·d = 3.5, d_obs = ratio·d = 0.4, r_obs = k·d_obs = 2.8.
    assert_relative_eq!(g.r, 3.5, epsilon = 1e-12);
    assert_relative_eq!(g.d_obs, 0.4, epsilon = 1e-12);
    assert_relative_eq!(g.r_obs, 2.8, epsilon = 1e-12);
    assert_eq!(g.navigation, NavigationForm::Linear);
    assert_eq!(g.adaptive_decay, None);
}

#[test]
fn derivations_follow_the_given_values() {
    // The thesis's c2α = 2√c1α; the product law keeps its own c2α.
    let g = resolve_toml(
        "law = \"thesis\"\nc1_alpha = 0.49\nc1_beta = 1.0\nd = 0.8\nk = 5\nratio = 0.5",
    )
    .unwrap();
    assert_relative_eq!(g.c2_alpha, 1.4, epsilon = 1e-12); // 2√0.49
    assert_eq!(resolve_toml("c1_alpha = 0.49").unwrap().c2_alpha, 3.0);
    assert_relative_eq!(g.c2_beta, 2.0, epsilon = 1e-12); // 2√1
    assert_relative_eq!(g.r, 4.0, epsilon = 1e-12); // 5·0.8
    assert_relative_eq!(g.d_obs, 0.4, epsilon = 1e-12); // 0.5·0.8
    assert_relative_eq!(g.r_obs, 2.0, epsilon = 1e-12); // 5·0.4
                                                        // c2γ is not derived from c1γ: it stays at the ROS config's 0.2.
    let g = resolve_toml("c1_gamma = 1.0").unwrap();
    assert_eq!(g.c2_gamma, 0.2);
}

#[test]
fn explicit_values_override_derivations() {
    // Thesis Table 6.4: d 0.9, ratio 0.8 and d_obs 0.8: the explicit d_obs
    // wins over ratio·d = 0.72; r_obs = k·d_obs = 5.6.
    let g = resolve_toml("d = 0.9\nratio = 0.8\nd_obs = 0.8").unwrap();
    assert_eq!(g.d_obs, 0.8);
    assert_relative_eq!(g.r_obs, 5.6, epsilon = 1e-12);
    assert_relative_eq!(g.r, 6.3, epsilon = 1e-12);
    let g = resolve_toml("c2_alpha = 0.1\nc2_beta = 0.3\nr = 2.0\nr_obs = 1.0").unwrap();
    assert_eq!((g.c2_alpha, g.c2_beta, g.r, g.r_obs), (0.1, 0.3, 2.0, 1.0));
    let g = resolve_toml("navigation = \"sigma\"\nadaptive_decay = 0.3").unwrap();
    assert_eq!(g.navigation, NavigationForm::Sigma);
    assert_eq!(g.adaptive_decay, Some(0.3));
}

#[test]
fn refusals_name_field_and_value() {
    let cases = [
        ("h_alpha = 1.2", "h_alpha = 1.2: must be in (0, 1)"),
        ("h_beta = 0.0", "h_beta = 0: must be in (0, 1)"),
        ("a = 6.0", "a = 6: must be <= b = 5 (0 < a <= b)"),
        ("a = 0.0\nb = 0.0", "a = 0: must be finite and > 0"),
        ("epsilon = 0.0", "epsilon = 0: must be finite and > 0"),
        ("c1_alpha = -1.0", "c1_alpha = -1: must be finite and >= 0"),
        ("c3_alpha = inf", "c3_alpha = inf: must be finite and >= 0"),
        ("c2_gamma = nan", "c2_gamma = NaN: must be finite and >= 0"),
        ("d = -0.5", "d = -0.5: must be finite and > 0"),
        // r = k·d = 1·0.5 is not beyond d.
        ("k = 1.0", "r = 0.5: must be greater than d = 0.5"),
        ("r = 0.3", "r = 0.3: must be greater than d = 0.5"),
        (
            "r_obs = 0.2",
            "r_obs = 0.2: must be greater than d_obs = 0.4",
        ),
        (
            "adaptive_decay = 1.5",
            "adaptive_decay = 1.5: must be in [0, 1)",
        ),
    ];
    for (toml_text, message) in cases {
        assert_eq!(
            resolve_toml(toml_text).unwrap_err(),
            message,
            "for {toml_text:?}"
        );
    }
    let err = GainsConfig {
        h_alpha: Some(1.2),
        ..GainsConfig::thesis()
    }
    .resolve()
    .unwrap_err();
    assert_eq!(
        err,
        ParamError::Invalid {
            field: "h_alpha",
            value: 1.2,
            requirement: "must be in (0, 1)".into()
        }
    );
}

#[test]
fn unknown_key_is_refused() {
    let err = toml::from_str::<GainsConfig>("c1_alfa = 0.2").unwrap_err();
    assert!(err.to_string().contains("unknown field `c1_alfa`"), "{err}");
    let err = toml::from_str::<GainsConfig>("navigation = \"spiral\"").unwrap_err();
    assert!(err.to_string().contains("spiral"), "{err}");
}

#[test]
fn overlay_prefers_the_override() {
    let base: GainsConfig = toml::from_str("c1_alpha = 0.2\nd = 0.5\nk = 7").unwrap();
    let over: GainsConfig = toml::from_str("d = 0.9\nc1_delta = 0.3").unwrap();
    let merged = base.overlay(&over);
    assert_eq!(merged.c1_alpha, Some(0.2));
    assert_eq!(merged.d, Some(0.9));
    assert_eq!(merged.k, Some(7.0));
    assert_eq!(merged.c1_delta, Some(0.3));
    assert_eq!(merged.r, None);
    let g = merged.resolve().unwrap();
    assert_relative_eq!(g.r, 6.3, epsilon = 1e-12);
}

#[test]
fn gains_serialise_under_thesis_names() {
    let g = GainsConfig::thesis().resolve().unwrap();
    let v = serde_json::to_value(&g).unwrap();
    assert_eq!(v["c1_alpha"], 0.2);
    assert_eq!(v["navigation"], "linear");
    assert_eq!(v["h_beta"], 0.9);
}
