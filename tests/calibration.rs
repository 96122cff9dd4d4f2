//! The simulated IMU on the paper's data path against the real Crazyflie flights: the same code
//! computes each fact from simulated and real logs. The real logs live beside the project in
//! `../shared/flight-logs`; without them the comparisons with them are skipped (and said so),
//! and the published ranges still apply.

use std::io::Write as _;
use std::path::Path;

use fcr::calibration_report::{Facts, REAL_FLIGHTS, real, simulate};

fn facts() -> (Facts, Vec<Facts>) {
    let sim = simulate(Path::new("scenarios")).unwrap();
    let logs = Path::new("../shared/flight-logs");
    let real = if logs.is_dir() {
        let real = real(logs).unwrap();
        for (file, ..) in REAL_FLIGHTS {
            if !real.iter().any(|r| r.source == file) {
                let _ = writeln!(
                    std::io::stderr(),
                    "SKIPPED comparison with {file}: absent from {}",
                    logs.display()
                );
            }
        }
        real
    } else {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED comparison with real flights: {} is absent",
            logs.display()
        );
        Vec::new()
    };
    (sim, real)
}

fn within_factor_2(sim: f64, real: f64) -> bool {
    sim >= real / 2.0 && sim <= real * 2.0
}

#[test]
fn steady_flight_vibration_matches_the_real_flights() {
    let (sim, real) = facts();
    let s = sim.steady.expect("steady flight in the simulated log");
    assert!(s.n > 1000, "{s:?}");
    // Published: spikes of 15-22 m/s² in normal flight.
    assert!(
        (7.5..=44.0).contains(&s.p999),
        "p99.9 {} outside a factor 2 of 15-22",
        s.p999
    );
    for r in &real {
        let rs = r.steady.unwrap();
        assert!(
            within_factor_2(s.p999, rs.p999),
            "{}: sim p99.9 {} vs real {}",
            r.source,
            s.p999,
            rs.p999
        );
    }
}

#[test]
fn z_residual_and_thrust_delay_match_the_real_flights() {
    let (sim, real) = facts();
    let z = sim.z.expect("z residual of the simulated flight");
    // The published 0.07-0.09 s, widened by one 100 Hz sample: the estimate of the pooled
    // simulated flights spreads over 0.058-0.069 s from one set of seeds to another (standard
    // deviation 3 ms; STEADY_FLIGHTS), and one sample is three of those.
    assert!(
        (0.06..=0.1).contains(&z.delay_s),
        "best delay {} s",
        z.delay_s
    );
    assert!(
        (0.25..=1.0).contains(&z.std),
        "z residual std {} vs published ~0.5",
        z.std
    );
    for r in &real {
        let rz = r.z.unwrap();
        assert!(
            within_factor_2(z.std, rz.std),
            "{}: sim std {} vs real {}",
            r.source,
            z.std,
            rz.std
        );
        // The real flights are held to the published range widened by a whole sample.
        assert!(
            (0.06..=0.1).contains(&rz.delay_s),
            "{}: real best delay {}",
            r.source,
            rz.delay_s
        );
        // Within one sample of each real flight's (one 30 s flight each; measured 0.066 and
        // 0.069 s against the simulated 0.066).
        assert!(
            (z.delay_s - rz.delay_s).abs() <= 0.01,
            "{}: sim best delay {} s vs real {} s, more than one 100 Hz sample apart",
            r.source,
            z.delay_s,
            rz.delay_s
        );
    }
}

#[test]
fn pole_impacts_peak_like_real_impacts_at_100_hz() {
    let (sim, real) = facts();
    assert_eq!(
        sim.impacts.len(),
        9,
        "every simulated approach must hit the pole"
    );
    for i in &sim.impacts {
        assert!((0.9..=1.5).contains(&i.speed), "impact at {} m/s", i.speed);
        assert!(
            (20.0..=70.0).contains(&i.peak),
            "peak |a_xy| {} m/s² at {} m/s",
            i.peak,
            i.speed
        );
        assert!(
            (1..=4).contains(&i.samples),
            "{} samples above half the peak",
            i.samples
        );
    }
    // Each real impact against the simulated ones within 0.1 m/s of its speed: the nearest
    // simulated peak within a factor 2 of it. (Measured: cf_real_02 at 1.40 m/s peaks at 65
    // m/s², the simulated impacts at 1.37-1.38 m/s at 58-62; cf_real_09 at 1.01 m/s at 21, the
    // simulated ones at 0.97 m/s at 41-52: that real contact was softer than any simulated one,
    // the nearest 1.95 times it. This bound is at its margin there: with the drag model before
    // Förster's, other, equally distributed vibration draws gave 2.1-2.2 times it.)
    for r in &real {
        assert_eq!(r.impacts.len(), 1, "{}: its impact's peak", r.source);
        for ri in &r.impacts {
            let nearest = sim
                .impacts
                .iter()
                .filter(|i| (i.speed - ri.speed).abs() <= 0.1)
                .map(|i| i.peak)
                .min_by(|a, b| {
                    (a / ri.peak)
                        .ln()
                        .abs()
                        .total_cmp(&(b / ri.peak).ln().abs())
                })
                .unwrap_or_else(|| {
                    panic!("{}: no simulated impact near {} m/s", r.source, ri.speed)
                });
            assert!(
                within_factor_2(nearest, ri.peak),
                "{}: the nearest simulated peak {nearest} m/s² vs real {} at {} m/s",
                r.source,
                ri.peak,
                ri.speed
            );
        }
    }
}
