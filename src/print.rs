//! What `fcr` prints on a terminal: a run's outcome, a replay's detections, a sweep's summary.

use crate::outcome::Outcome;

pub fn print_summary(o: &Outcome) {
    println!("scenario   {} ({}), seed {}", o.scenario, o.vehicle, o.seed);
    let status = match &o.crash_reason {
        None => "survived".to_string(),
        Some(r) => format!(
            "CRASHED at {:.3} s: {r}",
            o.crash_time_s.unwrap_or(o.flight_time_s)
        ),
    };
    let cut = o
        .interrupted_at_s
        .map_or(String::new(), |t| format!(" (interrupted at {t:.3} s)"));
    println!(
        "flight     {:.3} s simulated{cut}, {status}",
        o.flight_time_s
    );
    match o.time_to_goal_s {
        Some(t) => println!("goal       reached at {t:.3} s"),
        None => println!("goal       not reached"),
    }
    let p = o.final_position_m;
    println!(
        "final      ({:.3}, {:.3}, {:.3}) m, max tilt {:.1} deg",
        p[0], p[1], p[2], o.max_tilt_deg
    );
    if o.collisions.is_empty() {
        println!("collisions none");
    }
    for c in &o.collisions {
        let dur = c
            .duration_s
            .map_or("ongoing".to_string(), |d| format!("{:.0} ms", d * 1e3));
        println!(
            "collision  t={:.3} s with {} by {} at {:.3} m/s (normal {:.3} m/s), peak {:.2} N, {dur}",
            c.t, c.obstacle, c.part, c.speed, c.normal_speed, c.peak_force_n
        );
    }
    if o.ground_contacts > 0 {
        println!("ground     {} contact(s)", o.ground_contacts);
    }
    for d in &o.detections {
        let lat = match (d.latency_s, d.cause) {
            (Some(l), _) => format!("{:.0} ms after the touch", l * 1e3),
            (None, "ground") => "after a ground touch".to_string(),
            (None, "obstacle") => "during a lasting contact".to_string(),
            _ => "false positive".to_string(),
        };
        let poc = d
            .poc_error_m
            .map_or(String::new(), |e| format!(", POC error {:.3} m", e));
        println!(
            "detection  t={:.3} s ({}, detector {}): {lat}{poc}",
            d.t, d.test, o.detector
        );
    }
    for b in &o.rotors_broken {
        let cause = match (&b.obstacle, b.normal_speed_mps) {
            (Some(obs), Some(v)) => format!("struck {obs} at {v:.3} m/s normal"),
            _ => b.cause.to_string(),
        };
        println!(
            "rotor      {} broken at {:.3} s ({cause}), {:.0} % of its thrust left",
            b.rotor,
            b.t_s,
            100.0 * b.thrust_fraction
        );
    }
    if let Some(f) = &o.fault {
        let named = match f.latency_s {
            Some(l) => format!("{:.0} ms after its break", l * 1e3),
            None => "a false fault".into(),
        };
        let response = match f.response_s {
            Some(t) => format!("response at {t:.3} s"),
            None => "no response".into(),
        };
        println!(
            "fault      rotor {} named at {:.3} s ({named}, loss {:.2}), {response}",
            f.rotor, f.t_s, f.loss
        );
    }
    if let Some(v) = o.landing_speed_mps {
        println!("landing    first ground touch after the break at {v:.2} m/s");
    }
    if let Some((f, r)) = o.rotors_broken.first().and_then(|b| b.free.zip(b.reach)) {
        println!("reach      {}", reach_line(&f, &r));
    }
    if let Some(rec) = o.recovered {
        println!(
            "recovery   {} (stable after {}, {:.3} m lost), {} repeat collision(s), final phase {}",
            if rec { "recovered" } else { "not recovered" },
            o.time_to_stable_s
                .map_or("-".into(), |t| format!("{t:.3} s")),
            o.altitude_lost_m.unwrap_or(0.0),
            o.repeat_collisions,
            o.final_phase
        );
    }
}

