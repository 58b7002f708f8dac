//! [`first_difference`]: exact comparison of two recordings' scalar channels, for regression
//! tests.

use std::collections::BTreeMap;
use std::fmt;

use super::read::ScalarSeries;

/// What kind of difference [`first_difference`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DifferenceKind {
    /// The recorded file has this channel, the new one does not.
    MissingChannel,
    /// The new file has this channel, the recorded one does not.
    ExtraChannel,
    /// The recorded channel has this field, the new one does not.
    MissingField,
    /// The new channel has this field, the recorded one does not.
    ExtraField,
    /// The channels' `message_index`-th messages have different log times
    /// ([`Difference::time_ns`] recorded, [`Difference::new_time_ns`] new).
    Time,
    /// A field's value differs (compared as f64 bits: `-0.0 != 0.0`, a NaN equals the same NaN).
    Value,
    /// All messages both have agree, but one channel has more: `recorded` and `new` messages.
    MessageCount {
        /// Messages in the recorded file's channel.
        recorded: usize,
        /// Messages in the new file's channel.
        new: usize,
    },
}

/// The first difference between two sets of scalar channels (see [`first_difference`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The channel's topic.
    pub topic: String,
    /// What differs.
    pub kind: DifferenceKind,
    /// The field, for [`DifferenceKind::MissingField`], [`DifferenceKind::ExtraField`] and
    /// [`DifferenceKind::Value`].
    pub field: Option<String>,
    /// Index of the first differing message in the channel (counting from 0), for
    /// [`DifferenceKind::Time`], [`DifferenceKind::Value`] and [`DifferenceKind::MessageCount`].
    pub message_index: Option<usize>,
    /// Simulated time of the differing message in the recorded file, ns (for
    /// [`DifferenceKind::MessageCount`]: of the first message only one file has).
    pub time_ns: Option<u64>,
    /// Simulated time of the differing message in the new file, ns.
    pub new_time_ns: Option<u64>,
    /// The recorded value, for [`DifferenceKind::Value`] (in the field's units).
    pub recorded_value: Option<f64>,
    /// The new value, for [`DifferenceKind::Value`] (in the field's units).
    pub new_value: Option<f64>,
}

impl Difference {
    fn structural(topic: &str, kind: DifferenceKind, field: Option<&str>) -> Self {
        Difference {
            topic: topic.to_string(),
            kind,
            field: field.map(str::to_string),
            message_index: None,
            time_ns: None,
            new_time_ns: None,
            recorded_value: None,
            new_value: None,
        }
    }
}

fn seconds(ns: Option<u64>) -> String {
    ns.map_or("?".into(), |ns| format!("{} s", super::info::seconds(ns)))
}

impl fmt::Display for Difference {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let field = self.field.as_deref().unwrap_or("?");
        let index = self.message_index.unwrap_or(0);
        match self.kind {
            DifferenceKind::MissingChannel => {
                write!(f, "{}: channel missing from the new recording", self.topic)
            }
            DifferenceKind::ExtraChannel => write!(
                f,
                "{}: channel in the new recording but not in the recorded one",
                self.topic
            ),
            DifferenceKind::MissingField => write!(
                f,
                "{}: field {field} missing from the new recording",
                self.topic
            ),
            DifferenceKind::ExtraField => write!(
                f,
                "{}: field {field} in the new recording but not in the recorded one",
                self.topic
            ),
            DifferenceKind::Time => write!(
                f,
                "{}: message {index} is at {} in the recorded file but at {} in the new one",
                self.topic,
                seconds(self.time_ns),
                seconds(self.new_time_ns)
            ),
            DifferenceKind::Value => {
                let recorded = self.recorded_value.unwrap_or(f64::NAN);
                let new = self.new_value.unwrap_or(f64::NAN);
                write!(
                    f,
                    "{}.{field} at {} (message {index}): recorded {recorded:e} ({:#018x}), new \
                     {new:e} ({:#018x}), new - recorded = {:e}",
                    self.topic,
                    seconds(self.time_ns),
                    recorded.to_bits(),
                    new.to_bits(),
                    new - recorded
                )
            }
            DifferenceKind::MessageCount { recorded, new } => write!(
                f,
                "{}: {recorded} messages recorded, {new} new (the first unmatched one at {})",
                self.topic,
                seconds(self.time_ns.or(self.new_time_ns))
            ),
        }
    }
}

