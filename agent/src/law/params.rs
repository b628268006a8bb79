//! Gains and ranges of the law: the raw TOML form ([`GainsConfig`]) and the
//! validated form ([`Gains`]).
//!
//! Two stages, so that a `Gains` value can never hold an out-of-range
//! number: the raw struct mirrors the file (every field optional, unknown
//! keys refused), `resolve` fills the defaults, derives the dependent
//! values and validates everything once.
//!
//! The law defaults to the product law (`"flockmesh"`, [`super::lattice`]:
//! c1α 0.5 s⁻² in units of d, c2α 3 s⁻¹, c3α 0); `law = "thesis"` gives
//! the thesis's α defaults (Table 6.1: c1α 0.2, c3α 0.09, hα 0.2,
//! a = b = 5, ε 0.1). The α terms of the two laws mean different things,
//! so a file that sets α gains should state its law (every shipped
//! scenario does). The other defaults are shared: c1γ 0.25, k 7, d 0.5 m
//! (Table 6.1) plus the thesis's ROS configuration (c1β 0.3, c2γ 0.2);
//! c1δ defaults to 0 (orientation off), hβ to 0.9, ratio to 0.8.
//!
//! Derivations, each applied only when the value is not given:
//! - `c2_alpha = 2√c1_alpha`, `c2_beta = 2√c1_beta` (Olfati-Saber's rule);
//! - `c2_gamma` is **not** derived: it defaults to 0.2 as in the thesis's
//!   ROS configuration, whatever `c1_gamma` is (2√0.25 would be 1.0, five
//!   times the damping the thesis flew with);
//! - `r = k·d`, `d_obs = ratio·d`, `r_obs = k·d_obs`. An explicit `d_obs`
//!   overrides `ratio·d` (Table 6.4 lists d_obs 0.8 with ratio 0.8 and
//!   d 0.9, which only makes sense that way).

use serde::{Deserialize, Serialize};

/// Which control law an agent runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// The thesis's law (DESIGN.md §3), reproduced exactly; every thesis
    /// scenario states it.
    Thesis,
    /// The product law ([`super::lattice`], the default): a skeleton
    /// lattice with a repulsion that does not vanish at contact, bounded
    /// attraction and degree-normalised velocity consensus, in units of
    /// `d`; no integral; navigation routed around spheres on the path.
    #[default]
    Flockmesh,
}

/// Which navigation feedback `u_γ` uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum NavigationForm {
    /// Thesis: `−c1γ (q_i − q_r) − c2γ (p_i − p_r)`.
    #[default]
    Linear,
    /// Olfati-Saber's paper: `−c1γ σ1(q_i − q_r) − c2γ (p_i − p_r)`, bounded
    /// attraction far from the goal.
    Sigma,
}

/// Gains as written in a TOML file, under the thesis's names. Every field is
/// optional; [`GainsConfig::resolve`] turns it into [`Gains`].
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GainsConfig {
    /// The law: `"flockmesh"` (the default) or `"thesis"`.
    pub law: Option<Law>,
    /// Formation (gradient) gain c1α.
    pub c1_alpha: Option<f64>,
    /// Formation consensus (velocity matching) gain c2α.
    pub c2_alpha: Option<f64>,
    /// Formation integral gain c3α.
    pub c3_alpha: Option<f64>,
    /// Obstacle repulsion gain c1β.
    pub c1_beta: Option<f64>,
    /// Obstacle damping gain c2β.
    pub c2_beta: Option<f64>,
    /// Navigation position gain c1γ.
    pub c1_gamma: Option<f64>,
    /// Navigation velocity gain c2γ.
    pub c2_gamma: Option<f64>,
    /// Orientation gain c1δ.
    pub c1_delta: Option<f64>,
    /// Attraction level of φ (0 < a ≤ b).
    pub a: Option<f64>,
    /// Repulsion level of φ.
    pub b: Option<f64>,
    /// σ-norm parameter ε.
    pub epsilon: Option<f64>,
    /// Bump parameter of φ_α and a_ij.
    pub h_alpha: Option<f64>,
    /// Bump parameter of φ_β and b_ik.
    pub h_beta: Option<f64>,
    /// Lattice inter-agent distance d (m).
    pub d: Option<f64>,
    /// Range ratio k: r = k·d, r_obs = k·d_obs.
    pub k: Option<f64>,
    /// Interaction range r (m).
    pub r: Option<f64>,
    /// Obstacle distance ratio: d_obs = ratio·d.
    pub ratio: Option<f64>,
    /// Desired distance to obstacles d_obs (d′ in DESIGN.md) (m).
    pub d_obs: Option<f64>,
    /// Obstacle interaction range r_obs (r′) (m).
    pub r_obs: Option<f64>,
    /// Navigation form, `"linear"` (thesis, default) or `"sigma"` (paper).
    pub navigation: Option<NavigationForm>,
    /// Decay rate b of the adaptive formation gain (thesis eq. 7.1), in
    /// `[0, 1)`; `None` turns it off.
    pub adaptive_decay: Option<f64>,
}

