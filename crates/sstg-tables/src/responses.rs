//! `responses`: detector requests exactly as recorded. Sorted by `scene_id, node_id, backend`.
//!
//! The raw text is kept unchanged; detections are re-parsed from it on every run.

crate::define_table! {
    /// One detector request for one node (four views), as recorded.
    pub struct ResponseRow => "responses", version 2, made_by "detect", partitioned true,
    key [scene_id, node_id, backend],
    {
        /// Scene id.
        scene_id: String,
        /// Node id.
        node_id: u32,
        /// Detector backend: `sim`, `replay`, or a live endpoint's name.
        backend: String,
        /// Model that answered (e.g. `gpt-5.4`, or the simulated profile).
        model: String,
        /// Prompt version of the request.
        prompt_version: String,
        /// Parser that read the raw text (e.g. `bbox-norm-or-1000-v2`).
        parser_version: String,
        /// Whether a usable answer came back and parsed as a whole.
        status: Status,
        /// The model's raw text, unchanged (null when the request itself failed).
        raw: Option<String>,
        /// Why the response failed, when status is not `ok`.
        error: Option<String>,
        /// Request latency, seconds, when recorded (retries and their waits included).
        latency_s: Option<f64>,
        /// Prompt tokens, when the endpoint reported usage.
        prompt_tokens: Option<u32>,
        /// Completion tokens, when the endpoint reported usage.
        completion_tokens: Option<u32>,
        /// Detections the parser kept.
        detections_kept: u32,
        /// Detection items the parser rejected (each is a `detections` row with its reason).
        detections_rejected: u32,
    }
}

crate::vocabulary! {
    /// Whether a model's answer came back and could be read (`responses`, and the verifier's in `verdicts`).
    pub enum Status {
        /// Answered, and the answer parsed as a whole.
        Ok = "ok",
        /// The request failed (an error recorded by the backend).
        RequestError = "request_error",
        /// No answer was recorded for it (a replay without that line).
        Missing = "missing",
        /// The answer came back but is not the JSON the prompt asks for.
        ParseError = "parse_error",
    }
}
