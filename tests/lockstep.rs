//! Flights stepped in lockstep (one rapier pipeline for all, as sweep workers do) fly exactly as
//! they do alone: the same true state at every tick, bit for bit, and the same outcome.

use std::path::Path;

use fcr::{Flight, Flights, load_scenario};
use fcr_sim::world::TrueState;

fn bits(s: &TrueState) -> Vec<u64> {
    let mut v = vec![s.t.to_bits()];
    for x in s
        .pos_world
        .iter()
        .chain(s.vel_world.iter())
        .chain(s.q_world_body.coords.iter())
        .chain(s.omega_body.iter())
        .chain(s.accel_world.iter())
        .chain(s.alpha_body.iter())
    {
        v.push(x.to_bits());
    }
    v
}

/// Every tick's true state of a flight flown alone.
fn alone(mut f: Flight) -> (Vec<Vec<u64>>, String) {
    let mut states = Vec::new();
    while !f.finished() {
        f.step();
        states.push(bits(f.true_state()));
    }
    (states, serde_json::to_string(&f.outcome()).unwrap())
}

#[test]
fn flights_in_lockstep_match_flights_alone_bit_for_bit() {
    // Contacts with a pole and with a wall, propeller strikes, a Tello and a Crazyflie, and one
    // flight at another physics rate (stepped alone inside the batch).
    let mut cases = Vec::new();
    for (name, seeds) in [
        ("cf_pole_headon", 1..4u64),
        ("cf_pole_propeller", 1..3),
        ("tello_wall_30", 1..3),
    ] {
        let sc = load_scenario(Path::new(&format!("scenarios/{name}.toml"))).unwrap();
        for seed in seeds {
            cases.push((sc.clone(), seed));
        }
    }
    let mut other_rate = cases[0].0.clone();
    other_rate.physics_hz = 800.0;
    cases.push((other_rate, 7));

    let expected: Vec<_> = cases
        .iter()
        .map(|(sc, seed)| alone(Flight::new(sc, *seed)))
        .collect();

    let mut flights = Flights::new();
    for (sc, seed) in &cases {
        flights.push(Flight::new(sc, *seed));
    }
    assert!(
        flights.flights()[..cases.len() - 1]
            .iter()
            .all(|f| f.world().in_lockstep())
    );
    assert!(!flights.flights()[cases.len() - 1].world().in_lockstep());
    let mut states = vec![Vec::new(); cases.len()];
    while flights.flights().iter().any(|f| !f.finished()) {
        flights.step();
        for (f, s) in flights.flights().iter().zip(&mut states) {
            if s.len() < f.ticks() as usize {
                s.push(bits(f.true_state()));
            }
        }
    }
    for (i, ((sc, seed), (want_states, want_outcome))) in cases.iter().zip(&expected).enumerate() {
        let got = &states[i];
        assert_eq!(
            got.len(),
            want_states.len(),
            "{} seed {seed}: ticks",
            sc.name
        );
        if let Some(k) = (0..got.len()).find(|&k| got[k] != want_states[k]) {
            panic!(
                "{} seed {seed}: the true state differs first at tick {k}",
                sc.name
            );
        }
        let f = &flights.flights()[i];
        assert_eq!(
            &serde_json::to_string(&f.outcome()).unwrap(),
            want_outcome,
            "{} seed {seed}: outcome",
            sc.name
        );
    }
    // A flight taken out of the lockstep half way flies on alone, as it would have flown.
    let mut flights = Flights::new();
    for (sc, seed) in &cases[..3] {
        flights.push(Flight::new(sc, *seed));
    }
    let half = expected[0].0.len() / 2;
    for _ in 0..half {
        flights.step();
    }
    let f = flights.swap_remove(0);
    assert!(!f.world().in_lockstep() && !f.finished());
    assert_eq!(f.ticks() as usize, half);
    let (rest, outcome) = alone(f);
    assert_eq!(rest, expected[0].0[half..], "the flight taken out differs");
    assert_eq!(outcome, expected[0].1);
    // The ones left go on in the lockstep as before.
    while flights.flights().iter().any(|f| !f.finished()) {
        flights.step();
    }
    for f in flights.flights() {
        let i = (1..3).find(|&i| f.seed() == cases[i].1).unwrap();
        assert_eq!(serde_json::to_string(&f.outcome()).unwrap(), expected[i].1);
    }
}

#[test]
fn flights_left_out_of_a_tick_stay_where_they_are() {
    // Flights stepped only on some ticks (a vector environment's inactive slots) fly as they
    // would alone, stepped on the same ticks: the bodies of those left out do not move.
    let sc = load_scenario(Path::new("scenarios/cf_pole_headon.toml")).unwrap();
    let mut flights = Flights::new();
    let mut alone: Vec<Flight> = (1..=3).map(|s| Flight::new(&sc, s)).collect();
    for s in 1..=3 {
        flights.push(Flight::new(&sc, s));
    }
    for tick in 0..3000u64 {
        let on = |i: usize| !(tick / 7 + i as u64).is_multiple_of(3);
        flights.step_where(on);
        for (i, f) in alone.iter_mut().enumerate() {
            if on(i) {
                f.step();
            }
            assert_eq!(
                bits(flights.flights()[i].true_state()),
                bits(f.true_state()),
                "flight {i} at tick {tick}"
            );
        }
    }
    // A replaced flight flies as a fresh one alone.
    flights.replace(1, Flight::new(&sc, 9));
    let mut fresh = Flight::new(&sc, 9);
    for _ in 0..500 {
        flights.step();
        fresh.step();
    }
    assert_eq!(
        bits(flights.flights()[1].true_state()),
        bits(fresh.true_state())
    );
}