/// `x` with `digits` decimals, `-` for NaN (and no minus sign on a value that rounds to 0).
pub fn fixed(x: f64, digits: usize) -> String {
    if x.is_nan() {
        return "-".into();
    }
    let s = format!("{x:.digits$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// What a response could still have landed after the first break ([`crate::reach::Reach`]),
/// the verdict first, as the run's summary and its recording's events say it.
pub fn reach_line(f: &crate::reach::FreeState, r: &crate::reach::Reach) -> String {
    let verdict = if r.within_two_rotors() {
        "within the reach of the two rotors that hold the weight"
    } else if r.three_rotors_mps < r.crash_speed_mps {
        "out of the reach of two rotors' thrust, within three's"
    } else {
        "out of reach"
    };
    let stops = if r.two_rotors_mps == 0.0 || r.three_rotors_mps == 0.0 {
        " (0: it stops above the ground)"
    } else {
        ""
    };
    format!(
        "{verdict}: from {:.2} m up at {} m/s, {:.0} deg from upright, tipping at {} rad/s \
         (t={:.3} s), a tilt loop touches down at {:.2} m/s on two rotors' thrust, {:.2} on \
         three's{stops}; crash speed {:.2} m/s",
        f.height_m,
        fixed(f.vz_mps, 2),
        f.tilt_deg,
        fixed(f.tilt_rate_radps, 1),
        f.t_s,
        r.two_rotors_mps,
        r.three_rotors_mps,
        r.crash_speed_mps,
    )
}

pub fn print_replay(log: &std::path::Path, report: &crate::replay::ReplayReport) {
    let repeated = if report.repeated_times > 0 {
        format!(
            " ({} with the time of the sample before, kept in order)",
            report.repeated_times
        )
    } else {
        String::new()
    };
    println!(
        "{}: {} samples{repeated}, {:.2} min armed, detector {}",
        log.display(),
        report.samples,
        report.armed_minutes,
        report.detector
    );
    for d in &report.detections {
        let poc = d.poc.map_or("-".into(), |p| {
            format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
        });
        println!(
            "detection  t={:.3} s {:<12} {:6.2} > {:5.2}  POC {poc}{}",
            d.t,
            d.test,
            d.residual,
            d.threshold,
            if d.armed { "" } else { "  (not armed)" }
        );
    }
    if let Some(t) = &report.truth {
        let lat: Vec<String> = t
            .latencies_s
            .iter()
            .map(|l| l.map_or("missed".into(), |x| format!("{:.3} s", x)))
            .collect();
        println!(
            "truth      {} collision(s), detection rate {:.0} %, latency {}, {} false positive(s) = {:.2}/min",
            t.collisions.len(),
            100.0 * t.detection_rate,
            lat.join(", "),
            t.false_positives,
            t.false_positives_per_min
        );
    }
}

pub fn print_summary_line(s: &crate::sweep::Summary) {
    let pct = |r: &crate::sweep::stats_rate::Rate| {
        if r.n == 0 {
            return "- (no run flew)".to_string();
        }
        format!(
            "{:.1} % [{:.1}, {:.1}] of {}",
            100.0 * r.rate,
            100.0 * r.ci_low,
            100.0 * r.ci_high,
            r.n
        )
    };
    // A spread of one value, or of a non-finite one, says nothing: left out.
    let pm = |ci: f64| {
        if ci.is_finite() {
            format!(" ± {ci:.4}")
        } else {
            String::new()
        }
    };
    println!("runs        {} ({} could not fly)", s.runs, s.errors);
    println!("survival    {}", pct(&s.survival));
    println!("goal        {}", pct(&s.goal_reached));
    let of_collided = |r: &crate::sweep::stats_rate::Rate| {
        if r.n == 0 {
            "- (no run collided)".to_string()
        } else {
            format!("{} of collided", pct(r))
        }
    };
    println!("detection   {}", of_collided(&s.detection));
    println!("recovery    {}", of_collided(&s.recovery));
    if let Some(l) = &s.latency_s {
        println!(
            "latency     mean {:.4}{} s, median {:.4} s, p95 {:.4} s",
            l.mean,
            pm(l.ci95),
            l.median,
            l.p95
        );
    }
    if s.false_positives_per_min.is_finite() {
        println!("false pos.  {:.3} per minute", s.false_positives_per_min);
    } else {
        println!("false pos.  - (no run flew)");
    }
    if let Some(d) = &s.damage {
        println!("broken      {}", pct(&d.broke));
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0} ms", v * 1e3));
        let mps = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2} m/s"));
        if d.lost_one > 0 {
            println!(
                "fault       named right within {:.0} ms {} that lost one rotor before the ground (median {})",
                1e3 * crate::sweep::stats::NAMED_WITHIN_S,
                pct(&d.named_in_time),
                ms(d.named_median_s)
            );
            println!(
                "landed      {} and survived (first ground touch after the break {} at the median, crashes included)",
                pct(&d.landed),
                mps(d.landing_median_mps)
            );
        }
        println!(
            "intact      {} declarations of intact rotors withdrawn, {} left declared at the end",
            d.false_faults_withdrawn, d.false_faults_at_end
        );
    }
}

