//! A sweep's scenario with values set: the drawn parameters of a run, or overrides, written
//! into the scenario's (and vehicle's) tables, read again and validated as a file would be,
//! and errors located in the file the user wrote.

use super::sample_params;
use crate::config::{Scenario, parse_scenario_with_vehicle, parse_vehicle};
use crate::error::{InputError, set_number};

/// Set the number at the dotted `path` of `table` to the drawn value `v` (a float), for
/// [`reparsed`]: `[monte_carlo.vary]` names only paths that hold a number.
pub(super) fn set_drawn(
    path: &str,
    table: &mut toml::Table,
    v: &toml::Value,
) -> Result<(), String> {
    set_number(table, path, v.as_float().unwrap_or(f64::NAN))
        .then_some(())
        .ok_or_else(|| format!("monte_carlo.vary: cannot set `{path}`"))
}

/// The scenario with the varied parameters set to `values`.
pub fn scenario_with(sc: &Scenario, values: &[f64]) -> Result<Scenario, InputError> {
    let Some(mc) = &sc.monte_carlo else {
        return Ok(sc.clone());
    };
    let pairs: Vec<(&str, toml::Value)> = mc
        .vary
        .iter()
        .zip(values)
        .map(|((path, _), v)| (path.as_str(), toml::Value::Float(*v)))
        .collect();
    let mut out = reparsed(sc, &pairs, set_drawn)?;
    out.detector = sc.detector.clone();
    out.detector_onboard = sc.detector_onboard;
    out.recovery = sc.recovery;
    out.fault_oracle = sc.fault_oracle;
    out.fault_oracle_delay_s = sc.fault_oracle_delay_s;
    out.name = sc.name.clone();
    Ok(out)
}

/// The scenario with the values at dotted paths replaced or added (`mission.cruise_speed_mps`,
/// `obstacles[0].radius_m`, `recovery`; `vehicle.` paths go to the vehicle file), read again
/// and validated as a file would be. As in a sweep, the stack keeps the nominal model of the
/// unchanged vehicle file.
pub fn scenario_with_overrides(
    sc: &Scenario,
    overrides: &[(&str, toml::Value)],
) -> Result<Scenario, InputError> {
    // The vehicle file is read with the scenario; another one is another scenario.
    if overrides.iter().any(|(k, _)| *k == "vehicle") {
        return Err(InputError::field(
            &sc.path,
            &sc.text,
            "vehicle",
            "the vehicle file cannot be overridden: write a scenario file that names the other vehicle, or override the vehicle's fields with `vehicle.` keys",
        ));
    }
    reparsed(sc, overrides, |path, table, v| {
        crate::error::set_value(table, path, v.clone()).map_err(|e| format!("override {e}"))
    })
    .map_err(|mut e| {
        // `reparsed` placed the error in the file; a field an override set has no line there.
        let key = match e.field.as_deref() {
            Some(f) if e.file == sc.vehicle.path => format!("vehicle.{f}"),
            Some(f) => f.to_string(),
            None => return e,
        };
        // The field itself, or an element or field of a value the override set.
        let set_by = |k: &str| {
            key.strip_prefix(k)
                .is_some_and(|rest| rest.is_empty() || rest.starts_with(['[', '.']))
        };
        if overrides.iter().any(|(k, _)| set_by(k)) {
            e.location = None;
            e.message = format!("(set by an override) {}", e.message);
        }
        e
    })
}

