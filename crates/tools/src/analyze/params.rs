//! Sweep definitions and parameter overrides: which parameter a name means,
//! how a changed value reaches the 3D model's [`ModelParams`], and the
//! sweeps of chapter 6 (Table 6.1).
//!
//! Names are the keys of `bbr model params --json`, in its units (SI,
//! radians), plus `alpha_deg` for sweeps of α in degrees. A changed value
//! reaches the model in one of three ways:
//!
//! * **directly** (`i_s`, `i_b_x`, `i_b_y`, `i_b_z`, `m_s`, `m_b`, `i_w`,
//!   `alpha_rad`, `beta_rad`, `g`): the field of [`ModelParams`] is set and
//!   every other quantity is kept, derived ones included (sweeping `m_s`
//!   keeps I_S, which has its own sweep, as Table 6.1 lists them apart).
//!   `i_b_x` sets I_B,x and I_B,y together (Table 6.1: "I_B,x and I_B,y are
//!   identical"); `i_b_y` sets I_B,y alone.
//! * **through the configuration** (every other typed quantity: `r_s`,
//!   `m_b2`, `h`, `h1`, `h2`, `w_b`, `m_ow`, `m_gh`, `m_m`, `r_w`, `i_m`,
//!   `k`): the config's field is changed and everything is derived again
//!   with [`RobotParams::from_config`].
//! * **the body** (`m_b1`, `l`) by a [`BodyRule`], because l and the body's
//!   inertia depend on m_B1 and the heights (Eq. 3.30-3.35).
//!
//! Quantities that are only derived and are not an input of the 3D model
//! (`d_b1`, `l_eq_3_35`, `i_b_prime_x`, ...) are refused with the name of
//! what to sweep instead.

use super::AnalyzeError;
use bbr_plant::{ModelParams, RobotConfig, RobotParams};
use serde::Serialize;

/// How a change of the upper body's mass m_B1 or of the centre of mass
/// height l reaches the model.
///
/// Chapter 6 sweeps m_B1 (0-30 kg) and l (0.1-1.2 m) as two coordinates of
/// a grid. The thesis does not say what its grid holds fixed; bbr found
/// (see the report of `bbr analyze thesis`) that its Fig. 6.2 and 6.10 are
/// reproduced by the cuboid model of Eq. 3.30-3.34 with l set directly,
/// I_B,x = I_B' − m_B l², which goes negative — an impossible body — above
/// l ≈ 0.5 m. [`BodyRule::Thesis`] is that rule; [`BodyRule::FixedInertia`]
/// is a rule under which every point is a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BodyRule {
    /// The thesis's parameter script (Eq. 3.27-3.35): m_B = m_B1 + m_B2,tot
    /// (the drive's m_B2 stays fixed, footnote of Table 6.1), the body's
    /// inertia about the ball's centre I_B' from the two cuboids (Eq. 3.32)
    /// and I_B,z (Eq. 3.30-3.32, z) with the new m_B1; l as swept (when only
    /// m_B1 is swept: the config's measured l, or Eq. 3.35 without one); and
    /// I_B,x = I_B,y = I_B' − m_B l² (Eq. 3.34). A sweep of l therefore holds
    /// m_B, I_B' and I_B,z fixed. Where I_B,x ≤ 0 the point is no body
    /// (rows say `physical: false`) but is still evaluated while the mass
    /// matrix is positive definite, as the thesis's grid evidently was.
    #[default]
    Thesis,
    /// The body's inertia about its own centre of mass (I_B,x = I_B,y,
    /// I_B,z) held at its nominal value; m_B1 changes m_B = m_B1 + m_B2,tot
    /// only, l changes l only. Every point is a body (a lower bound on the
    /// inertia of one that carries the added mass).
    FixedInertia,
}

