//! `detections`: every detection item of every response, kept or rejected. Sorted by
//! `scene_id, node_id, backend, det_index`.
//!
//! Rejected items stay, with `status` saying why, so drops are counted in SQL rather than lost.

crate::define_table! {
    /// One detection item parsed from a response.
    pub struct DetectionRow => "detections", version 1, made_by "detect", partitioned true,
    key [scene_id, node_id, backend, det_index],
    {
        /// Scene id.
        scene_id: String,
        /// Node id.
        node_id: u32,
        /// Detector backend.
        backend: String,
        /// Item index within the response, in the response's order.
        det_index: u32,
        /// `ok`, or why the parser skipped or rejected the item.
        status: Status,
        /// View index (0..4) the box is in, when readable.
        view_index: Option<i64>,
        /// Category string as returned, when present.
        category: Option<String>,
        /// Confidence as returned, when readable.
        confidence: Option<f64>,
        /// Box left edge, normalised [0, 1] (after the 1000-scale rule), when readable.
        x1: Option<f64>,
        /// Box top edge, normalised.
        y1: Option<f64>,
        /// Box right edge, normalised.
        x2: Option<f64>,
        /// Box bottom edge, normalised.
        y2: Option<f64>,
        /// Whether the box was given on a 0–1000 scale and divided by 1000.
        scaled_from_1000: bool,
    }
}

crate::vocabulary! {
    /// What the parser made of one item of a detector's answer.
    pub enum Status {
        /// Kept.
        Ok = "ok",
        /// `int(view_index)` failed.
        SkippedBadViewIndex = "skipped_bad_view_index",
        /// `float(confidence)` failed.
        SkippedBadConfidence = "skipped_bad_confidence",
        /// `bbox_norm` is not four numbers.
        SkippedBadBbox = "skipped_bad_bbox",
        /// Not one of the six categories (exact, case-sensitive).
        RejectedCategory = "rejected_category",
        /// View outside 0–3.
        RejectedViewIndex = "rejected_view_index",
        /// Confidence below 0.60.
        RejectedLowConfidence = "rejected_low_confidence",
        /// Confidence NaN or infinite.
        RejectedNonfiniteConfidence = "rejected_nonfinite_confidence",
        /// Box outside [0, 1] or empty.
        RejectedBox = "rejected_box",
    }
}