/// Every gain concrete and validated. Serialises under the thesis's names.
///
/// Build it with [`GainsConfig::resolve`]; the fields are public for
/// reading, and [`Gains::validate`] re-checks a hand-edited value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    /// The law.
    pub law: Law,
    /// Formation (gradient) gain c1α.
    pub c1_alpha: f64,
    /// Formation consensus gain c2α.
    pub c2_alpha: f64,
    /// Formation integral gain c3α.
    pub c3_alpha: f64,
    /// Obstacle repulsion gain c1β.
    pub c1_beta: f64,
    /// Obstacle damping gain c2β.
    pub c2_beta: f64,
    /// Navigation position gain c1γ.
    pub c1_gamma: f64,
    /// Navigation velocity gain c2γ.
    pub c2_gamma: f64,
    /// Orientation gain c1δ.
    pub c1_delta: f64,
    /// Attraction level of φ.
    pub a: f64,
    /// Repulsion level of φ.
    pub b: f64,
    /// σ-norm parameter ε.
    pub epsilon: f64,
    /// Bump parameter for the α terms.
    pub h_alpha: f64,
    /// Bump parameter for the β terms.
    pub h_beta: f64,
    /// Lattice distance d (m).
    pub d: f64,
    /// Range ratio k.
    pub k: f64,
    /// Interaction range r (m).
    pub r: f64,
    /// Obstacle distance ratio.
    pub ratio: f64,
    /// Desired obstacle distance d_obs (m).
    pub d_obs: f64,
    /// Obstacle interaction range r_obs (m).
    pub r_obs: f64,
    /// Navigation form.
    pub navigation: NavigationForm,
    /// Adaptive formation gain decay rate (eq. 7.1), `None` = off.
    pub adaptive_decay: Option<f64>,
}

/// A gain or range that cannot be used. The message names the field and the
/// value, e.g. `h_alpha = 1.2: must be in (0, 1)`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A value outside its allowed range.
    #[error("{field} = {value}: {requirement}")]
    Invalid {
        /// The thesis name of the field.
        field: &'static str,
        /// The offending (given or derived) value.
        value: f64,
        /// What the value must satisfy.
        requirement: String,
    },
}

/// Table 6.1 and the thesis ROS configuration.
mod defaults {
    pub const C1_ALPHA: f64 = 0.2;
    pub const C3_ALPHA: f64 = 0.09;
    pub const C1_BETA: f64 = 0.3;
    pub const C1_GAMMA: f64 = 0.25;
    pub const C2_GAMMA: f64 = 0.2;
    pub const C1_DELTA: f64 = 0.0;
    pub const A: f64 = 5.0;
    pub const B: f64 = 5.0;
    pub const EPSILON: f64 = 0.1;
    pub const H_ALPHA: f64 = 0.2;
    pub const H_BETA: f64 = 0.9;
    pub const D: f64 = 0.5;
    pub const K: f64 = 7.0;
    pub const RATIO: f64 = 0.8;
    /// The product law's lattice stiffness (1/s², in units of d) and
    /// consensus gain (1/s); it has no integral on a lattice.
    pub const FLOCKMESH_C1_ALPHA: f64 = 0.5;
    pub const FLOCKMESH_C2_ALPHA: f64 = 3.0;
    pub const FLOCKMESH_C3_ALPHA: f64 = 0.0;
}

fn invalid(field: &'static str, value: f64, requirement: impl Into<String>) -> ParamError {
    ParamError::Invalid {
        field,
        value,
        requirement: requirement.into(),
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, value, "must be finite and >= 0"))
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, value, "must be finite and > 0"))
    }
}