impl BodyRule {
    /// `thesis` or `fixed-inertia`.
    pub fn name(self) -> &'static str {
        match self {
            BodyRule::Thesis => "thesis",
            BodyRule::FixedInertia => "fixed-inertia",
        }
    }

    /// In words: what a sweep of m_B1 or l holds fixed.
    pub fn holds_fixed(self) -> &'static str {
        match self {
            BodyRule::Thesis => {
                "Eq. 3.27-3.35 with l set directly: m_b = m_b1 + m_b2_tot, I_B' (about the ball's centre, Eq. 3.32) and i_b_z from the cuboids with the new m_b1, i_b_x = i_b_y = I_B' - m_b l^2 (Eq. 3.34; negative, i.e. no body, above l = 0.5-0.6 m); a sweep of l holds m_b, I_B' and i_b_z fixed; the cuboids' sizes and the drive (m_b2_tot) are fixed"
            }
            BodyRule::FixedInertia => {
                "m_b1 changes m_b = m_b1 + m_b2_tot only; l changes l only; the body's inertia about its own centre of mass (i_b_x = i_b_y, i_b_z) and every other parameter are held at their nominal values"
            }
        }
    }
}

/// A field of [`ModelParams`] set directly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Direct {
    IS,
    IBxy,
    IBy,
    IBz,
    MS,
    MB,
    IW,
    Alpha,
    Beta,
    G,
}

/// A typed field of [`RobotConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ConfigField {
    RS,
    MB2,
    H,
    H1,
    H2,
    WB,
    MOw,
    MGh,
    MM,
    RW,
    IM,
    K,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Direct(Direct),
    Config(ConfigField),
    UpperMass,
    Height,
}

/// A parameter that can be swept, by its key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parameter {
    key: &'static str,
    target: Target,
    /// Sweep values are in this unit times the model's (π/180 for `alpha_deg`).
    to_si: f64,
}

/// The keys that can be swept.
pub const SWEEPABLE: [&str; 25] = [
    "m_s",
    "r_s",
    "i_s",
    "m_b1",
    "m_b2",
    "m_b",
    "h",
    "h1",
    "h2",
    "w_b",
    "l",
    "i_b_x",
    "i_b_y",
    "i_b_z",
    "m_ow",
    "m_gh",
    "m_m",
    "r_w",
    "i_m",
    "k",
    "i_w",
    "alpha_rad",
    "alpha_deg",
    "beta_rad",
    "g",
];

/// Derived keys of `bbr model params` that are not inputs of the 3D model,
/// with what to sweep instead.
const DERIVED: [(&str, &str); 12] = [
    ("m_b2_tot", "m_b2 or the drive's masses m_ow, m_gh, m_m"),
    ("d_b1", "h, h1 or l"),
    ("d_b2", "h2 or l"),
    ("l_eq_3_35", "l (or m_b1 with --body cuboids)"),
    ("i_b_prime_x", "i_b_x"),
    ("i_ow", "m_ow, r_w or i_w"),
    ("m_w", "m_ow, m_gh or m_m"),
    ("i_w_virtual", "i_w (the 3D model has no virtual wheel)"),
    ("i_w_xy", "i_w (the 3D model has no virtual wheel)"),
    ("m_b_2d", "m_b1 or m_b2 (the 2D model's body is not swept)"),
    ("i_b_prime_2d", "i_b_x (the 2D model's body is not swept)"),
    ("i_b_xy_2d", "i_b_z (the 2D model's body is not swept)"),
];

