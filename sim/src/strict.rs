//! Strict fixed-length arrays for serde: TOML's deserializer fills `[T; N]` from the first `N`
//! elements of a longer array and drops the rest without a word, so that
//! `position_m = [0, 0, 1, 2]` would read as `[0, 0, 1]`. These read a list and refuse any other
//! length. Use them with `#[serde(deserialize_with = "...")]`.

use serde::de::{Deserialize, Deserializer, Error};

fn exact<T, E: Error, const N: usize>(v: Vec<T>) -> Result<[T; N], E> {
    let len = v.len();
    v.try_into()
        .map_err(|_| E::invalid_length(len, &format!("an array of {N} values").as_str()))
}

/// `[T; N]`.
pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<[T; N], D::Error> {
    exact(Vec::<T>::deserialize(d)?)
}

/// `Option<[T; N]>` (with `#[serde(default)]` where the field may be left out).
pub fn option_array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<Option<[T; N]>, D::Error> {
    Option::<Vec<T>>::deserialize(d)?.map(exact).transpose()
}

/// `Vec<[T; N]>`.
pub fn vec_of_arrays<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<Vec<[T; N]>, D::Error> {
    Vec::<Vec<T>>::deserialize(d)?
        .into_iter()
        .map(exact)
        .collect()
}

/// `[[T; N]; M]`.
pub fn array_of_arrays<
    'de,
    D: Deserializer<'de>,
    T: Deserialize<'de>,
    const M: usize,
    const N: usize,
>(
    d: D,
) -> Result<[[T; N]; M], D::Error> {
    let rows = Vec::<Vec<T>>::deserialize(d)?
        .into_iter()
        .map(exact)
        .collect::<Result<Vec<[T; N]>, D::Error>>()?;
    exact(rows)
}