fn open_unit(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value > 0.0 && value < 1.0 {
        Ok(())
    } else {
        Err(invalid(field, value, "must be in (0, 1)"))
    }
}

impl GainsConfig {
    /// Fills the defaults (Table 6.1 + the thesis ROS config), derives
    /// `c2 = 2√c1` for α and β, `r = k·d`, `d_obs = ratio·d`,
    /// `r_obs = k·d_obs` where not given, and validates the result.
    ///
    /// Given values are checked before they are used in a derivation, so an
    /// error names the field the user wrote (`c1_alpha = -1: ...`), not the
    /// derived one.
    pub fn resolve(&self) -> Result<Gains, ParamError> {
        let law = self.law.unwrap_or_default();
        let (c1_default, c3_default) = match law {
            Law::Thesis => (defaults::C1_ALPHA, defaults::C3_ALPHA),
            Law::Flockmesh => (defaults::FLOCKMESH_C1_ALPHA, defaults::FLOCKMESH_C3_ALPHA),
        };
        let c1_alpha = self.c1_alpha.unwrap_or(c1_default);
        non_negative("c1_alpha", c1_alpha)?;
        let c1_beta = self.c1_beta.unwrap_or(defaults::C1_BETA);
        non_negative("c1_beta", c1_beta)?;
        let d = self.d.unwrap_or(defaults::D);
        positive("d", d)?;
        let k = self.k.unwrap_or(defaults::K);
        positive("k", k)?;
        let ratio = self.ratio.unwrap_or(defaults::RATIO);
        positive("ratio", ratio)?;
        let d_obs = self.d_obs.unwrap_or(ratio * d);
        positive("d_obs", d_obs)?;

        let c2_default = match law {
            Law::Thesis => 2.0 * c1_alpha.sqrt(),
            Law::Flockmesh => defaults::FLOCKMESH_C2_ALPHA,
        };
        let gains = Gains {
            law,
            c1_alpha,
            c2_alpha: self.c2_alpha.unwrap_or(c2_default),
            c3_alpha: self.c3_alpha.unwrap_or(c3_default),
            c1_beta,
            c2_beta: self.c2_beta.unwrap_or(2.0 * c1_beta.sqrt()),
            c1_gamma: self.c1_gamma.unwrap_or(defaults::C1_GAMMA),
            c2_gamma: self.c2_gamma.unwrap_or(defaults::C2_GAMMA),
            c1_delta: self.c1_delta.unwrap_or(defaults::C1_DELTA),
            a: self.a.unwrap_or(defaults::A),
            b: self.b.unwrap_or(defaults::B),
            epsilon: self.epsilon.unwrap_or(defaults::EPSILON),
            h_alpha: self.h_alpha.unwrap_or(defaults::H_ALPHA),
            h_beta: self.h_beta.unwrap_or(defaults::H_BETA),
            d,
            k,
            r: self.r.unwrap_or(k * d),
            ratio,
            d_obs,
            r_obs: self.r_obs.unwrap_or(k * d_obs),
            navigation: self.navigation.unwrap_or_default(),
            adaptive_decay: self.adaptive_decay,
        };
        gains.validate()?;
        Ok(gains)
    }

    /// Field-wise overlay: every value set in `over` wins, the others come
    /// from `self` (e.g. a scenario's per-agent gains over its fleet gains).
    pub fn overlay(&self, over: &GainsConfig) -> GainsConfig {
        GainsConfig {
            law: over.law.or(self.law),
            c1_alpha: over.c1_alpha.or(self.c1_alpha),
            c2_alpha: over.c2_alpha.or(self.c2_alpha),
            c3_alpha: over.c3_alpha.or(self.c3_alpha),
            c1_beta: over.c1_beta.or(self.c1_beta),
            c2_beta: over.c2_beta.or(self.c2_beta),
            c1_gamma: over.c1_gamma.or(self.c1_gamma),
            c2_gamma: over.c2_gamma.or(self.c2_gamma),
            c1_delta: over.c1_delta.or(self.c1_delta),
            a: over.a.or(self.a),
            b: over.b.or(self.b),
            epsilon: over.epsilon.or(self.epsilon),
            h_alpha: over.h_alpha.or(self.h_alpha),
            h_beta: over.h_beta.or(self.h_beta),
            d: over.d.or(self.d),
            k: over.k.or(self.k),
            r: over.r.or(self.r),
            ratio: over.ratio.or(self.ratio),
            d_obs: over.d_obs.or(self.d_obs),
            r_obs: over.r_obs.or(self.r_obs),
            navigation: over.navigation.or(self.navigation),
            adaptive_decay: over.adaptive_decay.or(self.adaptive_decay),
        }
    }
}