impl Parameter {
    /// The parameter of a key of `bbr model params --json` (or `alpha_deg`).
    pub fn parse(name: &str) -> Result<Self, AnalyzeError> {
        use ConfigField as C;
        use Direct as D;
        let target = match name {
            "i_s" => Target::Direct(D::IS),
            "i_b_x" => Target::Direct(D::IBxy),
            "i_b_y" => Target::Direct(D::IBy),
            "i_b_z" => Target::Direct(D::IBz),
            "m_s" => Target::Direct(D::MS),
            "m_b" => Target::Direct(D::MB),
            "i_w" => Target::Direct(D::IW),
            "alpha_rad" | "alpha_deg" => Target::Direct(D::Alpha),
            "beta_rad" => Target::Direct(D::Beta),
            "g" => Target::Direct(D::G),
            "r_s" => Target::Config(C::RS),
            "m_b2" => Target::Config(C::MB2),
            "h" => Target::Config(C::H),
            "h1" => Target::Config(C::H1),
            "h2" => Target::Config(C::H2),
            "w_b" => Target::Config(C::WB),
            "m_ow" => Target::Config(C::MOw),
            "m_gh" => Target::Config(C::MGh),
            "m_m" => Target::Config(C::MM),
            "r_w" => Target::Config(C::RW),
            "i_m" => Target::Config(C::IM),
            "k" => Target::Config(C::K),
            "m_b1" => Target::UpperMass,
            "l" => Target::Height,
            other => {
                if let Some((_, instead)) = DERIVED.iter().find(|(k, _)| *k == other) {
                    return Err(AnalyzeError::DerivedParameter {
                        name: other.to_string(),
                        instead,
                    });
                }
                return Err(AnalyzeError::UnknownParameter {
                    name: other.to_string(),
                    known: SWEEPABLE.join(", "),
                });
            }
        };
        let key = SWEEPABLE
            .iter()
            .copied()
            .find(|k| *k == name)
            .unwrap_or("alpha_rad");
        let to_si = if name == "alpha_deg" {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        Ok(Self { key, target, to_si })
    }

    /// The key, as given (`alpha_deg` stays `alpha_deg`).
    pub fn key(&self) -> &'static str {
        self.key
    }

    /// The unit of the sweep's values (those of `bbr model params`; `deg`
    /// for `alpha_deg`, `-` for the gear ratio `k`).
    pub fn unit(&self) -> &'static str {
        match self.key {
            "m_s" | "m_b1" | "m_b2" | "m_b" | "m_ow" | "m_gh" | "m_m" => "kg",
            "r_s" | "h" | "h1" | "h2" | "w_b" | "l" | "r_w" => "m",
            "i_s" | "i_b_x" | "i_b_y" | "i_b_z" | "i_m" | "i_w" => "kg m^2",
            "alpha_rad" | "beta_rad" => "rad",
            "alpha_deg" => "deg",
            "g" => "m/s^2",
            _ => "-",
        }
    }

    /// Whether the value goes through a [`BodyRule`].
    pub fn is_body(&self) -> bool {
        matches!(self.target, Target::UpperMass | Target::Height)
    }

    /// The nominal value in the sweep's unit.
    pub fn nominal(&self, p: &RobotParams) -> f64 {
        use ConfigField as C;
        use Direct as D;
        let c = &p.config;
        let m = &p.model;
        let si = match self.target {
            Target::Direct(d) => match d {
                D::IS => m.i_s,
                D::IBxy => m.i_b_x,
                D::IBy => m.i_b_y,
                D::IBz => m.i_b_z,
                D::MS => m.m_s,
                D::MB => m.m_b,
                D::IW => m.i_w,
                D::Alpha => m.alpha_rad,
                D::Beta => m.beta_rad,
                D::G => m.g,
            },
            Target::Config(f) => match f {
                C::RS => c.r_s_m,
                C::MB2 => c.m_b2_kg,
                C::H => c.h_m,
                C::H1 => c.h1_m,
                C::H2 => c.h2_m,
                C::WB => c.w_b_m,
                C::MOw => c.m_ow_kg,
                C::MGh => c.m_gh_kg,
                C::MM => c.m_m_kg,
                C::RW => c.r_w_m,
                C::IM => c.i_m_kgm2,
                C::K => c.gear_ratio,
            },
            Target::UpperMass => c.m_b1_kg,
            Target::Height => m.l,
        };
        si / self.to_si
    }
}

fn set_config(c: &mut RobotConfig, f: ConfigField, v: f64) {
    use ConfigField as C;
    match f {
        C::RS => c.r_s_m = v,
        C::MB2 => c.m_b2_kg = v,
        C::H => c.h_m = v,
        C::H1 => c.h1_m = v,
        C::H2 => c.h2_m = v,
        C::WB => c.w_b_m = v,
        C::MOw => c.m_ow_kg = v,
        C::MGh => c.m_gh_kg = v,
        C::MM => c.m_m_kg = v,
        C::RW => c.r_w_m = v,
        C::IM => c.i_m_kgm2 = v,
        C::K => c.gear_ratio = v,
    }
}

