//! The times a sequence must be answered at: from a query CSV (`test_timestamps.csv`) when one
//! is given, else the sequence's `ground_truth/` stems, else its `lidar_360/` stems.

use std::collections::BTreeMap;

use mmuav_core::{Modality, Timestamp};
use mmuav_io::csv::ResultRow;
use mmuav_io::Sequence;

/// Where a sequence's query times came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum QuerySource {
    Csv,
    GroundTruth,
    Lidar360,
    None,
}

/// Query times per sequence name, from a query CSV.
pub fn by_sequence(rows: &[ResultRow]) -> BTreeMap<String, Vec<Timestamp>> {
    let mut m: BTreeMap<String, Vec<Timestamp>> = BTreeMap::new();
    for r in rows {
        m.entry(r.sequence.clone()).or_default().push(r.t);
    }
    for v in m.values_mut() {
        v.sort();
        v.dedup();
    }
    m
}

/// The query times of one sequence.
pub fn query_times(
    seq: &Sequence,
    csv: Option<&BTreeMap<String, Vec<Timestamp>>>,
) -> (Vec<Timestamp>, QuerySource) {
    if let Some(m) = csv {
        return match m.get(&seq.name) {
            Some(v) => (v.clone(), QuerySource::Csv),
            None => (Vec::new(), QuerySource::None),
        };
    }
    for (m, src) in [
        (Modality::GroundTruth, QuerySource::GroundTruth),
        (Modality::Lidar360, QuerySource::Lidar360),
    ] {
        let v: Vec<Timestamp> = seq.frames(m).iter().map(|f| f.t).collect();
        if !v.is_empty() {
            return (v, src);
        }
    }
    (Vec::new(), QuerySource::None)
}
