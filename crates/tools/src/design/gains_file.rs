//! The gains file that `bbr gains` writes and the loop loads (TOML): the
//! gains and what they were designed from, with a hash of the parameters so
//! that gains designed for another robot are refused.

use anyhow::Context;
use bbr_plant::{Kinematics, ModelParams};
use bbr_robot::lqr_design::{LqrConfig, LqrGains};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// What the gains were designed from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignRecord {
    /// `sha256:` of the model parameters (see [`params_hash`]).
    pub params_hash: String,
    /// The kinematics of the model designed on.
    pub kinematics: Kinematics,
    /// The weights and rate.
    pub lqr: LqrConfig,
    /// The bbr version that wrote the file.
    pub bbr_version: String,
}

/// The file's gains (rows τ1..τ3, columns the ten states).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainMatrices {
    /// Continuous-time K of τ = −K x.
    pub k: Vec<Vec<f64>>,
    /// Discrete-time K at the loop rate: what the loop uses.
    pub k_discrete: Vec<Vec<f64>>,
}

/// The whole gains file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainsFile {
    /// Provenance.
    pub design: DesignRecord,
    /// The gains.
    pub gains: GainMatrices,
}

/// A stable hash of the model parameters: SHA-256 of their exact values in a
/// fixed order (shortest round-trip decimal form of each f64).
pub fn params_hash(p: &ModelParams) -> String {
    let fields = [
        ("m_s", p.m_s),
        ("r_s", p.r_s),
        ("i_s", p.i_s),
        ("m_b", p.m_b),
        ("l", p.l),
        ("i_b_x", p.i_b_x),
        ("i_b_y", p.i_b_y),
        ("i_b_z", p.i_b_z),
        ("r_w", p.r_w),
        ("i_w", p.i_w),
        ("alpha_rad", p.alpha_rad),
        ("beta_rad", p.beta_rad),
        ("g", p.g),
    ];
    let mut h = Sha256::new();
    for (k, v) in fields {
        h.update(format!("{k}={v:?};").as_bytes());
    }
    let digest = h.finalize();
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

fn rows(m: &nalgebra::SMatrix<f64, 3, 10>) -> Vec<Vec<f64>> {
    (0..3).map(|i| m.row(i).iter().copied().collect()).collect()
}

impl GainsFile {
    /// The file for a design.
    pub fn new(
        params: &ModelParams,
        kinematics: Kinematics,
        config: &LqrConfig,
        g: &LqrGains,
    ) -> Self {
        Self {
            design: DesignRecord {
                params_hash: params_hash(params),
                kinematics,
                lqr: config.clone(),
                bbr_version: env!("CARGO_PKG_VERSION").to_string(),
            },
            gains: GainMatrices {
                k: rows(&g.k),
                k_discrete: rows(&g.k_discrete),
            },
        }
    }

    /// The file as TOML, with a header comment.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(format!(
            "# LQR gains written by `bbr gains`: tau = -K x, rows tau_1..tau_3, columns\n\
             # x_s, y_s, psi_x, psi_y, psi_z, dx_s, dy_s, dpsi_x, dpsi_y, dpsi_z (SI units, radians).\n\
             # The loop refuses them for a robot whose parameters do not hash to params_hash.\n\n{}",
            toml::to_string(self)?
        ))
    }
}

/// Reads the discrete LQR gains of a `bbr gains` file and checks them
/// against this run: the parameters' hash, the kinematics and the loop
/// rate; then the gains themselves: finite, and the closed loop on `model`
/// at the loop rate stable with the requirement's modulus margin
/// ([`super::gains_check`]), so a file tampered with below its header is
/// refused with the reason.
pub fn load_gains(
    path: &std::path::Path,
    model: &bbr_plant::BallBot,
    loop_rate_hz: f64,
) -> anyhow::Result<nalgebra::SMatrix<f64, 3, 10>> {
    let hash = params_hash(model.params());
    let kinematics = model.kinematics();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the gains file {}", path.display()))?;
    let file: GainsFile =
        toml::from_str(&text).with_context(|| format!("{}: not a gains file", path.display()))?;
    if file.design.params_hash != hash {
        anyhow::bail!(
            "{}: the gains were designed for other parameters (params_hash {} here, {} in the file); run `bbr gains` again",
            path.display(),
            hash,
            file.design.params_hash
        );
    }
    if file.design.kinematics != kinematics {
        anyhow::bail!(
            "{}: the gains were designed on the {} kinematics, this run uses {}",
            path.display(),
            file.design.kinematics.name(),
            kinematics.name()
        );
    }
    if file.design.lqr.loop_rate_hz != loop_rate_hz {
        anyhow::bail!(
            "{}: the gains are for a {} Hz loop, this one runs at {} Hz",
            path.display(),
            file.design.lqr.loop_rate_hz,
            loop_rate_hz
        );
    }
    let k = &file.gains.k_discrete;
    if k.len() != 3 || k.iter().any(|r| r.len() != 10) {
        anyhow::bail!("{}: gains.k_discrete must be 3 rows of 10", path.display());
    }
    let k = nalgebra::SMatrix::<f64, 3, 10>::from_fn(|i, j| k[i][j]);
    super::gains_check::check_gains(model, loop_rate_hz, &k)
        .with_context(|| format!("{}: gains.k_discrete refused", path.display()))?;
    Ok(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bbr_plant::{RobotConfig, RobotParams};

    #[test]
    fn the_hash_changes_with_any_parameter_and_only_then() {
        let p = RobotParams::from_config(&RobotConfig::thesis())
            .unwrap()
            .model;
        assert_eq!(params_hash(&p), params_hash(&p));
        let q = ModelParams {
            l: p.l + 1e-12,
            ..p
        };
        assert_ne!(params_hash(&p), params_hash(&q));
        assert!(params_hash(&p).starts_with("sha256:") && params_hash(&p).len() == 7 + 64);
    }
}