/// The scenario read again after `set` put each value into the scenario's table or, under
/// `vehicle.`, the vehicle's.
///
/// A sweep reads its scenario once per run; the two files' tables are parsed once per thread
/// and text, and a vehicle no value changes is the scenario's own, read and validated already.
/// Unless a value is set in it, the `[monte_carlo]` table is the scenario's too: the values set
/// replace numbers its `vary` paths were checked against, so its validation cannot change.
pub(super) fn reparsed(
    sc: &Scenario,
    values: &[(&str, toml::Value)],
    set: impl Fn(&str, &mut toml::Table, &toml::Value) -> Result<(), String>,
) -> Result<Scenario, InputError> {
    let (mut st, mut vt) =
        parsed_tables(sc, values.iter().any(|(p, _)| p.starts_with("vehicle.")))?;
    for (path, v) in values {
        match path.strip_prefix("vehicle.") {
            Some(rest) => set(rest, vt.as_mut().expect("parsed where a path names it"), v),
            None => set(path, &mut st, v),
        }
        .map_err(|e| InputError::file(&sc.path, e))?;
    }
    let vehicle = match vt {
        Some(vt) => {
            let vtext = toml::to_string(&vt)
                .map_err(|e| InputError::file(&sc.vehicle.path, e.to_string()))?;
            parse_vehicle(&sc.vehicle.path, vtext).map_err(|e| relocate(e, sc))?
        }
        None => sc.vehicle.clone(),
    };
    let sweeps_own_mc = !values.iter().any(|(p, _)| p.starts_with("monte_carlo"))
        && st.remove("monte_carlo").is_some();
    let stext = toml::to_string(&st).map_err(|e| InputError::file(&sc.path, e.to_string()))?;
    let mut out =
        parse_scenario_with_vehicle(&sc.path, &stext, vehicle).map_err(|e| relocate(e, sc))?;
    if sweeps_own_mc {
        out.monte_carlo = sc.monte_carlo.clone();
    }
    // A varied mass or motor is a model error the stack must cope with, as on a real vehicle.
    out.nominal_airframe = Some(
        sc.nominal_airframe
            .clone()
            .unwrap_or_else(|| sc.vehicle.airframe()),
    );
    Ok(out)
}

/// The tables of `sc`'s scenario file and (`vehicle`) its vehicle file, parsed once per thread
/// and text.
fn parsed_tables(
    sc: &Scenario,
    vehicle: bool,
) -> Result<(toml::Table, Option<toml::Table>), InputError> {
    type Cache = Option<(
        std::sync::Arc<str>,
        std::sync::Arc<str>,
        toml::Table,
        toml::Table,
    )>;
    thread_local! {
        static PARSED: std::cell::RefCell<Cache> = const { std::cell::RefCell::new(None) };
    }
    PARSED.with_borrow_mut(|cache| {
        let fresh = cache
            .as_ref()
            .is_some_and(|(s, v, ..)| *s == sc.text && *v == sc.vehicle.text);
        if !fresh {
            let st: toml::Table = toml::from_str(&sc.text)
                .map_err(|e| InputError::from_toml(&sc.path, &sc.text, &e))?;
            let vt: toml::Table = toml::from_str(&sc.vehicle.text)
                .map_err(|e| InputError::from_toml(&sc.vehicle.path, &sc.vehicle.text, &e))?;
            *cache = Some((sc.text.clone(), sc.vehicle.text.clone(), st, vt));
        }
        let (_, _, st, vt) = cache.as_ref().expect("filled above");
        Ok((st.clone(), vehicle.then(|| vt.clone())))
    })
}

/// An error found in the rewritten text of a varied scenario or vehicle file, located in the
/// file the user wrote: its line is the field's there (none when the field is not written in
/// it, or the error names no field).
fn relocate(e: InputError, sc: &Scenario) -> InputError {
    let text = if e.file == sc.path {
        &sc.text
    } else if e.file == sc.vehicle.path {
        &sc.vehicle.text
    } else {
        return e;
    };
    match &e.field {
        Some(field) => InputError::field(&e.file, text, field, e.message.clone()),
        None => InputError {
            location: None,
            ..e
        },
    }
}

/// The scenario drawn from its `[monte_carlo]` table with `seed` (the draw of a sweep's run of
/// that seed); the scenario itself without one.
pub fn scenario_for_seed(sc: &Scenario, seed: u64) -> Result<Scenario, InputError> {
    match &sc.monte_carlo {
        Some(mc) => scenario_with(sc, &sample_params(mc, seed)),
        None => Ok(sc.clone()),
    }
}
