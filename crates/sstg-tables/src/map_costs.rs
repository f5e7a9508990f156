//! `map_costs`: what each map of a map-maintenance study (`pipelines/maintenance.toml`) cost in surveying and
//! detection. Not partitioned. Sorted by `position`.
//!
//! `views_new` and `requests_new` count what the map needed beyond the first survey's (already paid for):
//! nothing for the stale map, the re-survey's views and their detector requests for an updated map (the
//! detector's answer cache and the stage cache answer the first survey's views again for free), everything for
//! a fresh map.

crate::define_table! {
    /// One map of the study.
    pub struct MapCostRow => "map_costs", version 1, made_by "costs", partitioned false,
    key [position],
    {
        /// Row order: the stale map first, the updated maps by re-survey fraction, the fresh map last.
        position: u32,
        /// The lane (`stale`, `updated-0.25`, …, `fresh`); its variants are `<lane>/<variant>`.
        lane: String,
        /// Fraction of the first survey's places re-surveyed (none for the stale map).
        resurvey: Option<f64>,
        /// Surveys the map folds (1 or 2).
        surveys: u32,
        /// Views in the map.
        views: u32,
        /// Detector requests (one per node) behind the map.
        requests: u32,
        /// Views surveyed beyond the first survey.
        views_new: u32,
        /// Detector requests beyond the first survey's.
        requests_new: u32,
    }
}