/// The cuboid body of Eq. 3.27-3.35 with another upper mass m_B1 (the
/// cuboids' sizes and the lower part with the drive, m_B2,tot, unchanged).
/// The same formulas as [`RobotParams::from_config`], which refuses
/// m_B1 = 0 and a negative I_B,x; the grid of chapter 6 needs both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CuboidBody {
    /// m_B = m_B1 + m_B2,tot \[kg\].
    pub m_b: f64,
    /// I_B' about the ball's centre, x/y (Eq. 3.30-3.32) \[kg m²\].
    pub i_b_prime_x: f64,
    /// I_B,z (Eq. 3.30-3.32, z) \[kg m²\].
    pub i_b_z: f64,
    /// The cuboids' centre of mass height (Eq. 3.35) \[m\].
    pub l_eq_3_35: f64,
}

impl CuboidBody {
    /// The body of `p` with the upper mass `m_b1` \[kg\].
    pub fn of(p: &RobotParams, m_b1: f64) -> Self {
        let c = &p.config;
        let w2 = c.w_b_m * c.w_b_m;
        let m2 = p.m_b2_tot;
        let m_b = m_b1 + m2;
        Self {
            m_b,
            i_b_prime_x: m_b1 * (w2 + c.h1_m * c.h1_m) / 12.0
                + m_b1 * p.d_b1 * p.d_b1
                + m2 * (w2 + c.h2_m * c.h2_m) / 12.0
                + m2 * p.d_b2 * p.d_b2,
            i_b_z: m_b * w2 / 6.0,
            l_eq_3_35: (m_b1 * p.d_b1 + m2 * p.d_b2) / m_b,
        }
    }
}

/// Why a point's parameters describe no robot (the point is reported as
/// infeasible, the sweep goes on).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Infeasible(pub String);

/// How the overrides that have dependants reach the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Rules {
    /// m_B1 and l.
    pub body: BodyRule,
    /// Whether a change of m_S also changes I_S = 2/3 m_S r_S² (Eq. 2.53),
    /// as the thesis's m_S sweep evidently did (its Fig. 6.13); by default
    /// I_S is kept, Table 6.1 lists it apart.
    pub i_s_follows_m_s: bool,
}

impl From<BodyRule> for Rules {
    fn from(body: BodyRule) -> Self {
        Self {
            body,
            i_s_follows_m_s: false,
        }
    }
}

