//! Feature maps φ(ΔV) of eq. 1–2: monomials of the rest-relative voltages.
//!
//! A feature is a monomial `Π ΔV_i^p_i` of the voltage deflections
//! `ΔV = V − V_rest` (volts, so a feature has units V^degree). On the wire a
//! feature list is `"paper"`, `"cubic"` or a list of monomial names such as
//! `["V0", "V0^2", "V0*V1", "V1³", "V0·V1²"]`. Names are canonicalised to the
//! `V0^2*V1` style (factors sorted by sensor index, `^p` only for p > 1).

use std::fmt;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// Highest exponent accepted in a custom monomial. Higher powers of voltages
/// of order 1 V are numerically useless and almost certainly a typo.
pub const MAX_POWER: u32 = 9;

/// Highest sensor index accepted in a custom monomial name.
pub const MAX_SENSOR: usize = 255;

/// The most features a fit takes (its normal equations are m × m): 20
/// sensors under `"paper"`, 9 under `"cubic"`.
pub const MAX_FEATURES: usize = 256;

/// A feature name that could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad feature #{index} `{name}`: {reason}")]
pub struct FeatureError {
    /// Position of the entry in the feature list.
    pub index: usize,
    /// The entry as given.
    pub name: String,
    /// What is wrong with it.
    pub reason: String,
}

/// Which features to fit, as it appears in a request.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum FeatureSpec {
    /// Eq. 1 of the paper: `[V0, V0², V0³, V1, V1², V1³, V0·V1]`, no intercept.
    ///
    /// The paper prints the last term as `V1·V2`; with two sensors `V0, V1`
    /// that is a typo for the only cross term of the reduced expansion,
    /// `V0·V1`, which is what is used here. For another number of sensors
    /// see [`FeatureSpec::resolve_for`].
    #[default]
    Paper,
    /// The full third-order expansion in `V0, V1` without intercept
    /// (9 terms): `V0, V1, V0², V0·V1, V1², V0³, V0²·V1, V0·V1², V1³`; for
    /// another number of sensors see [`FeatureSpec::resolve_for`].
    Cubic,
    /// Explicit monomial names (validated when deserialised and again when
    /// resolved).
    Custom(Vec<String>),
}

/// One monomial: `(sensor, power)` factors, sorted by sensor, powers ≥ 1.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Monomial {
    factors: Vec<(usize, u32)>,
}

impl Monomial {
    fn new(mut factors: Vec<(usize, u32)>) -> Monomial {
        factors.sort_by_key(|f| f.0);
        let mut merged: Vec<(usize, u32)> = Vec::with_capacity(factors.len());
        for (s, p) in factors {
            match merged.last_mut() {
                Some(last) if last.0 == s => last.1 += p,
                _ => merged.push((s, p)),
            }
        }
        Monomial { factors: merged }
    }

    /// The `(sensor, power)` factors, sorted by sensor index.
    pub fn factors(&self) -> &[(usize, u32)] {
        &self.factors
    }

    /// Total degree.
    pub fn degree(&self) -> u32 {
        self.factors.iter().map(|f| f.1).sum()
    }

    /// Canonical name, e.g. `V0^2*V1`.
    pub fn name(&self) -> String {
        let parts: Vec<String> = self
            .factors
            .iter()
            .map(|&(s, p)| {
                if p == 1 {
                    format!("V{s}")
                } else {
                    format!("V{s}^{p}")
                }
            })
            .collect();
        parts.join("*")
    }
}

/// A resolved, validated list of monomials, ready to evaluate.
///
/// Stored flat (one factor array plus spans) so that evaluation touches one
/// contiguous buffer and never allocates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FeatureSet {
    monomials: Vec<Monomial>,
    flat: Vec<(usize, u32)>,
    spans: Vec<(usize, usize)>,
    sensors_needed: usize,
}

impl FeatureSet {
    /// Builds a set from monomials (at least one; [`FeatureSpec::resolve_for`]
    /// and [`FeatureSet::from_names`] see to that).
    pub fn new(monomials: Vec<Monomial>) -> FeatureSet {
        let mut flat = Vec::new();
        let mut spans = Vec::with_capacity(monomials.len());
        for m in &monomials {
            let start = flat.len();
            flat.extend_from_slice(&m.factors);
            spans.push((start, flat.len()));
        }
        let sensors_needed = flat.iter().map(|f| f.0 + 1).max().unwrap_or(0);
        FeatureSet {
            monomials,
            flat,
            spans,
            sensors_needed,
        }
    }

    /// These features and a constant one (an intercept) after them: a fit
    /// with it does not depend on how well the rest voltages are known.
    pub(super) fn with_intercept(&self) -> FeatureSet {
        let mut monomials = self.monomials.clone();
        monomials.push(Monomial {
            factors: Vec::new(),
        });
        FeatureSet::new(monomials)
    }