/// The readable summary of `fcr reconstruct`.
pub fn print_reconstruction(r: &crate::reconstruct::Report) {
    let a = &r.approach;
    println!(
        "approach: {:.3} m/s on course {:.1} deg, heading {:.1} deg, {:.3} m high ({} mocap samples)",
        a.speed_mps, a.course_deg, a.heading_deg, a.position_m[2], a.samples
    );
    println!(
        "pole: r = {} m at ({:.4}, {:.4}), {:.4} m ahead and {:+.4} m left of the line of motion, first touched by {} ({})",
        r.pole.radius_m,
        r.pole.base_m[0],
        r.pole.base_m[1],
        r.pole.placement.ahead_m,
        r.pole.placement.lateral_offset_m,
        r.pole.part,
        r.pole.offset_from
    );
    if let Some(t) = &r.simulated_touch {
        println!(
            "simulated touch: t = {:.3} s at {:.3} m/s by {}",
            t.t_s, t.speed_mps, t.part
        );
    }
    let Some(c) = &r.comparison else { return };
    let row = |name: &str, real: f64, sim: f64, tol: Option<f64>| {
        // No ratio to a logged peak of 0 (a log whose IMU reads nothing there).
        let ratio = (real > 0.0).then(|| sim / real).filter(|r| r.is_finite());
        let verdict = match (tol, ratio) {
            (Some(t), Some(r)) if (r - 1.0).abs() <= t => format!("within ±{:.0} %", t * 100.0),
            (Some(t), Some(_)) => format!("OUTSIDE ±{:.0} %", t * 100.0),
            (Some(_), None) => "no ratio: the logged peak is 0".into(),
            (None, _) => String::new(),
        };
        let shown = ratio.map_or_else(|| "n/a".into(), |r| format!("{r:.2}"));
        println!("  {name:<28} {real:>9.2} {sim:>10.2} {shown:>7}  {verdict}");
    };
    println!(
        "  {:<28} {:>9} {:>10} {:>7}",
        "", "logged", "simulated", "ratio"
    );
    let (x, y) = (&c.real, &c.simulated);
    row(
        "peak |a_xy| 100 ms (m/s²)",
        x.peak_accel_xy_mps2,
        y.peak_accel_xy_mps2,
        Some(0.25),
    );
    row(
        "peak |gz| 50 ms (rad/s)",
        x.peak_gyro_z_50ms_radps,
        y.peak_gyro_z_50ms_radps,
        Some(0.35),
    );
    row(
        "peak |gx,gy| 50 ms (rad/s)",
        x.peak_gyro_xy_50ms_radps,
        y.peak_gyro_xy_50ms_radps,
        Some(0.35),
    );
    row(
        "peak |gz| 300 ms (rad/s)",
        x.peak_gyro_z_300ms_radps,
        y.peak_gyro_z_300ms_radps,
        None,
    );
    row(
        "peak |gx,gy| 300 ms (rad/s)",
        x.peak_gyro_xy_300ms_radps,
        y.peak_gyro_xy_300ms_radps,
        None,
    );
    println!(
        "  time to the |a_xy| peak: {:.0} ms logged, {:.0} ms simulated ({})",
        x.t_peak_accel_xy_s * 1000.0,
        y.t_peak_accel_xy_s * 1000.0,
        if c.goals.t_peak_within_20ms {
            "within 20 ms"
        } else {
            "OUTSIDE 20 ms"
        }
    );
    let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
    println!(
        "  trace correlation over 300 ms: |a_xy| {}, gz {}, |gx,gy| {}",
        f(c.correlation.accel_xy),
        f(c.correlation.gyro_z),
        f(c.correlation.gyro_xy)
    );
}
