//! Builds one control law for a controller: what [`super::assemble::build_loop`]
//! puts in the loop, and what a controller switch at run time (or its
//! replay) puts in its place with [`super::control_loop::ControlLoop::replace_law`].

use super::assemble::{LoopChoices, lqr_feedforward, siso_spec_for};
use super::control_loop::{ControllerKind, Law};
use crate::design::lqr::{LqrConfig, design as design_lqr};
use bbr_core::control::{LqrLaw, SisoLaw};
use bbr_core::siso::design::design_siso;
use bbr_plant::BallBot;
use bbr_plant::torque::decoupling_matrix;

/// The law of `choices.controller` for `model` at the loop rate of `lqr`
/// (the LQR from `choices.lqr_gains` when given, else designed; its sign
/// flipped and its feedforward on as `choices` say).
pub fn build_law(model: &BallBot, lqr: &LqrConfig, choices: &LoopChoices) -> anyhow::Result<Law> {
    let p = model.params();
    let dt_s = 1.0 / lqr.loop_rate_hz;
    let m = decoupling_matrix(p.alpha_rad, p.beta_rad);
    Ok(match choices.controller {
        ControllerKind::None => Law::None,
        ControllerKind::Lqr => {
            let k = match choices.lqr_gains {
                Some(k) => k,
                None => design_lqr(model, lqr)?.k_discrete,
            };
            let k = if choices.flip_lqr_sign { -k } else { k };
            let law = LqrLaw::from_wheel_gain(&k, &m)
                .ok_or_else(|| anyhow::anyhow!("the decoupling matrix is singular"))?;
            Law::Lqr(if choices.lqr_feedforward {
                law.with_feedforward(lqr_feedforward(model)?)
            } else {
                law
            })
        }
        ControllerKind::Siso => {
            let plants = crate::design::check::siso_plants(model)?;
            let design = design_siso(&plants, &siso_spec_for(&plants))?;
            Law::Siso(Box::new(SisoLaw::new(&design, dt_s)?))
        }
    })
}