/// The model's parameters with `overrides` (parameter, value in the sweep's
/// unit) applied to `base` under `rules`.
pub fn apply(
    base: &RobotParams,
    overrides: &[(Parameter, f64)],
    rules: impl Into<Rules>,
) -> Result<ModelParams, Infeasible> {
    let rules: Rules = rules.into();
    let rule = rules.body;
    let bad = |p: &Parameter, v: f64, why: &str| Infeasible(format!("{} = {v}: {why}", p.key));
    for (p, v) in overrides {
        if !v.is_finite() {
            return Err(bad(p, *v, "not a finite number"));
        }
    }
    // 1. Through the configuration.
    let through_config = overrides
        .iter()
        .any(|(p, _)| matches!(p.target, Target::Config(_)));
    let derived = if through_config {
        let mut c = base.config.clone();
        for (p, v) in overrides {
            if let Target::Config(f) = p.target {
                set_config(&mut c, f, *v);
            }
        }
        RobotParams::from_config(&c).map_err(|e| Infeasible(e.to_string()))?
    } else {
        base.clone()
    };
    let mut m = derived.model;
    // 2. The body.
    let mass = overrides
        .iter()
        .find(|(p, _)| p.target == Target::UpperMass)
        .map(|(p, v)| (p, *v));
    let height = overrides
        .iter()
        .find(|(p, _)| p.target == Target::Height)
        .map(|(p, v)| (p, *v));
    if let Some((p, v)) = mass
        && v < 0.0
    {
        return Err(bad(p, v, "a mass cannot be negative"));
    }
    if let Some((p, v)) = height
        && v <= 0.0
    {
        return Err(bad(
            p,
            v,
            "the centre of mass must lie above the ball's centre",
        ));
    }
    if mass.is_some() || height.is_some() {
        let m_b1 = mass.map_or(derived.config.m_b1_kg, |(_, v)| v);
        match rule {
            BodyRule::Thesis => {
                let body = CuboidBody::of(&derived, m_b1);
                m.m_b = body.m_b;
                m.i_b_z = body.i_b_z;
                m.l = match height {
                    Some((_, l)) => l,
                    None => derived.config.l_measured_m.unwrap_or(body.l_eq_3_35),
                };
                m.i_b_x = body.i_b_prime_x - body.m_b * m.l * m.l;
                m.i_b_y = m.i_b_x;
            }
            BodyRule::FixedInertia => {
                m.m_b = m_b1 + derived.m_b2_tot;
                if let Some((_, l)) = height {
                    m.l = l;
                }
            }
        }
    }
    // 3. Directly.
    for (p, v) in overrides {
        let Target::Direct(d) = p.target else {
            continue;
        };
        let si = v * p.to_si;
        use Direct as D;
        let positive = |m: &str| {
            if si > 0.0 { Ok(si) } else { Err(bad(p, *v, m)) }
        };
        match d {
            D::IS => m.i_s = positive("a moment of inertia must be positive")?,
            D::IBxy => {
                m.i_b_x = positive("a moment of inertia must be positive")?;
                m.i_b_y = m.i_b_x;
            }
            D::IBy => m.i_b_y = positive("a moment of inertia must be positive")?,
            D::IBz => m.i_b_z = positive("a moment of inertia must be positive")?,
            D::MS => {
                m.m_s = positive("a mass must be positive")?;
                let own_i_s = overrides
                    .iter()
                    .any(|(q, _)| q.target == Target::Direct(D::IS));
                if rules.i_s_follows_m_s && !own_i_s {
                    m.i_s = 2.0 * m.m_s * m.r_s * m.r_s / 3.0;
                }
            }
            D::MB => m.m_b = positive("a mass must be positive")?,
            D::IW => {
                if si < 0.0 {
                    return Err(bad(p, *v, "a moment of inertia cannot be negative"));
                }
                m.i_w = si;
            }
            D::Alpha => {
                if !(si > 0.0 && si < std::f64::consts::FRAC_PI_2) {
                    return Err(bad(
                        p,
                        *v,
                        "the wheel angle alpha must lie strictly between 0 and 90 degrees",
                    ));
                }
                m.alpha_rad = si;
            }
            D::Beta => m.beta_rad = si,
            D::G => m.g = positive("gravity must be positive")?,
        }
    }
    Ok(m)
}

/// One axis of a sweep: a parameter from `from` to `to` in `steps` values
/// (`from` alone for one step), in the sweep's unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// The parameter.
    pub parameter: Parameter,
    /// The values, in the sweep's unit (absolute, `--relative` resolved).
    pub values: Vec<f64>,
    /// With `--relative`: the nominal value the factors multiplied, in the
    /// sweep's unit; the plots show the factors.
    pub relative_to: Option<f64>,
}

impl Axis {
    /// `steps` values evenly from `from` to `to`; with `relative`, `from` and
    /// `to` are factors of the nominal value in `base`.
    pub fn new(
        parameter: Parameter,
        from: f64,
        to: f64,
        steps: usize,
        relative: bool,
        base: &RobotParams,
    ) -> Result<Self, AnalyzeError> {
        let invalid = |rule: &str| AnalyzeError::InvalidAxis {
            name: parameter.key.to_string(),
            rule: rule.to_string(),
        };
        if steps == 0 {
            return Err(invalid("--steps must be at least 1"));
        }
        if !(from.is_finite() && to.is_finite()) {
            return Err(invalid("--from and --to must be finite numbers"));
        }
        let scale = if relative {
            parameter.nominal(base)
        } else {
            1.0
        };
        let values = (0..steps)
            .map(|i| {
                let t = if steps == 1 {
                    0.0
                } else {
                    i as f64 / (steps - 1) as f64
                };
                (from + (to - from) * t) * scale
            })
            .collect();
        Ok(Self {
            parameter,
            values,
            relative_to: relative.then_some(scale),
        })
    }