impl GainsConfig {
    /// Nothing set but `law = "thesis"`: the thesis's defaults (Table 6.1
    /// with its ROS configuration), as the worked examples use them.
    pub fn thesis() -> Self {
        GainsConfig {
            law: Some(Law::Thesis),
            ..GainsConfig::default()
        }
    }
}

impl Gains {
    /// The resolved thesis defaults ([`GainsConfig::thesis`]).
    pub fn thesis() -> Self {
        match GainsConfig::thesis().resolve() {
            Ok(g) => g,
            Err(e) => panic!("built-in thesis gains are invalid: {e}"),
        }
    }
}

impl Default for Gains {
    /// The resolved defaults (the product law's; see the module docs).
    fn default() -> Self {
        // The defaults are constants that satisfy every check, so this
        // cannot fail; a unit test pins it.
        match GainsConfig::default().resolve() {
            Ok(g) => g,
            Err(e) => panic!("built-in default gains are invalid: {e}"),
        }
    }
}

impl Gains {
    /// Checks every invariant the law relies on: `0 < a ≤ b`, `hα, hβ` in
    /// `(0, 1)`, `ε > 0`, every gain finite and `≥ 0`, `d, k, ratio, d_obs > 0`,
    /// `r > d`, `r_obs > d_obs`, `adaptive_decay` in `[0, 1)`.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (field, value) in [
            ("c1_alpha", self.c1_alpha),
            ("c2_alpha", self.c2_alpha),
            ("c3_alpha", self.c3_alpha),
            ("c1_beta", self.c1_beta),
            ("c2_beta", self.c2_beta),
            ("c1_gamma", self.c1_gamma),
            ("c2_gamma", self.c2_gamma),
            ("c1_delta", self.c1_delta),
        ] {
            non_negative(field, value)?;
        }
        positive("a", self.a)?;
        positive("b", self.b)?;
        if self.a > self.b {
            return Err(invalid(
                "a",
                self.a,
                format!("must be <= b = {} (0 < a <= b)", self.b),
            ));
        }
        positive("epsilon", self.epsilon)?;
        open_unit("h_alpha", self.h_alpha)?;
        open_unit("h_beta", self.h_beta)?;
        positive("d", self.d)?;
        positive("k", self.k)?;
        positive("ratio", self.ratio)?;
        positive("r", self.r)?;
        if self.r <= self.d {
            return Err(invalid(
                "r",
                self.r,
                format!("must be greater than d = {}", self.d),
            ));
        }
        positive("d_obs", self.d_obs)?;
        positive("r_obs", self.r_obs)?;
        if self.r_obs <= self.d_obs {
            return Err(invalid(
                "r_obs",
                self.r_obs,
                format!("must be greater than d_obs = {}", self.d_obs),
            ));
        }
        if let Some(b) = self.adaptive_decay {
            if !(0.0..1.0).contains(&b) {
                return Err(invalid("adaptive_decay", b, "must be in [0, 1)"));
            }
        }
        Ok(())
    }

    /// `r_α = ‖r‖σ`, the σ-norm of the interaction range.
    pub fn r_alpha(&self) -> f64 {
        super::sigma::sigma_norm_scalar(self.r, self.epsilon)
    }

    /// `d_β = ‖d_obs‖σ`, the σ-norm of the obstacle distance.
    pub fn d_beta(&self) -> f64 {
        super::sigma::sigma_norm_scalar(self.d_obs, self.epsilon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_defaults_resolve() {
        let g = Gains::thesis();
        assert_eq!(g.c1_alpha, 0.2);
        assert_eq!(g.r, 7.0 * 0.5);
        assert_eq!(g.c2_gamma, 0.2);
    }

    #[test]
    fn nan_given_value_is_named() {
        let cfg = GainsConfig {
            epsilon: Some(f64::NAN),
            ..GainsConfig::thesis()
        };
        assert_eq!(
            cfg.resolve().unwrap_err().to_string(),
            "epsilon = NaN: must be finite and > 0"
        );
    }
}