    /// Parses canonical or custom names (see [`parse_monomial`]).
    pub fn from_names<S: AsRef<str>>(names: &[S]) -> Result<FeatureSet, FeatureError> {
        if names.is_empty() {
            return Err(FeatureError {
                index: 0,
                name: String::new(),
                reason: "the feature list is empty".into(),
            });
        }
        if let Some(extra) = names.get(MAX_FEATURES) {
            return Err(FeatureError {
                index: MAX_FEATURES,
                name: extra.as_ref().to_string(),
                reason: format!("more than {MAX_FEATURES} features"),
            });
        }
        let monomials = names
            .iter()
            .enumerate()
            .map(|(index, n)| {
                parse_monomial(n.as_ref()).map_err(|reason| FeatureError {
                    index,
                    name: n.as_ref().to_string(),
                    reason,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(FeatureSet::new(monomials))
    }

    /// Number of features m.
    pub fn len(&self) -> usize {
        self.monomials.len()
    }

    /// Whether the set is empty (never true for a resolved spec).
    pub fn is_empty(&self) -> bool {
        self.monomials.is_empty()
    }

    /// One more than the highest sensor index used.
    pub fn sensors_needed(&self) -> usize {
        self.sensors_needed
    }

    /// The monomials in order.
    pub fn monomials(&self) -> &[Monomial] {
        &self.monomials
    }

    /// Canonical names, for reports.
    pub fn names(&self) -> Vec<String> {
        self.monomials.iter().map(Monomial::name).collect()
    }

    /// Value of feature `k` at the deflection `dv` (volts). `dv` must have at
    /// least [`sensors_needed`](Self::sensors_needed) entries.
    #[inline]
    pub fn feature(&self, k: usize, dv: &[f64]) -> f64 {
        let (a, b) = self.spans[k];
        let mut x = 1.0;
        for &(s, p) in &self.flat[a..b] {
            x *= int_pow(dv[s], p);
        }
        x
    }

    /// Value of feature `k` at `volts − rest`, without forming the
    /// difference vector (for allocation-free evaluation).
    #[inline]
    pub fn feature_relative(&self, k: usize, volts: &[f64], rest: &[f64]) -> f64 {
        let (a, b) = self.spans[k];
        let mut x = 1.0;
        for &(s, p) in &self.flat[a..b] {
            x *= int_pow(volts[s] - rest[s], p);
        }
        x
    }

    /// Writes φ(dv) into `out` (length m). No allocation.
    #[inline]
    pub fn evaluate_into(&self, dv: &[f64], out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate().take(self.spans.len()) {
            *o = self.feature(k, dv);
        }
    }
}

/// `x^p` by repeated multiplication (p is small).
#[inline]
pub(super) fn int_pow(x: f64, p: u32) -> f64 {
    match p {
        1 => x,
        2 => x * x,
        3 => x * x * x,
        _ => x.powi(p as i32),
    }
}

impl FeatureSpec {
    /// Resolves the spec into monomials for a joint read by `sensors` hall
    /// sensors. `"paper"` and `"cubic"` are written for the paper's two
    /// sensors; for another count they take the same form in `V0 … V(n−1)`:
    /// `"paper"` is each sensor's `Vi, Vi², Vi³` in sensor order, then every
    /// product `Vi·Vj` (i < j), and `"cubic"` every monomial of degree 1 to
    /// 3, by degree, higher powers of lower sensors first. With two sensors
    /// both are exactly the lists of the variants' docs. Refused: either
    /// name with no sensors, or with so many that it would exceed
    /// [`MAX_FEATURES`]. A custom list is taken as given (a monomial of a
    /// sensor the joint lacks is refused where the rest voltages are
    /// checked).
    pub fn resolve_for(&self, sensors: usize) -> Result<FeatureSet, FeatureError> {
        let named = |name: &str, reason: String| FeatureError {
            index: 0,
            name: name.into(),
            reason,
        };
        // Both have at least 3n features: a count beyond the cap is refused
        // before the products below could overflow.
        let n = sensors.min(MAX_FEATURES + 1);
        let count = match self {
            FeatureSpec::Paper => Some(("paper", 3 * n + n * n.saturating_sub(1) / 2)),
            // C(n + 3, 3) − 1 monomials of degree 1 to 3.
            FeatureSpec::Cubic => Some(("cubic", (n + 3) * (n + 2) * (n + 1) / 6 - 1)),
            FeatureSpec::Custom(_) => None,
        };
        if let Some((name, count)) = count {
            if sensors == 0 {
                return Err(named(
                    name,
                    "it is built on the sensors, and there are none".into(),
                ));
            }
            if count > MAX_FEATURES {
                return Err(named(
                    name,
                    format!("more than {MAX_FEATURES} features for {sensors} sensors"),
                ));
            }
        }
        match self {
            FeatureSpec::Paper => {
                let mut m: Vec<Monomial> = (0..sensors)
                    .flat_map(|i| (1..=3).map(move |p| Monomial::new(vec![(i, p)])))
                    .collect();
                for i in 0..sensors {
                    for j in i + 1..sensors {
                        m.push(Monomial::new(vec![(i, 1), (j, 1)]));
                    }
                }
                Ok(FeatureSet::new(m))
            }
            FeatureSpec::Cubic => {
                let mut m = Vec::new();
                for degree in 1..=3 {
                    let mut powers = vec![0u32; sensors];
                    graded(&mut powers, 0, degree, &mut m);
                }
                Ok(FeatureSet::new(m))
            }
            FeatureSpec::Custom(names) => FeatureSet::from_names(names),
        }
    }
}

/// Pushes every monomial whose powers from sensor `from` on sum to `left`
/// (those before `from` as in `powers`), higher powers of lower sensors
/// first.
fn graded(powers: &mut [u32], from: usize, left: u32, out: &mut Vec<Monomial>) {
    if from + 1 >= powers.len() {
        if let Some(last) = powers.get_mut(from) {
            *last = left;
        } else if left > 0 {
            return;
        }
        let factors: Vec<(usize, u32)> = powers
            .iter()
            .enumerate()
            .filter(|(_, p)| **p > 0)
            .map(|(i, p)| (i, *p))
            .collect();
        if !factors.is_empty() {
            out.push(Monomial::new(factors));
        }
        return;
    }
    for p in (0..=left).rev() {
        powers[from] = p;
        graded(powers, from + 1, left - p, out);
    }
    powers[from] = 0;
}

/// Parses one monomial name: factors `V<i>`, `V<i>^<p>`, `V<i>²`, `V<i>³`
/// joined by `*` or `·` (spaces around factors are ignored). Repeated
/// sensors multiply (`V0*V0` is `V0^2`).
pub fn parse_monomial(name: &str) -> Result<Monomial, String> {
    if name.trim().is_empty() {
        return Err("empty name".into());
    }
    let factors = name
        .split(['*', '·'])
        .map(|f| parse_factor(f.trim()))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Monomial::new(factors))
}

fn parse_factor(f: &str) -> Result<(usize, u32), String> {
    let rest = f
        .strip_prefix('V')
        .ok_or_else(|| format!("factor `{f}` does not start with `V` (expected e.g. `V0^2`)"))?;
    let digits_end = rest
        .find(|c: char| !c.is_ascii_digit())
        .unwrap_or(rest.len());
    let (idx, tail) = rest.split_at(digits_end);
    if idx.is_empty() {
        return Err(format!("factor `{f}` has no sensor index after `V`"));
    }
    let sensor: usize = idx
        .parse()
        .ok()
        .filter(|&s| s <= MAX_SENSOR)
        .ok_or_else(|| format!("sensor index `{idx}` is out of range (0..={MAX_SENSOR})"))?;
    let power = match tail {
        "" => 1,
        "²" => 2,
        "³" => 3,
        t => parse_power(f, t)?,
    };
    Ok((sensor, power))
}

fn parse_power(f: &str, tail: &str) -> Result<u32, String> {
    let p = tail
        .strip_prefix('^')
        .ok_or_else(|| format!("unexpected `{tail}` in factor `{f}` (expected `^<power>`)"))?;
    if p.is_empty() || !p.chars().all(|c| c.is_ascii_digit()) {
        return Err(format!(
            "power `{p}` in factor `{f}` is not a positive integer"
        ));
    }
    match p.parse::<u32>() {
        Ok(n) if (1..=MAX_POWER).contains(&n) => Ok(n),
        _ => Err(format!(
            "power `{p}` in factor `{f}` is not in 1..={MAX_POWER}"
        )),
    }
}

impl Serialize for FeatureSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            FeatureSpec::Paper => s.serialize_str("paper"),
            FeatureSpec::Cubic => s.serialize_str("cubic"),
            FeatureSpec::Custom(names) => names.serialize(s),
        }
    }
}

/// Untagged on the wire (a string or a list of strings). Written by hand
/// instead of `#[serde(untagged)]` so that a bad entry is named in the error.
impl<'de> Deserialize<'de> for FeatureSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<FeatureSpec, D::Error> {
        d.deserialize_any(SpecVisitor)
    }
}

struct SpecVisitor;

impl<'de> Visitor<'de> for SpecVisitor {
    type Value = FeatureSpec;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(r#""paper", "cubic" or a list of monomial names like ["V0", "V0^2", "V0*V1"]"#)
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<FeatureSpec, E> {
        match v {
            "paper" => Ok(FeatureSpec::Paper),
            "cubic" => Ok(FeatureSpec::Cubic),
            other => Err(E::custom(format!(
                "unknown feature set `{other}`: expected \"paper\", \"cubic\" or a list of \
                 monomial names"
            ))),
        }
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FeatureSpec, A::Error> {
        let mut names: Vec<String> = Vec::new();
        while let Some(n) = seq.next_element::<String>()? {
            names.push(n);
        }
        FeatureSet::from_names(&names).map_err(de::Error::custom)?;
        Ok(FeatureSpec::Custom(names))
    }
}
