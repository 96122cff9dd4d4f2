//! The `[[obstacles]]` entries of a scenario file and surface materials.

use fcr_sim::params::Material;
use fcr_sim::{ObstacleKind, ObstacleSpec};
use serde::Deserialize;

use super::scenario::MAX_EXTENT_M;
use crate::error::InputError;

#[derive(Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub(super) enum ObstacleType {
    Pole,
    Wall,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ObstacleToml {
    #[serde(rename = "type")]
    kind: ObstacleType,
    pub(super) name: Option<String>,
    #[serde(default, deserialize_with = "fcr_sim::strict::option_array")]
    base_m: Option<[f64; 2]>,
    radius_m: Option<f64>,
    height_m: Option<f64>,
    #[serde(default, deserialize_with = "fcr_sim::strict::option_array")]
    center_m: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "fcr_sim::strict::option_array")]
    size_m: Option<[f64; 3]>,
    yaw_deg: Option<f64>,
    #[serde(default = "default_obstacle_restitution")]
    restitution: f64,
    #[serde(default = "default_obstacle_friction")]
    friction: f64,
}

fn default_obstacle_restitution() -> f64 {
    1.0
}
fn default_obstacle_friction() -> f64 {
    super::DEFAULT_OBSTACLE_FRICTION
}

pub(super) fn material(
    err: &impl Fn(&str, String) -> InputError,
    prefix: &str,
    restitution: f64,
    friction: f64,
) -> Result<Material, InputError> {
    if !(restitution.is_finite() && restitution > 0.0 && restitution <= 1.0) {
        return Err(err(
            &format!("{prefix}.restitution"),
            format!("expected 0 < e <= 1, got {restitution}"),
        ));
    }
    if !(friction.is_finite() && friction >= 0.0) {
        return Err(err(
            &format!("{prefix}.friction"),
            format!("expected a finite number >= 0, got {friction}"),
        ));
    }
    Ok(Material {
        restitution,
        friction,
    })
}

pub(super) fn obstacle(
    err: &impl Fn(&str, String) -> InputError,
    i: usize,
    o: &ObstacleToml,
) -> Result<ObstacleSpec, InputError> {
    let f = |name: &str| format!("obstacles[{i}].{name}");
    // (field, present) pairs that a kind requires or forbids.
    type Fields<'a> = &'a [(&'a str, bool)];
    let (kind_name, required, forbidden): (&str, Fields<'_>, Fields<'_>) = match o.kind {
        ObstacleType::Pole => (
            "pole",
            &[
                ("base_m", o.base_m.is_some()),
                ("radius_m", o.radius_m.is_some()),
                ("height_m", o.height_m.is_some()),
            ],
            &[
                ("center_m", o.center_m.is_some()),
                ("size_m", o.size_m.is_some()),
                ("yaw_deg", o.yaw_deg.is_some()),
            ],
        ),
        ObstacleType::Wall => (
            "wall",
            &[
                ("center_m", o.center_m.is_some()),
                ("size_m", o.size_m.is_some()),
            ],
            &[
                ("base_m", o.base_m.is_some()),
                ("radius_m", o.radius_m.is_some()),
                ("height_m", o.height_m.is_some()),
            ],
        ),
    };
    for (name, present) in required {
        if !present {
            return Err(err(
                &format!("obstacles[{i}]"),
                format!("a {kind_name} needs the field `{name}`"),
            ));
        }
    }
    for (name, present) in forbidden {
        if *present {
            return Err(err(
                &f(name),
                format!("`{name}` is not a field of a {kind_name}"),
            ));
        }
    }
    let positive = |name: &str, v: f64| -> Result<(), InputError> {
        if v > 0.0 && v <= MAX_EXTENT_M {
            Ok(())
        } else {
            Err(err(
                &f(name),
                format!("expected a number > 0 and <= {MAX_EXTENT_M} m, got {v}"),
            ))
        }
    };
    let finite = |name: &str, v: &[f64]| -> Result<(), InputError> {
        match v.iter().position(|x| x.is_nan() || x.abs() > MAX_EXTENT_M) {
            Some(k) => Err(err(
                &format!("{}[{k}]", f(name)),
                format!(
                    "expected a finite number within ±{MAX_EXTENT_M} m, got {}",
                    v[k]
                ),
            )),
            None => Ok(()),
        }
    };
    let kind = match o.kind {
        ObstacleType::Pole => {
            let (base, radius, height) =
                (o.base_m.unwrap(), o.radius_m.unwrap(), o.height_m.unwrap());
            finite("base_m", &base)?;
            positive("radius_m", radius)?;
            positive("height_m", height)?;
            ObstacleKind::Pole {
                base,
                radius,
                height,
            }
        }
        ObstacleType::Wall => {
            let (center, size) = (o.center_m.unwrap(), o.size_m.unwrap());
            finite("center_m", &center)?;
            for (k, s) in size.iter().enumerate() {
                positive(&format!("size_m[{k}]"), *s)?;
            }
            let yaw = o.yaw_deg.unwrap_or(0.0);
            if !yaw.is_finite() {
                return Err(err(&f("yaw_deg"), "expected a finite number".into()));
            }
            // A box wholly below the ground is no obstacle: nothing can reach it.
            let top = center[2] + size[2] / 2.0;
            if top <= 0.0 {
                return Err(err(
                    &f("center_m"),
                    format!(
                        "the wall's top is at z = {top} m, at or below the ground: expected center_m[2] + size_m[2] / 2 > 0"
                    ),
                ));
            }
            ObstacleKind::Wall {
                center,
                size,
                yaw: yaw.to_radians(),
            }
        }
    };
    let material = material(err, &format!("obstacles[{i}]"), o.restitution, o.friction)?;
    Ok(ObstacleSpec {
        name: o.name.clone().unwrap_or_else(|| format!("{kind_name}{i}")),
        kind,
        material,
    })
}