    /// A value as the plots show it: the factor of the nominal value with
    /// `--relative`, else the value itself.
    pub fn plotted(&self, value: f64) -> f64 {
        self.relative_to.map_or(value, |nominal| value / nominal)
    }

    /// The axis's label in the plots, with its unit: `i_s [kg m^2]`, or
    /// with `--relative` `i_s / nominal (0.0123 kg m^2) [-]`.
    pub fn label(&self) -> String {
        let (key, unit) = (self.parameter.key(), self.parameter.unit());
        match self.relative_to {
            Some(nominal) => format!("{key} / nominal ({nominal:.4} {unit}) [-]"),
            None => format!("{key} [{unit}]"),
        }
    }
}

/// A sweep: one or two axes (the second is the inner loop of the rows).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// The first axis.
    pub axis: Axis,
    /// The second axis, for a grid.
    pub axis2: Option<Axis>,
    /// How m_B1, l (and m_S) reach the model.
    pub rules: Rules,
}

impl SweepSpec {
    /// Every point's overrides, the first axis outer, the second inner.
    pub fn points(&self) -> Vec<Vec<(Parameter, f64)>> {
        let mut out = Vec::new();
        for &v in &self.axis.values {
            match &self.axis2 {
                None => out.push(vec![(self.axis.parameter, v)]),
                Some(a2) => {
                    for &w in &a2.values {
                        out.push(vec![(self.axis.parameter, v), (a2.parameter, w)]);
                    }
                }
            }
        }
        out
    }

