//! A 10 s closed-loop scenario of `bbr sim` without logging: the LQR holding
//! station against the nonlinear model at 1 kHz with the complementary
//! filter on the `thesis` sensor noise (target: at least 1000x real time,
//! i.e. under 10 ms), and the same with the true state and no noise.

use bbr_daemon::config::Config;
use bbr_daemon::runtime::assemble::LoopChoices;
use bbr_daemon::runtime::estimator::EstimatorKind;
use bbr_daemon::sim::run::{SimSetup, run};
use bbr_daemon::sim::scenario::{Scenario, ScenarioKind};
use bbr_plant::Kinematics;
use bbr_plant::sensors::profile::SensorProfile;
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let config = Config::load_or_embedded(None).expect("embedded config");
    let params = config.robot_params().expect("valid").model;
    let limits = config.reference.limits().expect("valid");
    let scenario =
        Scenario::new(ScenarioKind::Station, Some(10.0), None, None, &limits).expect("scenario");
    let mut group = c.benchmark_group("sim 10 s");
    group.sample_size(20);
    for (name, estimator, profile) in [
        (
            "station, thesis noise, complementary",
            EstimatorKind::Complementary,
            SensorProfile::thesis(),
        ),
        (
            "station, no noise, truth",
            EstimatorKind::Truth,
            SensorProfile::off(),
        ),
    ] {
        let setup = SimSetup {
            params,
            kinematics: Kinematics::Physical,
            lqr: config.lqr.clone(),
            choices: LoopChoices {
                estimator,
                ..LoopChoices::default()
            },
            profile,
            noise_name: "bench".into(),
            seed: 1,
        };
        group.bench_function(name, |b| {
            b.iter(|| run(&setup, &scenario, |_| {}).expect("runs"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
