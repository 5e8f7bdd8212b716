//! `bbr analyze`'s speed: a 20 × 20 grid (m_B1 × l) with the closed loop's
//! eigenvalues and the balancing loop's margins at every point, in parallel
//! (target: under 5 s on this 2-core machine).

use bbr_core::siso::design::SisoSpec;
use bbr_plant::{Kinematics, RobotConfig, RobotParams};
use bbr_robot::lqr_design::LqrConfig;
use bbr_tools::analyze::{Axis, BodyRule, Controller, Nominal, Parameter, SweepSpec, run_sweep};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn grid(c: &mut Criterion) {
    let Ok(base) = RobotParams::from_config(&RobotConfig::thesis()) else {
        return;
    };
    let (Ok(m_b1), Ok(l)) = (Parameter::parse("m_b1"), Parameter::parse("l")) else {
        return;
    };
    let (Ok(a1), Ok(a2)) = (
        Axis::new(m_b1, 0.0, 30.0, 20, false, &base),
        Axis::new(l, 0.1, 1.2, 20, false, &base),
    ) else {
        return;
    };
    let spec = SweepSpec {
        axis: a1,
        axis2: Some(a2),
        rules: BodyRule::Thesis.into(),
    };
    let mut group = c.benchmark_group("analyze");
    group.sample_size(10);
    for kin in [Kinematics::Thesis, Kinematics::Physical] {
        let Ok(nominal) =
            Nominal::design(&base.model, kin, &LqrConfig::default(), &SisoSpec::thesis())
        else {
            return;
        };
        for controller in [Controller::Lqr, Controller::Siso] {
            group.bench_function(
                format!("grid_20x20_{}_{}", controller.name(), kin.name()),
                |b| {
                    b.iter(|| black_box(run_sweep(&base, &nominal, controller, &spec, None, false)))
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, grid);
criterion_main!(benches);