    /// Whether a sweep of m_B1 or l is in it (and the body rule matters).
    pub fn involves_body(&self) -> bool {
        self.axis.parameter.is_body() || self.axis2.as_ref().is_some_and(|a| a.parameter.is_body())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> RobotParams {
        RobotParams::from_config(&RobotConfig::thesis()).unwrap()
    }

    fn p(name: &str) -> Parameter {
        Parameter::parse(name).unwrap()
    }

    #[test]
    fn every_sweepable_key_is_a_key_of_model_params_or_alpha_deg() {
        let b = base();
        let keys: Vec<&str> = b.entries().iter().map(|e| e.key).collect();
        for k in SWEEPABLE {
            assert!(k == "alpha_deg" || keys.contains(&k), "{k}");
            // The nominal value applied gives the nominal model.
            let param = p(k);
            let m = apply(&b, &[(param, param.nominal(&b))], BodyRule::Thesis).unwrap();
            let rel = |a: f64, c: f64| (a - c).abs() <= 1e-12 * c.abs().max(1.0);
            assert!(rel(m.l, b.model.l) && rel(m.i_b_x, b.model.i_b_x), "{k}");
            assert!(
                rel(m.m_b, b.model.m_b) && rel(m.alpha_rad, b.model.alpha_rad),
                "{k}"
            );
        }
        for (k, _) in DERIVED {
            assert!(keys.contains(&k), "{k}");
            assert!(matches!(
                Parameter::parse(k),
                Err(AnalyzeError::DerivedParameter { .. })
            ));
        }
        // Every key of `bbr model params` is either sweepable or refused as derived.
        for k in keys {
            assert!(
                SWEEPABLE.contains(&k) || DERIVED.iter().any(|(d, _)| *d == k),
                "{k}"
            );
        }
    }

    #[test]
    fn every_sweepable_key_has_the_unit_of_model_params() {
        let entries = base().entries();
        for k in SWEEPABLE {
            let unit = p(k).unit();
            match entries.iter().find(|e| e.key == k) {
                Some(e) => assert_eq!(unit, e.unit, "{k}"),
                None => assert_eq!((k, unit), ("alpha_deg", "deg")),
            }
        }
    }

    #[test]
    fn unknown_names_are_refused_by_name() {
        let e = Parameter::parse("mass").unwrap_err().to_string();
        assert!(e.contains("mass") && e.contains("i_b_x"), "{e}");
    }

    #[test]
    fn body_rules() {
        let b = base();
        // The cuboid formulas are those of `RobotParams::from_config`.
        let own = CuboidBody::of(&b, 6.2);
        assert!((own.i_b_prime_x - b.i_b_prime_x).abs() < 1e-12);
        assert!((own.i_b_z - b.model.i_b_z).abs() < 1e-12);
        assert!((own.l_eq_3_35 - b.l_eq_3_35).abs() < 1e-12);
        let mut c = RobotConfig::thesis();
        c.m_b1_kg = 30.0;
        c.l_measured_m = None;
        let heavy = RobotParams::from_config(&c).unwrap();
        let body = CuboidBody::of(&b, 30.0);
        assert!((body.i_b_prime_x - heavy.i_b_prime_x).abs() < 1e-12);
        assert!((body.l_eq_3_35 - heavy.model.l).abs() < 1e-12);
        // The thesis's rule: I_B,x = I_B' − m_B l², negative at l = 0.85 m.
        let t = apply(&b, &[(p("m_b1"), 30.0), (p("l"), 0.85)], BodyRule::Thesis).unwrap();
        assert!((t.m_b - 33.8).abs() < 1e-12 && t.l == 0.85);
        assert!((t.i_b_x - (body.i_b_prime_x - 33.8 * 0.85 * 0.85)).abs() < 1e-12);
        assert!(t.i_b_x < 0.0 && t.i_b_y == t.i_b_x);
        // m_B1 alone keeps the config's measured l; at 6.2 kg it is the nominal body.
        let t = apply(&b, &[(p("m_b1"), 6.2)], BodyRule::Thesis).unwrap();
        assert_eq!(t, b.model);
        // Fixed inertia: only m_B and l change.
        let f = apply(
            &b,
            &[(p("m_b1"), 30.0), (p("l"), 0.85)],
            BodyRule::FixedInertia,
        )
        .unwrap();
        assert!((f.m_b - 33.8).abs() < 1e-12 && f.l == 0.85);
        assert_eq!((f.i_b_x, f.i_b_z), (b.model.i_b_x, b.model.i_b_z));
        assert!(apply(&b, &[(p("m_b1"), -1.0)], BodyRule::Thesis).is_err());
    }

    #[test]
    fn i_b_x_sets_both_axes_and_alpha_deg_converts() {
        let b = base();
        let m = apply(&b, &[(p("i_b_x"), 2.0)], BodyRule::Thesis).unwrap();
        assert_eq!((m.i_b_x, m.i_b_y), (2.0, 2.0));
        let m = apply(&b, &[(p("alpha_deg"), 80.0)], BodyRule::Thesis).unwrap();
        // m_S keeps I_S unless asked otherwise.
        assert_eq!(
            apply(&b, &[(p("m_s"), 5.0)], BodyRule::Thesis).unwrap().i_s,
            b.model.i_s
        );
        let tied = Rules {
            body: BodyRule::Thesis,
            i_s_follows_m_s: true,
        };
        let t = apply(&b, &[(p("m_s"), 5.0)], tied).unwrap();
        assert!((t.i_s - 2.0 / 3.0 * 5.0 * 0.115 * 0.115).abs() < 1e-15);
        assert!((m.alpha_rad - 80f64.to_radians()).abs() < 1e-15);
        assert!(apply(&b, &[(p("alpha_deg"), 90.0)], BodyRule::Thesis).is_err());
        let a = Axis::new(p("i_s"), 0.2, 5.0, 3, true, &b).unwrap();
        assert!((a.values[2] - 5.0 * b.model.i_s).abs() < 1e-15);
    }
}
