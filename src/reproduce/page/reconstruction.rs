//! The results page's real crashes rebuilt by `fcr reconstruct`: each against its log, and the
//! spread over seeds.

use std::fmt::Write as _;

use super::Results;

/// The real crashes rebuilt by `fcr reconstruct`.
pub(super) fn reconstruction_section(r: &Results) -> String {
    let mut md = String::from("\n## Real crashes, rebuilt\n\n");
    if r.reconstruction.is_empty() {
        md.push_str("The real flight logs are not present here: skipped.\n");
        return md;
    }
    md.push_str("Each real crash rebuilt by `fcr reconstruct LOG --vehicle vehicles/crazyflie2.toml --impact T --radius 0.03`: the approach from the log's mocap over the last 0.3 s before the touch, a pole placed where the first touch must have been (on the line of motion or on the line of a propeller hub, whichever has the sign of the logged yaw response, nearest the line of motion: the rule cannot place a pole between those lines), flown with `recovery = false`; the simulated flight log through the same arithmetic as the real one. Goals: peak |a_xy| within ±25 %, the 50 ms gyro peaks within ±35 %, time to the |a_xy| peak within 20 ms. Each directory `reconstruction/<flight>/` (seed 1) holds `scenario.toml`, `run.json`, `flight.csv` (simulated), `compare.json` and `compare.svg`.\n\nSeed 1 (each cell: real, simulated, and simulated / real):\n\n| flight | approach (m/s) | simulated touch (m/s) | pole met by | peak \\|a_xy\\| 100 ms (m/s²) | peak \\|gz\\| 50 ms (rad/s) | peak \\|(gx, gy)\\| 50 ms | \\|gz\\|, \\|(gx, gy)\\| 300 ms | time to \\|a_xy\\| peak (ms) | correlation \\|a_xy\\|, gz, \\|(gx, gy)\\| |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for (name, rep, _) in &r.reconstruction {
        let touch = rep
            .simulated_touch
            .as_ref()
            .map_or("-".into(), |t| format!("{:.2}", t.speed_mps));
        let Some(c) = &rep.comparison else {
            let _ = writeln!(
                md,
                "| {name} | {:.2} | {touch} | {} | the simulated vehicle never touched the pole | | | | | |",
                rep.approach.speed_mps, rep.pole.part
            );
            continue;
        };
        let (x, y, q) = (&c.real, &c.simulated, &c.ratio);
        let cell = |real: f64, sim: f64, ratio: f64, ok: bool| {
            format!(
                "{real:.1}, {sim:.1}: {ratio:.2}{}",
                if ok { "" } else { " **missed**" }
            )
        };
        let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}"));
        let _ = writeln!(
            md,
            "| [{name}](reconstruction/{name}/compare.svg) | {:.2} | {touch} | {} | {} | {} | {} | {:.1}, {:.1}; {:.1}, {:.1} | {:.0}, {:.0}{} | {}, {}, {} |",
            rep.approach.speed_mps,
            rep.pole.part,
            cell(
                x.peak_accel_xy_mps2,
                y.peak_accel_xy_mps2,
                q.peak_accel_xy,
                c.goals.peak_accel_xy_within_25pct
            ),
            cell(
                x.peak_gyro_z_50ms_radps,
                y.peak_gyro_z_50ms_radps,
                q.peak_gyro_z_50ms,
                c.goals.peak_gyro_z_50ms_within_35pct
            ),
            cell(
                x.peak_gyro_xy_50ms_radps,
                y.peak_gyro_xy_50ms_radps,
                q.peak_gyro_xy_50ms,
                c.goals.peak_gyro_xy_50ms_within_35pct
            ),
            x.peak_gyro_z_300ms_radps,
            y.peak_gyro_z_300ms_radps,
            x.peak_gyro_xy_300ms_radps,
            y.peak_gyro_xy_300ms_radps,
            1e3 * x.t_peak_accel_xy_s,
            1e3 * y.t_peak_accel_xy_s,
            if c.goals.t_peak_within_20ms {
                ""
            } else {
                " **missed**"
            },
            f(c.correlation.accel_xy),
            f(c.correlation.gyro_z),
            f(c.correlation.gyro_xy),
        );
    }
    md.push_str(&reconstruction_spread(r));
    md
}