/// Whether two recorded values are the same: equal as f64 bits (`-0.0` differs from `0.0`, a NaN
/// equals the same NaN). The one exact comparison of values, of [`first_difference`] and of
/// `hpgr compare`'s exact band.
pub(crate) fn same_value(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// The first difference between `recorded` and `new` (as read by
/// [`super::read_scalar_channels`]), or `None` if they are identical: same topics, same fields,
/// same message times, and every value equal bit for bit.
///
/// Channels and fields that one side lacks come first (by topic, then field, in name order);
/// then the earliest differing message over all channels (by simulated time, then topic): a
/// different log time, then the first differing field (in the recorded field order). Fields
/// are matched by name, so their order may differ. Last, a channel with more messages on one
/// side.
pub fn first_difference(
    recorded: &BTreeMap<String, ScalarSeries>,
    new: &BTreeMap<String, ScalarSeries>,
) -> Option<Difference> {
    if let Some(topic) = recorded.keys().find(|t| !new.contains_key(*t)) {
        return Some(Difference::structural(
            topic,
            DifferenceKind::MissingChannel,
            None,
        ));
    }
    if let Some(topic) = new.keys().find(|t| !recorded.contains_key(*t)) {
        return Some(Difference::structural(
            topic,
            DifferenceKind::ExtraChannel,
            None,
        ));
    }
    // Both have the same topics now. Fields, by name.
    let mut column_maps = BTreeMap::new();
    for (topic, rec) in recorded {
        let other = &new[topic];
        let mut rec_fields: Vec<&String> = rec.field_names.iter().collect();
        rec_fields.sort();
        if let Some(field) = rec_fields.iter().find(|f| !other.field_names.contains(f)) {
            return Some(Difference::structural(
                topic,
                DifferenceKind::MissingField,
                Some(field),
            ));
        }
        let mut new_fields: Vec<&String> = other.field_names.iter().collect();
        new_fields.sort();
        if let Some(field) = new_fields.iter().find(|f| !rec.field_names.contains(f)) {
            return Some(Difference::structural(
                topic,
                DifferenceKind::ExtraField,
                Some(field),
            ));
        }
        // Column of each recorded field in the new rows.
        let map: Vec<usize> = rec
            .field_names
            .iter()
            .map(|f| {
                other
                    .field_names
                    .iter()
                    .position(|g| g == f)
                    .expect("fields checked above")
            })
            .collect();
        column_maps.insert(topic.as_str(), map);
    }

    // The earliest differing message over all channels.
    let mut earliest: Option<(u64, Difference)> = None;
    let mut count_difference: Option<(u64, Difference)> = None;
    for (topic, rec) in recorded {
        let other = &new[topic];
        let map = &column_maps[topic.as_str()];
        let common = rec.times_ns.len().min(other.times_ns.len());
        let mut found = None;
        for i in 0..common {
            let (t_rec, t_new) = (rec.times_ns[i], other.times_ns[i]);
            if t_rec != t_new {
                found = Some((
                    t_rec.min(t_new),
                    Difference {
                        topic: topic.clone(),
                        kind: DifferenceKind::Time,
                        field: None,
                        message_index: Some(i),
                        time_ns: Some(t_rec),
                        new_time_ns: Some(t_new),
                        recorded_value: None,
                        new_value: None,
                    },
                ));
                break;
            }
            let (row_rec, row_new) = (&rec.rows[i], &other.rows[i]);
            let differing = rec
                .field_names
                .iter()
                .enumerate()
                .find(|&(j, _)| !same_value(row_rec[j], row_new[map[j]]));
            if let Some((j, field)) = differing {
                found = Some((
                    t_rec,
                    Difference {
                        topic: topic.clone(),
                        kind: DifferenceKind::Value,
                        field: Some(field.clone()),
                        message_index: Some(i),
                        time_ns: Some(t_rec),
                        new_time_ns: Some(t_new),
                        recorded_value: Some(row_rec[j]),
                        new_value: Some(row_new[map[j]]),
                    },
                ));
                break;
            }
        }
        if let Some((t, d)) = found {
            if earliest.as_ref().is_none_or(|(best, _)| t < *best) {
                earliest = Some((t, d));
            }
            continue;
        }
        if rec.times_ns.len() != other.times_ns.len() && count_difference.is_none() {
            let t = rec
                .times_ns
                .get(common)
                .or(other.times_ns.get(common))
                .copied()
                .unwrap_or(0);
            count_difference = Some((
                t,
                Difference {
                    topic: topic.clone(),
                    kind: DifferenceKind::MessageCount {
                        recorded: rec.times_ns.len(),
                        new: other.times_ns.len(),
                    },
                    field: None,
                    message_index: Some(common),
                    time_ns: rec.times_ns.get(common).copied(),
                    new_time_ns: other.times_ns.get(common).copied(),
                    recorded_value: None,
                    new_value: None,
                },
            ));
        }
    }
    earliest.or(count_difference).map(|(_, d)| d)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A scalar channel of `fields` with `rows` of (time in ns, values), for tests.
    pub(crate) fn series(fields: &[&str], rows: &[(u64, Vec<f64>)]) -> ScalarSeries {
        ScalarSeries {
            message_type: "hpgr.T".into(),
            field_names: fields.iter().map(|f| f.to_string()).collect(),
            times_ns: rows.iter().map(|r| r.0).collect(),
            rows: rows.iter().map(|r| r.1.clone()).collect(),
        }
    }

    #[test]
    fn earliest_difference_over_channels() {
        let a = BTreeMap::from([
            (
                "/a".to_string(),
                series(&["x", "y"], &[(0, vec![1.0, 2.0]), (10, vec![1.0, 3.0])]),
            ),
            (
                "/b".to_string(),
                series(&["z"], &[(0, vec![0.0]), (5, vec![1.0])]),
            ),
        ]);
        assert_eq!(first_difference(&a, &a), None);
        let mut b = a.clone();
        b.get_mut("/a").unwrap().rows[1][1] = 3.5;
        b.get_mut("/b").unwrap().rows[1][0] = -1.0;
        let d = first_difference(&a, &b).unwrap();
        assert_eq!((d.topic.as_str(), d.kind), ("/b", DifferenceKind::Value));
        assert_eq!((d.field.as_deref(), d.time_ns), (Some("z"), Some(5)));
        // -0.0 differs from 0.0.
        let mut c = a.clone();
        c.get_mut("/b").unwrap().rows[0][0] = -0.0;
        assert_eq!(first_difference(&a, &c).unwrap().time_ns, Some(0));
        // Field order does not matter.
        let mut d2 = a.clone();
        d2.insert(
            "/a".into(),
            series(&["y", "x"], &[(0, vec![2.0, 1.0]), (10, vec![3.0, 1.0])]),
        );
        assert_eq!(first_difference(&a, &d2), None);
        // More messages.
        let mut e = a.clone();
        let s = e.get_mut("/b").unwrap();
        s.times_ns.push(7);
        s.rows.push(vec![0.0]);
        let d = first_difference(&a, &e).unwrap();
        assert_eq!(
            d.kind,
            DifferenceKind::MessageCount {
                recorded: 2,
                new: 3
            }
        );
        assert_eq!(d.new_time_ns, Some(7));
    }
}