/// The rebuilt crashes' spread over seeds, the bounds most seeds miss, and the reading.
fn reconstruction_spread(r: &Results) -> String {
    let mut md = String::new();
    // The crash is chaotic (a second propeller meeting the pole or not): the spread over seeds.
    let _ = write!(
        md,
        "\nOver seeds 1-{} (simulated / real, median [lowest, highest]; the time to the peak in ms, simulated minus real), and how many seeds meet each bound:\n\n| flight | peak \\|a_xy\\| (±25 %) | peak \\|gz\\| 50 ms (±35 %) | peak \\|(gx, gy)\\| 50 ms (±35 %) | time to \\|a_xy\\| peak (±20 ms) |\n|---|---|---|---|---|\n",
        crate::reproduce::RECONSTRUCTION_SEEDS
    );
    let mut misses = Vec::new();
    for (name, _, all) in &r.reconstruction {
        if all.is_empty() {
            continue;
        }
        let spread = |vals: Vec<f64>, met: usize| {
            let mut v = vals;
            v.sort_by(f64::total_cmp);
            format!(
                "{:.2} [{:.2}, {:.2}], {met}/{}",
                v[v.len() / 2],
                v[0],
                v[v.len() - 1],
                v.len()
            )
        };
        let count = |f: &dyn Fn(&crate::reconstruct::Comparison) -> bool| {
            all.iter().filter(|c| f(c)).count()
        };
        let a = count(&|c| c.goals.peak_accel_xy_within_25pct);
        let z = count(&|c| c.goals.peak_gyro_z_50ms_within_35pct);
        let xy = count(&|c| c.goals.peak_gyro_xy_50ms_within_35pct);
        let tp = count(&|c| c.goals.t_peak_within_20ms);
        let n = all.len();
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {} |",
            spread(all.iter().map(|c| c.ratio.peak_accel_xy).collect(), a),
            spread(all.iter().map(|c| c.ratio.peak_gyro_z_50ms).collect(), z),
            spread(all.iter().map(|c| c.ratio.peak_gyro_xy_50ms).collect(), xy),
            spread(
                all.iter().map(|c| 1e3 * c.t_peak_accel_xy_diff_s).collect(),
                tp
            ),
        );
        for (met, what) in [
            (a, "peak |a_xy|"),
            (z, "peak |gz| (50 ms)"),
            (xy, "peak |(gx, gy)| (50 ms)"),
            (tp, "time to the |a_xy| peak"),
        ] {
            if met * 2 <= n {
                misses.push(format!(
                    "{name}: {what} ({met} of {n} seeds within the bound)"
                ));
            }
        }
    }
    if misses.is_empty() {
        md.push_str("\nEvery bound is met by most seeds.\n");
    } else {
        let _ = writeln!(md, "\nBounds missed by most seeds: {}.", misses.join("; "));
    }
    let peaks: Vec<String> = r
        .reconstruction
        .iter()
        .filter_map(|(name, rep, _)| {
            rep.comparison
                .as_ref()
                .map(|c| format!("{name} {:.0} m/s²", c.real.peak_accel_xy_mps2))
        })
        .collect();
    md.push_str(&format!("\nWhere the model and reality part. The yaw blow comes from the propeller as much as from the pole's push: a blade spinning at about 1750 rad/s meets the pole at 40 m/s whatever the airframe does, so friction pushes the airframe sideways at the hub until the strike has taken the propeller's spin (on the line of a hub through the center of mass the push alone gives no yaw; on a hub line off it, the push and the blade add). The roll and pitch blow comes from the height of the contact above the center of mass, from the thrust the stopped propeller no longer gives, and from the spinning propellers' gyroscopic torque once one of them is stopped. The |a_xy| peak is set by the compliant layer, one stiffness for every part, calibrated on the published spread of real peaks, 21-70 m/s² (`calibration.md`), which the real crashes here span ({}) at similar speeds. How far the pole went into the propeller disk before it met the motor, where between the candidate lines the pole stood, or the blade's phase at the touch, are not in a log. The crash is chaotic: whether the spin brings a second propeller onto the pole within 100 ms, which the real flights did not show, changes from seed to seed, and with it the time to the |a_xy| peak. The touch times of the real flights are the first sample of the spike (a hand label), so the real touch lies up to one sample (10 ms) before the label.\n",
        peaks.join(", ")
    ));
    md
}
